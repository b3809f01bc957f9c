#!/usr/bin/env bash
# Usage: scripts/soak.sh [--minutes N]   (default 30)
# The soak run (harness::soak): the default process set (config/default.toml, the trained
# latent model) with a CPU hog pinned on one core: half the time one real-time flight, half
# lockstep flights back to back. Reports missed deadlines, plan-time p50/p99, each process's
# RSS at the start and end, log size, whether the lockstep flights reproduce each other and
# whether shared memory was left; writes results/soak.md. Files stay in target/soak/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
config=config/default.toml
echo "soak.sh: building (cargo build --release)..." >&2
cargo build --release --workspace --bins --quiet
# The mission's model (collected and trained on first use, as a first run does).
target/release/launch model --config "$config" >/dev/null
rm -rf target/soak
target/release/soak --config "$config" --work-dir target/soak --out results/soak.md "$@"
