#!/usr/bin/env bash
# Usage: scripts/faults.sh [--only NAME]... [--list]
# The fault matrix: flies the real-drone path (config/sim_rig.toml: rendered camera, real
# tracker, emulated Tello over UDP, real tello_link) once per fault, in real time, and
# measures the failsafes from outside (harness::faults). The whole matrix (about 10 min)
# writes results/faults.md; with --only, just prints the chosen rows. Each scenario's
# mission, logs and stderr stay in target/faults/NAME/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
config=config/sim_rig.toml
echo "faults.sh: building (cargo build --release)..." >&2
cargo build --release --workspace --bins --quiet
target/release/launch model --config "$config" >/dev/null
out=()
[ "$#" -eq 0 ] && out=(--out results/faults.md)
target/release/fault_matrix --config "$config" --work-dir target/faults "${out[@]}" "$@"
