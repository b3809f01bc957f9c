#!/usr/bin/env bash
# What an optional feature costs to build: a clean release build of one package without and
# with it, side by side in one invocation (absolute times differ between machines; the ratio
# is what to compare), with the crates each pulls in and the binary's size. Writes
# results/feature_cost.md.
#
#   scripts/feature_cost.sh [PACKAGE FEATURE]     (default: logger live)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
package=${1:-logger}
feature=${2:-live}
out=results/feature_cost.md
target=$(mktemp -d /tmp/lf_feature_cost.XXXXXX)
trap 'rm -rf "$target"' EXIT

measure() { # FLAGS... -> "seconds crates bytes"
    rm -rf "$target"/*
    local start end crates
    start=$(date +%s.%N)
    CARGO_TARGET_DIR=$target cargo build --release --quiet -p "$package" "$@"
    end=$(date +%s.%N)
    crates=$(cargo tree -p "$package" -e normal --prefix none "$@" | sed 's/ (\*)//' | sort -u | wc -l)
    echo "$(echo "$end - $start" | bc) $crates $(stat -c %s "$target/release/$package")"
}

read -r s0 c0 b0 < <(measure)
read -r s1 c1 b1 < <(measure --features "$feature")
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')
{
    echo "# Build cost of \`$package\`'s \`$feature\` feature"
    echo
    echo "Written by \`scripts/feature_cost.sh $package $feature\` on $(nproc) cores ($cpu):"
    echo "a clean \`cargo build --release -p $package\` each way, one after the other."
    echo
    echo "| build | seconds | crates | binary (MB) |"
    echo "|---|---|---|---|"
    printf '| default | %.0f | %d | %.1f |\n' "$s0" "$c0" "$(echo "$b0 / 1000000" | bc -l)"
    printf '| `--features %s` | %.0f | %d | %.1f |\n' "$feature" "$s1" "$c1" "$(echo "$b1 / 1000000" | bc -l)"
    echo
    printf 'The feature adds %.0f s (%.0f %%) and %d crates.\n' \
        "$(echo "$s1 - $s0" | bc)" "$(echo "($s1 - $s0) * 100 / $s0" | bc -l)" "$((c1 - c0))"
} > "$out"
cat "$out"
