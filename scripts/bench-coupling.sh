#!/usr/bin/env bash
# What coupling costs (issue: coupling): exchange per window at 10^4..10^6 values
# (write, map, publish + map + receive, operator build), the coupling's share of the
# wall time of every example, staggered against parallel, and the set-up at 10^6 FE
# nodes and 10^6 particles. Prints markdown tables.
# Usage: scripts/bench-coupling.sh [coupling-bench args...]
set -euo pipefail
cd "$(dirname "$0")/.."
export RUST_LOG=warn
cargo build --release --locked -p continua-bench -p orchestrator -p flow-server -p solid-server -p recorder
./target/release/coupling-bench "$@"
