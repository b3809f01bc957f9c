#!/usr/bin/env bash
# Usage: scripts/base_station.sh [--duration S] [--out FILE]   (default 40 s; needs root)
# A flight split across two hosts on one machine (config/drone_side.toml and
# config/base_station.toml, each under its own launcher in a network namespace of its own,
# joined by a veth pair; the base station's monotonic clock 7 s ahead in a time namespace),
# the default latent planner and estimator on the base station. Sets the namespaces up and
# removes them after; prints the observation → command latency with and without the hop,
# what the hop adds, and as its last line
#   BENCH base_station p50_ms=<f> p99_ms=<f> hop_p99_ms=<f> missed=<n>
# The committed result is
#   scripts/base_station.sh --out results/base_station.md
# Files stay in target/base_station/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
[ "$(id -u)" = 0 ] || { echo "base_station.sh: network namespaces need root" >&2; exit 2; }
echo "base_station.sh: building (cargo build --release)..." >&2
cargo build --release --workspace --bins --quiet
# The base station's model (collected and trained on first use, as a first run does).
target/release/launch model --config config/base_station.toml >/dev/null
rm -rf target/base_station
LF_BIN_DIR="$root/target/release" target/release/base_station --work-dir target/base_station "$@"
