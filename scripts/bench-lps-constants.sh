#!/usr/bin/env bash
# Apparent E and ν of plain and corrected LPS (issue 10): bulk and bars with free lateral
# faces, 3D / plane strain / plane stress, m = 3 and 4, as a markdown table.
# Usage: scripts/bench-lps-constants.sh [lps-constants args...]   (e.g. --cases 3d --m 3)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p continua-bench --locked
./target/release/lps-constants "$@"
