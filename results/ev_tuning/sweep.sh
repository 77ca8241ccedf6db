#!/bin/sh
# The tuning sweep behind RESULTS.md "Weights and a terminal cost for EVs": the qp preset and
# the sqp with the ev preset's problem under each (w2, w3) and terminal cost, on the tuning
# cycles, both EVs, flat and steep, slope prediction on. Run from the repository root; every
# command appends to results/ev_tuning/runs.jsonl (a rerun skips what is there).
set -e
grid="--vehicles bev-sedan,bev-van --cycles HWFET,MANHATTAN,NYCC,INDIA_URBAN --roads flat,steep
      --slope-prediction on --presets default --jobs 2 --no-bound --no-progress --fig3 none --out results/ev_tuning"
w=$(mktemp)
sqp() { # W2 W3 HORIZONS TERMINAL-COSTS
  printf '[sqp]\npreset = "ev"\nw2 = %s\nw3 = %s\n' "$1" "$2" > "$w"
  ecotraj table $grid --planners sqp --horizons "$3" --weights-file "$w" --terminal-cost "$4"
}
ecotraj table $grid --planners qp --horizons 5,10
C=energy-credit
sqp 2 0.05 5 $C:1,$C:1.1
for w3 in 0.1 0.3 1; do sqp 2 $w3 5 none,$C:0.5,$C:0.75,$C:1,$C:1.25; done
sqp 5 0 5 none
sqp 5 0.03 5 $C:1,$C:1.05,$C:1.1,$C:1.25,$C:1.5,$C:2,$C:3
sqp 5 0.05 5 $C:1,$C:1.05,$C:1.1,$C:1.25,$C:1.5,end-speed:0.5,end-speed:1,end-speed:2,end-speed:5,end-speed:10,end-speed:20,end-speed:50
sqp 5 0.1 5 none,$C:0.5,$C:0.75,$C:1,$C:1.05,$C:1.1,$C:1.25,$C:1.5,$C:2,$C:3,end-speed:0.5,end-speed:1,end-speed:2,end-speed:5,end-speed:10,end-speed:20,end-speed:50
sqp 5 0.3 5 none,$C:0.5,$C:0.75,$C:1,$C:1.25,$C:1.5,$C:2,$C:3,end-speed:0.5,end-speed:1,end-speed:2,end-speed:5
sqp 5 1 5 none,$C:0.5,$C:0.75,$C:1,$C:1.25
sqp 10 0.1 5 none,$C:1.25,$C:1.5,$C:2
# the check at H = 10 s
sqp 5 0.03 10 $C:1.25,$C:1.5
sqp 5 0.05 10 $C:1.25,$C:1.5,end-speed:10
sqp 5 0.1 10 $C:1.25,$C:1.5
sqp 5 0.3 10 none,$C:1.25
rm -f "$w"
