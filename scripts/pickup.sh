#!/usr/bin/env bash
# Pickup → carry → dropoff in simulation.
#
# The ideal rig (issue 7; the default): collects the no-payload dataset and trains the
# three-task model once (models/latent3.safetensors), flies config/pickup.toml in lockstep,
# and writes results/pickup.md with the latent's re-convergence per task epoch and the plots
# results/pickup-{path,latent,plan-time}.png.
#
# --rig realistic (issue 15): the Rust driver target/release/pickup (harness::pickup) trains
# 3 models per method on the task family and the drone without payload, flies
# config/pickup-realistic.toml with the 2-D latent inferred, inferred with the probe, at its
# prior mean, and MBRL with history, 3 flight seeds each, and writes
# results/pickup-realistic.md (resumable; its flags, e.g. --report, after the rig).
#
#   scripts/pickup.sh [--no-build] [--rig ideal|realistic [driver flags]]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin="$root/target/release"
if [ "${1:-}" = "--no-build" ]; then shift; else (cd "$root" && cargo build --release --workspace --bins --quiet); fi
rig=ideal
if [ "${1:-}" = "--rig" ]; then rig=${2:?--rig needs ideal or realistic}; shift 2; fi
case "$rig" in
    ideal) ;;
    realistic) cd "$root" && exec "$bin/pickup" "$@" ;;
    *) echo "pickup.sh: --rig $rig: ideal or realistic" >&2; exit 2 ;;
esac
data="$root/data"
model="$root/models/latent3.safetensors"
if [ ! -f "$model" ]; then
    if [ ! -f "$data/collect-18cm-seed1.mcap" ] || [ ! -f "$data/collect-30cm-seed1.mcap" ]; then
        "$bin/sim_world" --config "$root/config/ideal.toml" collect --out-dir "$data" --seed 1
    fi
    [ -f "$data/collect-0cm-seed1.mcap" ] || "$bin/sim_world" --config "$root/config/ideal.toml" \
        collect --lengths-m 0 --labels=-2 --out-dir "$data" --seed 1
    "$bin/train" --data "$data/collect-0cm-seed1.mcap" --data "$data/collect-18cm-seed1.mcap" \
        --data "$data/collect-30cm-seed1.mcap" --out "$model"
fi
out=$(LF_BIN_DIR="$bin" "$root/scripts/launch.sh" --no-build --config "$root/config/pickup.toml")
log=$(printf '%s\n' "$out" | sed -n 's/^log: //p' | tail -1)
mkdir -p "$root/results"
summary=$("$bin/analyze" "$log" --plots "$root/results/pickup-plots")
for kind in path latent plan-time; do
    mv "$root/results/pickup-plots/$(basename "$log" .mcap)-$kind.png" "$root/results/pickup-$kind.png"
done
rmdir "$root/results/pickup-plots"
{
    echo "# Pickup → carry → dropoff (simulation, lockstep)"
    echo
    echo "config/pickup.toml: circle without payload (z = −2), pickup of a 30 cm / 20 g payload"
    echo "at 10 s (z = +1), dropoff at 25 s (z = −2), 40 s in all; the estimator restarts at each"
    echo "TaskEvent and leaves out the first 12 ticks (3 s) after it. \`scripts/pickup.sh\`."
    echo
    echo '```'
    printf '%s\n' "$summary" | grep -v '^plot:' | sed "s|^$log:|$(basename "$log"):|"
    echo '```'
    echo
    echo "![latent](pickup-latent.png)"
} > "$root/results/pickup.md"
cat "$root/results/pickup.md"
