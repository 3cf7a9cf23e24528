#!/usr/bin/env bash
# Issue 21's whole table, measured once: run as `bash examples/bench_issue21.sh N` from the
# repository root (N names the run). Writes out/bench21/run-N/: the two benches' JSON and
# tables, the end-to-end and view logs, the load average at the start and end of each step,
# and summary.md (every ratio of the issue's table, with its goal).
#
#   targets 1-3  ssao bench --technique bitmask (default frame / whitepaper frame, AO pass /
#                fetch limit, full-res / half-res), and --technique gtao (AO pass / limit)
#   target 4     examples/bench_e2e.py: ssao render room 1600x1200 against plain pyrender
#   target 5     ssao view nave 640x480 --half-res --preview-fps 0, this build against BASE
#                (a build of main before issue 21, with its own .venv), alternating pairs
#
# Environment: BASE (default /work/wt/base), FRAMES (bench rounds, default 5), VIEW_FRAMES
# (default 60), VIEW_PAIRS (default 3), E2E_REPEAT (default 3).
set -euo pipefail

N=${1:?usage: bash examples/bench_issue21.sh N}
BASE=${BASE:-/work/wt/base}
FRAMES=${FRAMES:-5}
VIEW_FRAMES=${VIEW_FRAMES:-60}
VIEW_PAIRS=${VIEW_PAIRS:-3}
E2E_REPEAT=${E2E_REPEAT:-3}
HERE=$(pwd)
BIN=${BIN:-$HERE/.venv/bin}
OUT=out/bench21/run-$N
mkdir -p "$OUT"
[ -x "$BIN/ssao" ] || { echo "error: no $BIN/ssao (run from the repo root after make .venv/.installed)" >&2; exit 2; }
[ -x "$BASE/.venv/bin/ssao" ] || { echo "error: no $BASE/.venv/bin/ssao (BASE: a build of the baseline)" >&2; exit 2; }
command -v xvfb-run >/dev/null || { echo "error: xvfb-run missing (apt-get install xvfb)" >&2; exit 2; }

load() { echo "$(date -u +%H:%M:%S) $1: $(cat /proc/loadavg)" | tee -a "$OUT/load.txt"; }
: > "$OUT/load.txt"
{ echo "commit: $(git rev-parse --short HEAD) (base: $(git -C "$BASE" rev-parse --short HEAD))"
  echo "host: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) CPUs"; } > "$OUT/host.txt"

load "start"
"$BIN/ssao" bench --technique bitmask --configs 'bitmask-high,bitmask-high-half,noaa-full-16x8' \
    --frames "$FRAMES" --json "$OUT/bitmask.json" --quiet > "$OUT/bitmask.md"
load "after bitmask bench"
"$BIN/ssao" bench --technique gtao --configs 'gtao-high,noaa-full-16x8' \
    --frames "$FRAMES" --json "$OUT/gtao.json" --quiet > "$OUT/gtao.md"
load "after gtao bench"
"$BIN/python" examples/bench_e2e.py --scene room --size 1600x1200 --repeat "$E2E_REPEAT" \
    --out "$OUT" > "$OUT/e2e.txt"
load "after e2e"
: > "$OUT/view.txt"
for i in $(seq "$VIEW_PAIRS"); do
    for d in "$BASE" "$HERE"; do
        name=$([ "$d" = "$BASE" ] && echo base || echo this)
        line=$(cd "$d" && xvfb-run -a -s "-screen 0 1280x1024x24" .venv/bin/ssao view nave --size 640x480 \
            --half-res --preview-fps 0 --spin 1 --exit-after "$VIEW_FRAMES" --no-watch | grep '^view:')
        echo "pair $i $name $line" | tee -a "$OUT/view.txt"
    done
done
load "end"

"$BIN/python" - "$OUT" "$N" <<'EOF' > "$OUT/summary.md"
import json, re, sys
from pathlib import Path

out, n = Path(sys.argv[1]), sys.argv[2]
bm = json.loads((out / "bitmask.json").read_text())
gt = json.loads((out / "gtao.json").read_text())
print(f"# Issue 21, run {n}\n")
print((out / "host.txt").read_text().strip().replace("\n", "; "))
print("\nload average:\n")
for line in (out / "load.txt").read_text().splitlines():
    print(f"    {line}")
print("\n| target | ratio | goal | met |\n|---|---:|---|---|")
for res in (bm, gt):
    for t in res["targets"]:
        if t["value"] is None:
            continue
        cpu = f" (CPU {t['cpu_time_value']:.2f}x)" if t.get("cpu_time_value") else ""
        print(f"| {t['name']} | {t['value']:.2f}x{cpu} | {t['goal']} | {'yes' if t['met'] else 'no'} |")
e2e = (out / "e2e.txt").read_text()
r = float(re.search(r"pyrender \(best of \d+\): ([\d.]+)x", e2e).group(1))
print(f"| ssao render room 1600x1200 / plain pyrender, best of each | {r:.2f}x | <= 1.0x | {'yes' if r <= 1.0 else 'no'} |")
fps = {}
for line in (out / "view.txt").read_text().splitlines():
    m = re.match(r"pair (\d+) (\w+) view: .*: ([\d.]+) fps", line)
    fps.setdefault(int(m.group(1)), {})[m.group(2)] = float(m.group(3))
ratios = [p["this"] / p["base"] for _, p in sorted(fps.items())]
print(f"| ssao view nave 640x480 --half-res fps / base's, each pair | {', '.join(f'{x:.2f}x' for x in ratios)} "
      f"| >= 2x | {'yes' if min(ratios) >= 2 else 'no'} |")
print("\nend to end (s):\n")
for line in e2e.splitlines():
    print(f"    {line}")
print("\nview fps (base / this): " + "; ".join(f"{p['base']:.1f} / {p['this']:.1f}" for _, p in sorted(fps.items())))
print("\nper pass (median ms):\n")
for res in (bm, gt):
    names = sorted({k for rec in res["records"] for k in rec["passes"]})
    print("| configuration | " + " | ".join(names) + " | frame | AO pass | fetch limit | AO / limit |")
    print("|---" * (len(names) + 5) + "|")
    for rec in res["records"]:
        cells = [f"{rec['passes'][k]:.0f}" if k in rec["passes"] else "-" for k in names]
        print(f"| {rec['id']} | " + " | ".join(cells) + f" | {rec['frame_ms']:.0f} | {rec['ao_pass_ms']:.0f} | "
              f"{rec['fetch_limit_ms']:.0f} | {rec['ao_over_limit']:.2f}x |")
    print()
EOF
cat "$OUT/summary.md"
