#!/usr/bin/env bash
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 60)
# Runs every cargo-fuzz target in fuzz/ (libFuzzer, address sanitizer) for the given time,
# from seeds made here (valid inputs of each kind: state packets and commands, the missions
# in config/, a small trained model, a small dataset, a rendered frame), and prints the
# executions each ran. A crash stops with its input in fuzz/artifacts/TARGET/.
# cargo-fuzz needs nightly compiler flags: on the stable toolchain RUSTC_BOOTSTRAP=1 allows
# them. The seeded mutation tests in the crates' tests/ are the bounded CI version.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
secs=${1:-60}
[[ "$secs" =~ ^[0-9]+$ ]] || { echo "fuzz.sh: '$secs' is not a number of seconds" >&2; exit 2; }
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
export RUSTC_BOOTSTRAP=1

# Seeds.
corpus=fuzz/corpus
mkdir -p "$corpus"/{tello_state,tello_command_reply,mission_file,model_file,dataset_reader,camera_tracker}
printf 'mid:-1;x:0;y:0;z:0;mpry:0,0,0;pitch:1;roll:5;yaw:0;vgx:0;vgy:0;vgz:0;templ:43;temph:46;tof:10;h:0;bat:83;baro:150.12;time:0;agx:15.00;agy:-97.00;agz:-988.00;\r\n' \
    > "$corpus/tello_state/state"
for c in command takeoff land "rc 10 -20 30 0" "battery?" ok "error Not joystick" 87; do
    printf '%s' "$c" > "$corpus/tello_command_reply/$(printf '%s' "$c" | tr -c 'a-z0-9' _)"
done
cp config/*.toml "$corpus/mission_file/"
if [ ! -f "$corpus/dataset_reader/small.mcap" ] || [ ! -f "$corpus/model_file/small.safetensors" ]; then
    cargo build --release -p sim_world -p train --quiet
    seeds=$(mktemp -d)
    target/release/sim_world --config config/default.toml collect --out-dir "$seeds" \
        --seed 1 --episodes 4 --ticks 60 --quiet --force >/dev/null
    cp "$seeds/collect-18cm-seed1.mcap" "$corpus/dataset_reader/small.mcap"
    target/release/train --data "$seeds/collect-18cm-seed1.mcap" --data "$seeds/collect-30cm-seed1.mcap" \
        --out "$seeds/small.safetensors" --members 2 --hidden 8,8 --epochs 1 --batch 32 --quiet >/dev/null
    cp "$seeds/small.safetensors" "$corpus/model_file/small.safetensors"
    rm -rf "$seeds"
fi
# A 32×24 frame, grey with an orange 6×6 square (the tracker's payload colour).
python3 - "$corpus/camera_tracker/square" <<'PYEOF'
import sys
w, h = 32, 24
px = bytearray([90, 90, 90] * (w * h))
for y in range(8, 14):
    for x in range(10, 16):
        px[(y * w + x) * 3:(y * w + x) * 3 + 3] = bytes([235, 110, 30])
open(sys.argv[1], "wb").write(bytes([w, h]) + px)
PYEOF

printf '%-22s %12s %10s\n' target executions exec/s
for t in tello_state tello_command_reply mission_file model_file dataset_reader camera_tracker; do
    log=$(mktemp)
    if ! (cd fuzz && cargo fuzz run "$t" -- -max_total_time="$secs" -print_final_stats=1) >"$log" 2>&1; then
        tail -40 "$log" >&2
        echo "fuzz.sh: $t failed (input in fuzz/artifacts/$t/)" >&2
        exit 1
    fi
    runs=$(grep -m1 'stat::number_of_executed_units' "$log" | awk '{print $2}')
    printf '%-22s %12s %10s\n' "$t" "$runs" "$(( runs / (secs > 0 ? secs : 1) ))"
    rm -f "$log"
done
