#!/bin/sh
# The sweeps of RESULTS.md "V2V preview: the `v2v` preset". Run from the repository root;
# bounds.jsonl in each folder is a copy of results/preview_h50 (tuning) or
# results/preview_h50_heldout (held-out): the same scenarios and inputs.
set -e
TUNING=HWFET,MANHATTAN,NYCC,INDIA_URBAN
HELDOUT=INDIA_HWY,NYCTRUCK
COMMON="--presets default --planners sqp --slope-prediction on --roads flat,steep --fig3 none --forecast preview"
# Tuning, H = 50 s: the speed-tracking weight w1 (the sqp preset's 0.1 is results/preview_h50),
# with and without the preset's energy credit; each folder's w.toml holds [sqp] w1 = W.
for w in 0.03 0.01 0.003 0.001; do
  nice ecotraj table $COMMON --horizons 50 --cycles $TUNING --terminal-cost none,energy-credit:0.5 \
    --weights-file results/v2v/w1_$w/w.toml --jobs 2 --out results/v2v/w1_$w        # 32 runs each
done
# The sedan's other weights, tried first (w.toml: [sqp] w2 = 2, w3 = 20, w3 = 30).
for x in w2_2 w3_20 w3_30; do
  nice ecotraj table $COMMON --vehicles sedan --horizons 50 --cycles $TUNING --terminal-cost none,energy-credit:0.5 \
    --weights-file results/v2v/$x/w.toml --jobs 2 --out results/v2v/$x                # 16 runs each
done
# The shorter horizons at the two smallest w1 (H = 5, 10, 20 s).
for w in 0.003 0.001; do
  nice ecotraj table $COMMON --horizons 5,10,20 --cycles $TUNING --terminal-cost none,energy-credit:0.5 \
    --weights-file results/v2v/w1_$w/w.toml --jobs 2 --out results/v2v/w1_$w          # + 96 runs each
done
# Held-out, once, with the preset chosen on the tuning table (preset.toml: [sqp] preset = "v2v").
nice ecotraj table --presets default --planners sqp --slope-prediction on --roads flat,steep --fig3 none \
  --horizons 5,10,20,50 --cycles $HELDOUT --terminal-cost preset,none \
  --weights-file results/v2v_heldout/preset/v2v.toml --jobs 1 --out results/v2v_heldout/preset   # 64 runs
# The objective's share: the whole-window optimum of the v2v preset's objective.
for v in sedan truck; do for c in INDIA_HWY NYCTRUCK; do for r in flat steep; do
  ecotraj optimum --vehicle $v --cycle $c --road $r --objective mpc --preset v2v --json \
    > results/v2v_heldout/objective_share/${v}_${c}_${r}.json
done; done; done
# The tables.
for d in results/v2v/*/ results/v2v_heldout/preset; do python results/forecast_fade/summary.py $d; done
python results/v2v/objective_share.py results/v2v_heldout/objective_share results/preview_h50_heldout/bounds.jsonl
