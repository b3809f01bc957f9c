#!/usr/bin/env bash
# Usage: scripts/table1.sh [--quick] [--report] [--models N] [--seeds N] [--workers N]
# Table 1 on the realistic rig (harness::table1): the latent model (z inferred, known, at
# the prior mean), MBRL with and without history (N models each, trained on data of their
# own seed) and the swept PID, on circle / square / figure-8 x 18 / 30 cm (and an unseen
# 36 cm string), each on the same flight seeds, two laps with the second scored, in
# lockstep through the real processes. Writes results/table1.md from
# results/table1/runs.jsonl (--quick: results/table1-quick.*, one model and seed, the
# trained strings); its last line is the BENCH line. Flights are appended as they land,
# so an interrupted run resumes; --report only rewrites the report from runs.jsonl.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --workspace --bins --quiet
exec target/release/table1 "$@"
