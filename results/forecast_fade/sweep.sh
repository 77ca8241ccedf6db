#!/bin/sh
# The sweeps of RESULTS.md "The forecast fade, and where a longer horizon's fuel goes".
# Run from the repository root; bounds.jsonl in each folder is a copy of results/terminal_cost
# (tuning) or results/terminal_cost_heldout (held-out): the same scenarios and inputs.
set -e
TUNING=HWFET,MANHATTAN,NYCC,INDIA_URBAN
HELDOUT=INDIA_HWY,NYCTRUCK
COMMON="--presets default --planners sqp --slope-prediction on --roads flat,steep --fig3 none"
# Tuning: the fade at 2, 5 and 10 s with the decaying forecast, and at 2 s with the preset's.
nice ecotraj table $COMMON --horizons 5,10,20 --cycles $TUNING --forecast decaying-acceleration:3 \
  --tracking-fade 2,5,10 --jobs 2 --out results/forecast_fade                       # 144 runs
nice ecotraj table $COMMON --horizons 5,10,20 --cycles $TUNING --forecast constant-acceleration \
  --tracking-fade 2 --jobs 1 --out results/forecast_fade                            # + 48 runs
# Held-out, once, with the fade chosen on the tuning table (2 s).
nice ecotraj table $COMMON --horizons 5,10,20 --cycles $HELDOUT --forecast decaying-acceleration:3 \
  --tracking-fade 2 --jobs 1 --out results/forecast_fade_heldout                    # 24 runs
# The sedan's fuel weight w3 (the sqp preset's 10) at 15, 20, 30; held-out at the chosen 20.
for w in 15 20 30; do
  nice ecotraj table $COMMON --vehicles sedan --horizons 5 --cycles $TUNING \
    --weights-file results/sedan_w3/w3_$w/w.toml --jobs 2 --out results/sedan_w3/w3_$w  # 8 runs each
done
nice ecotraj table $COMMON --vehicles sedan --horizons 5 --cycles $HELDOUT \
  --weights-file results/sedan_w3_heldout/w3_20/w.toml --jobs 2 --out results/sedan_w3_heldout/w3_20   # 4 runs
# The tables (the rows without a fade are the runs of results/terminal_cost*):
python results/forecast_fade/summary.py --only decaying-acceleration:3/energy-credit:0.5,constant-acceleration/energy-credit:0.5 \
  results/terminal_cost results/forecast_fade
python results/forecast_fade/summary.py --only decaying-acceleration:3/energy-credit:0.5 \
  results/terminal_cost_heldout results/forecast_fade_heldout
python results/forecast_fade/summary.py results/sedan_w3/w3_20          # and the other w3 folders
(cd results/forecast_fade && python diagnose.py > diagnose.txt)         # the diagnosis (truck, MANHATTAN)
