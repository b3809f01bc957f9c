#!/usr/bin/env bash
# Flies a mission's process set on a bus prefix of its own and records it into one mcap log:
# builds the workspace (unless --no-build) and execs the launcher (processes/launch), which
# does everything else — `launch --help` says what.
#
#   scripts/launch.sh [--config FILE] [--duration S] [--label Z] [--lockstep] [--no-build]
#
# Environment: LF_BIN_DIR (binaries to run; default target/release, built here unless
# --no-build); LF_FEATURES (cargo features of that build, e.g. "logger/live
# camera_tracker/v4l2" for the live view and a webcam).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=1
# The default mission wherever this is run from (the launcher's default is relative).
config=(--config "$root/config/default.toml")
args=()
# The launcher checks its arguments; the script knows their names only so that a typo is
# refused before a build of minutes rather than after it.
while [ $# -gt 0 ]; do
    case "$1" in
        --no-build) build=0; shift ;;
        --config) config=(); args+=("$1" "${2:?--config needs a file}"); shift 2 ;;
        --duration|--bin-dir|--label) args+=("$1" "${2:?$1 needs a value}"); shift 2 ;;
        --lockstep|-h|--help|model) args+=("$1"); shift ;;
        *) echo "launch.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
bindir=${LF_BIN_DIR:-$root/target/release}
if [ "$build" = 1 ]; then
    features=(${LF_FEATURES:+--features "$LF_FEATURES"})
    echo "launch.sh: building (cargo build --release${LF_FEATURES:+ --features $LF_FEATURES})..." >&2
    (cd "$root" && cargo build --release --workspace --bins --quiet "${features[@]+"${features[@]}"}")
fi
[ -x "$bindir/launch" ] || { echo "launch.sh: the launcher is not built in $bindir" >&2; exit 2; }
exec "$bindir/launch" --bin-dir "$bindir" "${config[@]+"${config[@]}"}" "${args[@]+"${args[@]}"}"
