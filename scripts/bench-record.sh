#!/usr/bin/env bash
# The cost of recording (issue: the recorder): record-bench (per record, 10^4..10^6
# values, beside dd on the same disk), then the example's wall time without and with a
# recorder (3 runs each, interleaved).
# Usage: scripts/bench-record.sh [record-bench args...]
# Env:   RECORD_BENCH_CONFIG (default configs/caprock_tension.toml), RECORD_BENCH_RUNS (3)
set -euo pipefail
cd "$(dirname "$0")/.."
export RUST_LOG=warn
cargo build --release --locked -p continua-bench -p orchestrator -p flow-server -p solid-server -p recorder
./target/release/record-bench "$@"

config=${RECORD_BENCH_CONFIG:-configs/caprock_tension.toml}
runs=${RECORD_BENCH_RUNS:-3}
# The copies live in a temporary directory: a path relative to the config file would
# resolve there, not beside the original.
if grep -nE '^[[:space:]]*(file|executable)[[:space:]]*=' "$config"; then
    echo "$config has relative-path keys (above): this script copies the config elsewhere; use a config without them" >&2
    exit 1
fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/bench-record.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# Without: the config minus any [recorder] table (header to the next table header).
awk '
    /^[[:space:]]*\[/ { skip = ($0 ~ /^[[:space:]]*\[[[:space:]]*recorder[[:space:]]*(\.[^]]*)?\]/) }
    !skip { print }
' "$config" >"$tmp/without.toml"
if grep -qE '^[[:space:]]*recorder[[:space:]]*(\.|=)' "$tmp/without.toml"; then
    echo "$config sets recorder keys outside a [recorder] table; cannot strip them" >&2
    exit 1
fi
{ cat "$tmp/without.toml"; printf '\n[recorder]\nevery = 1\ncheckpoint_every = 8\n'; } >"$tmp/with.toml"

echo
echo "example: $config, $runs runs without and $runs with a recorder (every = 1, checkpoint_every = 8), interleaved"
: >"$tmp/walls.tsv"
for i in $(seq 1 "$runs"); do
    for variant in without with; do
        out="$tmp/$variant-$i"
        start=$(date +%s.%N)
        if ! ./target/release/orchestrator run "$tmp/$variant.toml" --out "$out" --no-progress >"$tmp/$variant-$i.log" 2>&1; then
            echo "run $variant $i failed:" >&2
            cat "$tmp/$variant-$i.log" >&2
            exit 1
        fi
        end=$(date +%s.%N)
        h5=0
        [ -f "$out/fields.h5" ] && h5=$(stat -c %s "$out/fields.h5")
        printf '%s\t%s\t%s\t%s\t%s\n' "$variant" "$i" "$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.3f", b - a }')" "$out/summary.json" "$h5" >>"$tmp/walls.tsv"
        echo "  $variant $i: $(tail -n 1 "$tmp/$variant-$i.log")" >&2
    done
done

python3 - "$tmp/walls.tsv" <<'EOF'
import json, statistics, sys

rows = []
for line in open(sys.argv[1]):
    variant, i, wall, summary, h5 = line.rstrip("\n").split("\t")
    s = json.load(open(summary))
    rec = s.get("recording") or {}
    rows.append(dict(variant=variant, run=int(i), wall=float(wall), summary_wall=s.get("wall_seconds"),
                     coupling=s["timing"]["coupling_seconds"], records=rec.get("records"),
                     checkpoints=rec.get("checkpoints"), values=rec.get("values"),
                     waiting=rec.get("waiting_seconds"), status=s.get("status"),
                     plots=len(s.get("plots") or []), h5_mb=int(h5) / 1e6))

def f(x, fmt="{:.3f}"):
    return "-" if x is None else fmt.format(x)

print()
print("| variant | run | wall s (end to end) | summary wall_seconds | timing.coupling_seconds | recording.records | recording.checkpoints | recording.values | recording.waiting_seconds | fields.h5 MB | plots | status |")
print("|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|---|")
for r in rows:
    print(f"| {r['variant']} | {r['run']} | {r['wall']:.3f} | {f(r['summary_wall'])} | {r['coupling']:.3f} | {f(r['records'], '{}')} "
          f"| {f(r['checkpoints'], '{}')} | {f(r['values'], '{}')} | {f(r['waiting'])} | {r['h5_mb']:.1f} | {r['plots']} | {r['status']} |")

print()
print("| measure | without min | without median | with min | with median | with/without (min) | with/without (median) |")
print("|---|--:|--:|--:|--:|--:|--:|")
for key, name in [("wall", "wall s (end to end)"), ("summary_wall", "summary wall_seconds"),
                  ("coupling", "timing.coupling_seconds"), ("waiting", "recording.waiting_seconds")]:
    vals = {}
    for v in ("without", "with"):
        xs = [r[key] for r in rows if r["variant"] == v and r[key] is not None]
        vals[v] = (min(xs), statistics.median(xs)) if xs else (None, None)
    (a0, a1), (b0, b1) = vals["without"], vals["with"]
    # waiting_seconds is about 0 without a recorder: no ratio.
    ratio = lambda b, a: f(b / a, "{:.3f}") if key != "waiting" and a and b is not None else "-"
    print(f"| {name} | {f(a0)} | {f(a1)} | {f(b0)} | {f(b1)} | {ratio(b0, a0)} | {ratio(b1, a1)} |")
print()
print("wall s (end to end) is the orchestrator process from start to exit: config check, setup, the coupling loop, "
      "plots (with a recorder: the field maps read from fields.h5 as well) and summary.json; summary wall_seconds stops before the plots.")
EOF
