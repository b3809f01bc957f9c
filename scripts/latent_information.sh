#!/usr/bin/env bash
# What each effect of the realistic rig leaves for the latent to infer (issue 15): for the
# ideal rig, the realistic one, and each effect removed from it or alone on the ideal rig,
# collects data, trains a latent model and measures the exact posterior and the per-row
# evidence between the strings on unseen flights. Writes results/latent_information.md;
# ~18 min on 2 cores, a rerun reuses what is done (target/latent_information/).
#
#   scripts/latent_information.sh [--no-build]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
[ "${1:-}" = "--no-build" ] || (cd "$root" && cargo build --release --workspace --bins --quiet)
cd "$root"
"$root/target/release/latent_information"
