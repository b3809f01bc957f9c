#!/usr/bin/env bash
# The 2-D latent on the task family (issue 15 item 3), measured offline on both rigs: a
# structured 2-D latent (string length, payload mass, each scaled to ±1 over 10–50 cm ×
# 5–40 g) meta-trained on 12 payloads drawn over the family (Latin hypercube, seed 1, 20
# episodes each), then the exact grid posterior (31 × 31) replayed tick by tick on 4 other
# payloads of the family (seed 2, never trained on), and the per-row evidence of each
# against every training task. Writes results/family_latent-{ideal,realistic}.md; the two
# rigs run side by side. Data and models are cached under data/family-<rig>/.
#
#   scripts/family_latent.sh [--no-build]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin="$root/target/release"
if [ "${1:-}" = "--no-build" ]; then shift; else (cd "$root" && cargo build --release --workspace --bins --quiet); fi
cd "$root" # the report names the model relative to the checkout
mkdir -p results
family() { # rig config
    local rig=$1 config=$2 dir="data/family-$1"
    local model="$dir/structured-2d.safetensors"
    collect() { # seed tasks episodes out
        if ! compgen -G "$4/*-seed$1.mcap" > /dev/null; then
            "$bin/sim_world" --config "$config" collect --tasks family --family-tasks "$2" \
                --episodes "$3" --seed "$1" --out-dir "$4" --force --quiet >&2
        fi
    }
    collect 1 12 20 "$dir/train"
    collect 2 4 6 "$dir/heldout"
    if [ ! -f "$model" ]; then
        local data=()
        for f in "$dir"/train/*.mcap; do data+=(--data "$f"); done
        "$bin/train" --latent-dims 2 "${data[@]}" --seed 1 --quiet --out "$dir/structured-2d.partial.safetensors"
        mv "$dir/structured-2d.partial.safetensors" "$model"
    fi
    local heldout=()
    for f in "$dir"/heldout/*.mcap; do heldout+=(--data "$f"); done
    "$bin/inference_sweep" --model "$model" "${heldout[@]}" --grid-only --grid-points 31 \
        --episodes 6 --ticks 100 --out "results/family_latent-$rig.md"
}
family ideal config/ideal.toml > /tmp/family_latent-ideal.$$ &
ideal=$!
family realistic config/default.toml
wait "$ideal"
cat /tmp/family_latent-ideal.$$
rm -f /tmp/family_latent-ideal.$$
