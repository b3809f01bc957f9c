#!/usr/bin/env bash
# Online latent inference replayed on held-out recorded episodes (issue 15), on both rigs:
# each mission's model (trained on first use, as launch.sh does), episodes of both strings
# collected on the same rig with another seed (data/heldout-<rig>/, seed 2), the exact grid
# posterior and the variational one over Adam step sizes × second-moment decays, 25 steps a
# tick as the estimator fits in real time, and the per-row evidence between the strings.
# Writes results/inference_sweep-{ideal,realistic}.md; the two rigs run side by side.
#
#   scripts/inference_sweep.sh [--no-build] [extra inference_sweep flags]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin="$root/target/release"
if [ "${1:-}" = "--no-build" ]; then shift; else (cd "$root" && cargo build --release --workspace --bins --quiet); fi
cd "$root" # the report names the model relative to the checkout
mkdir -p results
sweep() { # rig config model
    local rig=$1 config=$2 model=$3 heldout="data/heldout-$1"
    "$bin/launch" model --config "$config" >/dev/null
    if [ ! -f "$heldout/collect-18cm-seed2.mcap" ] || [ ! -f "$heldout/collect-30cm-seed2.mcap" ]; then
        "$bin/sim_world" --config "$config" collect --out-dir "$heldout" --seed 2 --episodes 8 --force --quiet >&2
    fi
    "$bin/inference_sweep" --model "$model" --data "$heldout/collect-18cm-seed2.mcap" \
        --data "$heldout/collect-30cm-seed2.mcap" --episodes 6 --ticks 100 \
        --lr 0.01,0.02,0.05,0.1 --beta2 0.9,0.999 --out "results/inference_sweep-$rig.md" "${@:4}"
}
sweep ideal config/ideal.toml models/ideal-latent.safetensors "$@" > /tmp/inference_sweep-ideal.$$ &
ideal=$!
sweep realistic config/default.toml models/latent.safetensors "$@"
wait "$ideal"
cat /tmp/inference_sweep-ideal.$$
rm -f /tmp/inference_sweep-ideal.$$
