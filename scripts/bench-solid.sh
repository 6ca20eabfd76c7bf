#!/usr/bin/env bash
# solid-server vs LAMMPS peri/lps on the notched plate (issue: the complete solid-server).
# Usage: scripts/bench-solid.sh [solid-bench args...]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p continua-bench --locked
lammps=${LAMMPS_RUNNER:-../shared/bench/lammps/run.sh}
./target/release/solid-bench --lammps "$lammps" "$@"
