#!/usr/bin/env bash
# The flow-server benchmark against CHOLMOD on the same matrices (issue: flow and chemistry).
# Usage: scripts/bench-flow.sh [flow-bench args...]
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv-bench/bin/python ] || bash scripts/bench-setup.sh
cargo build --release -p continua-bench --locked
./target/release/flow-bench "$@"
