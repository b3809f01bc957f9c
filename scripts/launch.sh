#!/usr/bin/env bash
# Starts the process set a mission file names, on a bus prefix of its own, and records the
# run into one mcap log.
#
#   scripts/launch.sh [--config FILE] [--duration S] [--lockstep] [--no-build]
#
# The logger starts first (so it sees everything), then `[launch] processes` in order. The run
# ends after `--duration` / `[launch] duration_s`, as soon as any other process exits (the
# simulator when its flight is done, or a process that failed), or on Ctrl-C / SIGTERM /
# SIGHUP: the processes run in sessions of their own, so a terminal's Ctrl-C reaches this
# script alone, which stops them in order (exit 0 unless a process failed). One exception: a tello_link that dies is restarted at once
# with --take-over, so the drone is not left flying its last rc (up to 3 times; the run
# still fails). The other processes are stopped first, the logger last, so the log holds
# everything and is finished. Prints `log: PATH` and the log's summary; exits non-zero if
# any process failed. `--lockstep` runs every process on the deterministic lockstep clock
# instead of the mission's `[clock] mode`.
#
# Environment: LF_BIN_DIR (binaries to run; default target/release, built here unless
# --no-build).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
config="$root/config/default.toml"
duration=""
build=1
clock_args=()

# The comment above, up to the first line of code.
usage() { sed -n '2,/^[^#]/{/^#/p}' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }

while [ $# -gt 0 ]; do
    case "$1" in
        --config) config=${2:?--config needs a file}; shift 2 ;;
        --duration) duration=${2:?--duration needs seconds}; shift 2 ;;
        --no-build) build=0; shift ;;
        --lockstep) clock_args=(--clock lockstep); shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "launch.sh: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
    esac
done

[ -f "$config" ] || { echo "launch.sh: config $config: no such file" >&2; exit 2; }
config=$(cd "$(dirname "$config")" && pwd)/$(basename "$config")

if [ -n "$duration" ] && ! [[ "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]]; then
    echo "launch.sh: --duration '$duration' is not a number of seconds" >&2
    exit 2
fi

bindir=${LF_BIN_DIR:-$root/target/release}
if [ "$build" = 1 ]; then
    echo "launch.sh: building (cargo build --release)..." >&2
    (cd "$root" && cargo build --release --workspace --bins --quiet)
fi

# The mission's [launch], [bus] and [logger] keys and the planner's model path, read with
# Python's standard TOML parser; the processes themselves validate everything else.
mapfile -t settings < <(python3 - "$config" <<'EOF'
import sys, tomllib, pathlib
path = pathlib.Path(sys.argv[1])
try:
    cfg = tomllib.loads(path.read_text())
except (OSError, tomllib.TOMLDecodeError) as e:
    sys.exit(f"launch.sh: config {path}: {e}")
launch, bus, logger = cfg.get("launch"), cfg.get("bus"), cfg.get("logger")
if not isinstance(launch, dict) or not isinstance(launch.get("processes"), list):
    sys.exit(f"launch.sh: config {path}: key `launch.processes` (a list of process names) is missing")
if not isinstance(bus, dict) or not isinstance(bus.get("prefix"), str):
    sys.exit(f"launch.sh: config {path}: key `bus.prefix` is missing")
if not isinstance(logger, dict) or not isinstance(logger.get("dir"), str):
    sys.exit(f"launch.sh: config {path}: key `logger.dir` is missing")
print(bus["prefix"])
print((path.parent / logger["dir"]).resolve())
print(launch.get("duration_s", ""))
print(" ".join(p for p in launch["processes"] if p != "logger"))
# Only a model-based planner of this process set loads its model (PID needs none).
planner = cfg.get("mpc_planner", {})
model = planner.get("model")
uses_model = "mpc_planner" in launch["processes"] and planner.get("controller") != "pid"
print((path.parent / model).resolve() if isinstance(model, str) and uses_model else "")
EOF
) || exit 2
[ "${#settings[@]}" -eq 5 ] || { echo "launch.sh: could not read $config" >&2; exit 2; }
base_prefix=${settings[0]}
logdir=${settings[1]}
[ -n "$duration" ] || duration=${settings[2]}
# The run's length in ms (whole digits and up to 3 decimals of `duration`).
deadline_ms=""
if [ -n "$duration" ]; then
    if ! [[ "$duration" =~ ^([0-9]+)([.]([0-9]*))?$ ]]; then
        echo "launch.sh: [launch] duration_s '$duration' is not a number of seconds" >&2
        exit 2
    fi
    frac="${BASH_REMATCH[3]}000"
    deadline_ms=$(( 10#${BASH_REMATCH[1]} * 1000 + 10#${frac:0:3} ))
fi

read -r -a processes <<< "${settings[3]}"
model=${settings[4]}

for p in logger "${processes[@]}"; do
    [ -x "$bindir/$p" ] || { echo "launch.sh: process '$p' is not built in $bindir" >&2; exit 2; }
done

# A mission that flies a learned model trains it on first run (cached where it says).
if [ -n "$model" ]; then
    "$root/scripts/ensure_model.sh" "$model" "$config" "$bindir"
fi

run_id="$(date +%Y%m%d_%H%M%S)_$$"
prefix="${base_prefix}${run_id}_"
mkdir -p "$logdir"
log="$logdir/run-$run_id.mcap"

names=()
pids=()
# Starts process $1 (with extra arguments) in the background; its pid is in $spawned. Each
# in a session of its own (setsid: a child of this script never leads a process group, so
# setsid execs in place and $! is the process): a terminal's Ctrl-C goes to the whole
# foreground group, and would stop every process at once, the drone's simulator before the
# link has landed it. Only this script hears it, and stops them in order.
spawn() {
    local name=$1; shift
    if [ "$name" = logger ]; then
        # Its own `log:` line would repeat ours.
        setsid "$bindir/$name" --config "$config" --prefix "$prefix" "${clock_args[@]}" "$@" >&2 &
    else
        setsid "$bindir/$name" --config "$config" --prefix "$prefix" "${clock_args[@]}" "$@" &
    fi
    spawned=$!
}
start() {
    spawn "$@"
    names+=("$1")
    pids+=("$spawned")
}

# A Tello link that dies in flight leaves the drone flying its last rc (a Tello holds it
# until its own auto-land, 15 s later), so it is restarted at once with --take-over: the
# new link hovers the airborne drone and never takes off (on the ground it just exits). At
# most this many times a run; each death still fails the run.
max_link_restarts=3
link_deaths=()
# Restarts a tello_link that died (non-zero status); false if none did, or no more restarts.
restart_dead_link() {
    local i status
    for i in "${!names[@]}"; do
        [ "${names[$i]}" = tello_link ] && [ "${pids[$i]}" -ne 0 ] || continue
        alive "${pids[$i]}" && continue
        status=0
        wait "${pids[$i]}" || status=$?
        # Exit 0 is an orderly end (nothing to take over): the run ends as usual.
        [ "$status" -eq 0 ] && { pids[$i]=0; return 1; }
        link_deaths+=("$status")
        if [ "${#link_deaths[@]}" -gt "$max_link_restarts" ]; then
            echo "launch.sh: tello_link died again (status $status): no more restarts" >&2
            pids[$i]=0
            return 1
        fi
        echo "launch.sh: tello_link (pid ${pids[$i]}) died with status $status; restarting it to take over the drone" >&2
        spawn tello_link --take-over
        pids[$i]=$spawned
        return 0
    done
    return 1
}

stopping=0
on_signal() { stopping=1; }
# A closed terminal (HUP) stops the run as Ctrl-C does: the children have no terminal.
trap on_signal INT TERM HUP
# Sleeps that a signal cuts short are not errors (set -e would end the script there, before
# its ordered stop): a terminal's Ctrl-C reaches a running `sleep` too.
pause() { sleep "$1" || true; }
# Milliseconds since the epoch, in $now_ms (bash's clock: no `date` child to be cut short).
now() { local t=${EPOCHREALTIME/[.,]/}; now_ms=$((t / 1000)); }

start logger --output "$log"
logger_pid=${pids[0]}
# The log file appears (renamed from .part) once the logger has subscribed to every topic.
for _ in $(seq 1 200); do
    [ -s "$log" ] && break
    kill -0 "$logger_pid" 2>/dev/null || break
    pause 0.05
done
for p in "${processes[@]}"; do
    start "$p"
done
echo "launch.sh: run $run_id: ${names[*]} (prefix $prefix)" >&2

# pid 0: a process already waited for (a link that ended).
alive() { [ "$1" -ne 0 ] && kill -0 "$1" 2>/dev/null; }
all_others_alive() {
    local i
    for i in "${!pids[@]}"; do
        [ "$i" -eq 0 ] && continue
        alive "${pids[$i]}" || return 1
    done
    return 0
}

start_s=$SECONDS
now; start_ms=$now_ms
while [ "$stopping" = 0 ]; do
    alive "$logger_pid" || break
    # A death seen here is a reaped one (kill -0 is true for a zombie not yet reaped): a
    # dead link is restarted, any other death ends the run. (Checking the link first and
    # the others after raced with bash reaping it in between, and ended the run.)
    if [ "${#pids[@]}" -gt 1 ] && ! all_others_alive; then
        restart_dead_link && continue
        break
    fi
    now
    if [ -n "$deadline_ms" ] && [ $(( now_ms - start_ms )) -ge "$deadline_ms" ]; then
        break
    fi
    pause 0.05
done

# Stop everything but the logger in reverse start order (the Tello link lands while the
# drone — real or emulated — is still there), then the logger, so the log sees the others'
# last words.
stop() {
    local pid=$1 name=$2 waited=0 t0
    alive "$pid" || return 0
    now; t0=$now_ms
    kill -INT "$pid" 2>/dev/null || true
    while alive "$pid" && [ "$waited" -lt 150 ]; do pause 0.02; waited=$((waited + 1)); done
    if alive "$pid"; then
        echo "launch.sh: $name (pid $pid) ignored SIGINT for 3 s; killing it" >&2
        kill -KILL "$pid" 2>/dev/null || true
    else
        now
        echo "launch.sh: stopped $name in $(( now_ms - t0 )) ms"
    fi
}
for (( i = ${#pids[@]} - 1; i > 0; i-- )); do
    stop "${pids[$i]}" "${names[$i]}"
done
stop "$logger_pid" logger

failed=0
for status in "${link_deaths[@]}"; do
    echo "launch.sh: tello_link died with status $status (restarted with --take-over)" >&2
    failed=1
done
for i in "${!pids[@]}"; do
    [ "${pids[$i]}" -eq 0 ] && continue
    status=0
    wait "${pids[$i]}" || status=$?
    if [ "$status" -ne 0 ]; then
        echo "launch.sh: ${names[$i]} (pid ${pids[$i]}) exited with status $status" >&2
        failed=1
    fi
done

echo "launch.sh: run took $((SECONDS - start_s)) s" >&2
if [ -f "$log" ]; then
    "$bindir/logger" info "$log" >&2 || failed=1
    if [ -x "$bindir/analyze" ]; then
        "$bindir/analyze" "$log" || failed=1
    fi
    echo "log: $log"
else
    echo "launch.sh: no log was written" >&2
    failed=1
fi
exit "$failed"
