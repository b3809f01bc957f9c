#!/usr/bin/env bash
# Table 1 in simulation: trains (or reuses) the latent, history and no-history models, flies
# circle, square and figure-8 with the 18, 30 and 24 cm strings for the five controllers in
# lockstep through the real process set, and writes results/table1.md with the plots under
# results/table1/plots. Finished flights are kept in results/table1/runs.jsonl, so an
# interrupted run resumes.
#
#   scripts/table1.sh [--quick] [--seeds N] [--no-build]
#
# --quick: one seed (45 flights, about 10 min on 2 cores); default 5 seeds (225 flights).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
args=()
build=1
for a in "$@"; do
    case "$a" in
        --no-build) build=0 ;;
        *) args+=("$a") ;;
    esac
done
if [ "$build" = 1 ]; then
    (cd "$root" && cargo build --release --workspace --bins --quiet)
fi
exec python3 "$root/scripts/table1.py" "${args[@]}"
