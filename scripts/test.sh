#!/usr/bin/env bash
# Runs every test: unit tests of each crate and the cross-process tests, which
# start the real binaries (so those are built first).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-system-deps.sh
cargo build --workspace --locked
cargo test --workspace --locked
