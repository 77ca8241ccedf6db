#!/bin/sh
# The SQP's stall stop, before and after, side by side: the v2v preset's closed loops with the
# most plans short of the tolerance (H = 20 and 50 s), each run with the two builds one after
# the other. OLD and NEW are the bin folders of two environments with ecotraj installed, OLD
# from the commit before the stall stop (96fd98d), NEW from this one:
#   OLD=/path/to/venv-96fd98d/bin NEW=/path/to/venv/bin sh results/stall_stop/ab.sh > results/stall_stop/ab.txt
set -e
: "${OLD:?set OLD to the bin folder of the build before the stall stop}"
: "${NEW:?set NEW to the bin folder of this build}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "build vehicle cycle road H L/100km short_of_tolerance solve_total_s p99_ms max_ms over_20ms over_100ms"
for spec in "truck INDIA_URBAN steep 50" "truck NYCC steep 50" "sedan NYCC steep 50" "truck NYCC steep 20" \
            "sedan MANHATTAN steep 50" "truck INDIA_URBAN flat 50" "sedan NYCTRUCK steep 50" "truck NYCTRUCK steep 20"; do
  set -- $spec
  for side in old new; do
    if [ $side = old ]; then bin=$OLD; else bin=$NEW; fi
    "$bin/ecotraj" simulate --planner sqp --preset v2v --vehicle $1 --cycle $2 --road $3 --horizon $4 \
      --csv "$tmp/run.csv" --json > "$tmp/run.json"
    "$bin/python" -c "
import csv, json
e = json.load(open('$tmp/run.json'))['ego']; s = e['solve_ms']
ms = [float(r['solve_ms']) for r in csv.DictReader(open('$tmp/run.csv'))]
print('$side $spec', f\"{e['l_per_100km']:.6f}\", e['iteration_limit_plans'], f\"{sum(ms) / 1e3:.2f}\",
      f\"{s['p99']:.2f}\", f\"{s['max']:.1f}\", sum(m > 20 for m in ms), sum(m > 100 for m in ms))"
  done
done
