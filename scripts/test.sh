#!/usr/bin/env bash
# Runs every test: unit tests of each crate and the cross-process tests, which
# start the real binaries (so those are built first). Ends with one line
# "N passed, N failed" summed over every test binary.
# Release profile, like scripts/run-example.sh: after the example has been built, this
# compiles only the test harnesses, and the cross-process tests start target/release/*.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-system-deps.sh
cargo build --release --locked
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test --release --locked 2>&1 | tee "$log" || status=$?
passed=$(grep -Eo '^test result: [A-Za-z]+\. [0-9]+ passed' "$log" | grep -Eo '[0-9]+ passed' | awk '{s+=$1} END {print s+0}')
failed=$(grep -Eo '; [0-9]+ failed' "$log" | grep -Eo '[0-9]+' | awk '{s+=$1} END {print s+0}')
echo
echo "$passed passed, $failed failed"
exit "$status"
