#!/usr/bin/env bash
# Usage: scripts/chaos.sh [--seconds S] [--seed N] [--out FILE]
# The chaos run: flies the real-drone path (config/sim_rig.toml: rendered camera, real
# tracker, emulated Tello over UDP, real tello_link, watchdog, logger) in real time under a
# seeded schedule of random faults on every process and the world (harness::chaos), then
# checks the invariants from the logs, an observer on the bus and the process table
# (harness::chaos_check). Prints the report; its last line is
#   BENCH chaos faults=<n> violations=<n> worst_hover_s=<f> worst_recovery_s=<f>
# and it exits 1 if any invariant broke. The committed results/chaos.md is
#   scripts/chaos.sh --seconds 1800 --seed 1 --out results/chaos.md
# Each sortie's mission, logs and stderr stay in target/chaos/sortie-N/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
config=config/sim_rig.toml
echo "chaos.sh: building (cargo build --release)..." >&2
cargo build --release --workspace --bins --quiet
target/release/launch model --config "$config" >/dev/null
exec target/release/chaos --config "$config" --work-dir target/chaos "$@"
