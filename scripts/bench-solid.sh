#!/usr/bin/env bash
# solid-server vs LAMMPS peri/lps on the notched plate (issue: the complete solid-server).
# Ours runs twice: correction = "none" (plain LPS, LAMMPS parity) and the default
# position-aware correction (issue 10); the table gives both ratios to LAMMPS.
# Usage: scripts/bench-solid.sh [solid-bench args...]   (e.g. --corrections none)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p continua-bench --locked
lammps=${LAMMPS_RUNNER:-../shared/bench/lammps/run.sh}
./target/release/solid-bench --lammps "$lammps" "$@"
