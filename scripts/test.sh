#!/usr/bin/env bash
# The one command that mirrors CI (.ci/run calls it): formatting, lints, a build of every
# binary (the end-to-end tests spawn them), then every test with nextest.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# Said first, not after minutes of clippy and builds.
if ! cargo nextest --version >/dev/null 2>&1; then
    echo "test.sh: the tests run with cargo-nextest, which is not installed; install it with" >&2
    echo "  cargo install cargo-nextest --locked" >&2
    echo "(a few minutes on 2 cores; or a prebuilt binary, see nexte.st), then run this again" >&2
    exit 2
fi

# Each phase says when it starts (s since this script's start), so a slow CI run shows where.
phase() { echo "test.sh: ${SECONDS}s: $*"; }

phase fmt
cargo fmt --all -- --check
phase clippy
cargo clippy --workspace --all-targets --quiet -- -D warnings
# The webcam source is behind a feature (no camera here): it must still build and lint.
cargo clippy -p camera_tracker --features v4l2 --quiet -- -D warnings
# The fuzz targets (outside the workspace; scripts/fuzz.sh runs them) must keep compiling.
cargo clippy --manifest-path fuzz/Cargo.toml --target-dir target --quiet -- -D warnings
# The live view is behind a feature too: lint it, and run its test (a Foxglove WebSocket
# client against the logger built with it) after the rest; the workspace's logger is built
# again without it last, so the other tests' binaries stay the default build.
cargo clippy -p logger --features live --all-targets --quiet -- -D warnings
phase build
# The binaries and the tests in one build: a dev-dependency's features (the logger's
# WebSocket client) reach dependencies the binaries share (Zenoh's), and built apart the
# tests would compile those again.
cargo build --workspace --bins --tests --quiet
phase tests
cargo nextest run --workspace "$@"
phase "the live view's test"
cargo nextest run -p logger --features live --test live --no-tests pass "$@"
cargo build -p logger --quiet
phase done
