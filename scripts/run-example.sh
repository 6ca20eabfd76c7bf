#!/usr/bin/env bash
# Builds continua (release) and runs the caprock tension example.
# Usage: scripts/run-example.sh [CONFIG] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
config=${1:-configs/caprock_tension.toml}
out=${2:-out/$(basename "$config" .toml)}
bash scripts/install-system-deps.sh
cargo build --release --locked
./target/release/orchestrator check "$config"
# --force: the example's own directory, so running the script again replaces it.
./target/release/orchestrator run "$config" --out "$out" --force
echo "output: $out/qoi.csv and $out/summary.json"
