#!/usr/bin/env bash
# Usage: scripts/sweep.sh [--report] [--models N] [--seeds N] [--workers N]
# The history sweep (harness::sweep): H in {2, 4, 10, 20} x rig (ideal, realistic), N models
# per method (MBRL with history, the latent model) trained with --history H, flown on the
# circle with the 18 and 30 cm strings on paired flight seeds (the latent inferred and at
# its prior mean, MBRL with history), in lockstep through the real processes. Writes
# results/sweep.md and results/sweep.png from results/sweep/*.jsonl; flights are appended
# as they land, so an interrupted sweep resumes; --report only rewrites the report.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --workspace --bins --quiet
exec target/release/sweep "$@"
