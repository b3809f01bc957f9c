#!/usr/bin/env bash
# Usage: scripts/explore.sh [--runs N] [--duration S] [--out FILE]
# The data-collection rehearsal measured: --runs flights (default 2) of
# config/explore_sim.toml, the explorer flying the emulated Tello through the real-drone
# path under launch.sh, each --duration s (default 60) and labelled 1.0 on the command
# line. Each log is analysed (`analyze --json`: ticks, untracked ticks, the tracked
# payload's closest approach to the image's edge, missed deadlines) and checked as a
# dataset (`train dataset check`); then one model of the default size is trained on them
# all (`train --data ... --data ...`). Prints a table and writes it to --out.
# The committed result is
#   scripts/explore.sh --runs 2 --out results/explore.md
# Logs and the model stay in target/explore/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
runs=2
duration=60
out=""
given="$*"
while [ $# -gt 0 ]; do
    case "$1" in
        --runs) runs="$2"; shift 2 ;;
        --duration) duration="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
        *) echo "explore.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
case "$runs" in ''|*[!0-9]*) echo "explore.sh: --runs takes a number" >&2; exit 2 ;; esac
[ -z "$out" ] || out="$(cd "$(dirname "$out")" && pwd)/$(basename "$out")"
work="$root/target/explore"
rm -rf "$work"
mkdir -p "$work"
cargo build --release --workspace --bins --quiet
bin="$root/target/release"
field() { python3 -c "import json,sys; v=json.load(sys.stdin)['$1']; print('-' if v is None else (f'{v:.1f}' if isinstance(v, float) else v))"; }
logs=()
rows=""
for i in $(seq 1 "$runs"); do
    scripts/launch.sh --no-build --config config/explore_sim.toml --duration "$duration" \
        --label 1.0 > "$work/run$i.out" 2> "$work/run$i.err"
    log=$(sed -n 's/^log: //p' "$work/run$i.out" | tail -n 1)
    [ -n "$log" ] || { echo "explore.sh: run $i wrote no log (see $work/run$i.err)" >&2; exit 1; }
    logs+=(--data "$log")
    json=$("$bin/analyze" --json "$log")
    check=$("$bin/train" dataset check "$log" | sed 's/^[^:]*: //')
    rows+="| $i | $(echo "$json" | field ticks) | $(echo "$json" | field untracked) | $(echo "$json" | field edge_margin_px) | $(echo "$json" | field missed_deadlines) | $check |"$'\n'
done
"$bin/train" "${logs[@]}" --out "$work/explored.safetensors" --quiet > "$work/train.out"
table="# The data-collection rehearsal

\`scripts/explore.sh $given\` on $(git describe --always --dirty) ($(nproc) cores, $(date -u +%Y-%m-%d)):
$runs flights of \`config/explore_sim.toml\` (the explorer through the rendered camera, the
real tracker and the real Tello link flying the emulated Tello), $duration s each, labelled
1.0 on launch.sh's command line. The explorer steers back 120 px from the image's edges
(\`[explorer] margin_px\`); \"closest to edge\" is the tracked payload's least distance to any
side of the 640×480 image, over the control ticks.

| run | ticks | untracked | closest to edge (px) | missed deadlines | \`train dataset check\` |
|---|---|---|---|---|---|
$rows
A model of the default size trained on the $runs logs (\`train --data ... --out ...\`):

\`\`\`
$(grep -E '^(source|train:|hold-out)' "$work/train.out")
\`\`\`"
echo "$table"
[ -z "$out" ] || echo "$table" > "$out"
