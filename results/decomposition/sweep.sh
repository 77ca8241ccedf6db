#!/bin/sh
# The gap's decomposition over the grid (RESULTS.md, "The gap, decomposed over the grid").
# Run from the repository's root: sh results/decomposition/sweep.sh [sqp|qp]. Resumable: a
# scenario whose JSON exists is skipped. The sqp planner's preview and as-run rows are the
# runs of results/terminal_cost*, results/preview_h50* (their commands are in RESULTS.md);
# this adds the whole-window optimum of the `sqp` preset's objective (24 scenarios) and the
# qp planner's whole decomposition (`ecotraj gap --out`, 24 scenarios x 6 rows).
set -e
out=results/decomposition
part=${1:-all}
for v in sedan truck; do
  for c in HWFET MANHATTAN NYCC INDIA_URBAN INDIA_HWY NYCTRUCK; do
    for r in flat steep; do
      if [ "$part" != qp ]; then
        f=$out/objective_sqp/${v}_${c}_${r}.json
        mkdir -p $out/objective_sqp
        if [ ! -s $f ]; then
          ecotraj optimum --vehicle $v --cycle $c --road $r --objective mpc --preset sqp --json > $f.tmp
          mv $f.tmp $f
        fi
      fi
    done
  done
done
if [ "$part" != sqp ]; then
  ecotraj gap --planner qp --preview-horizons 5,10,20,50 --out $out/qp --jobs 2 --vehicles sedan,truck \
    --cycles HWFET,MANHATTAN,NYCC,INDIA_URBAN,INDIA_HWY,NYCTRUCK --roads flat,steep
fi
python $out/decompose.py
