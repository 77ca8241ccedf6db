"""Usage: python objective_share.py DIR BOUNDS.jsonl

The objective's share of the gap: the whole-window optima of a preset's own objective
(`ecotraj optimum --objective mpc --json`, one JSON file a scenario in DIR) against the fuel
bounds of the same scenarios (a `bounds.jsonl` of `ecotraj table`), per scenario and summed
per vehicle (summed fuel over summed distance, as the tables' `above bound`)."""
import glob
import json
import os
import sys
from collections import defaultdict

if __name__ == "__main__":
    folder, bounds_file = sys.argv[1:3]
    bounds = {}
    for line in open(bounds_file):
        b = json.loads(line)
        i = b["inputs"]
        bounds[(i["vehicle"], i["cycle"], i["road"])] = b["summary"]
    sums = defaultdict(lambda: [0.0, 0.0, 0.0, 0.0])
    print("| vehicle | cycle | road | status | optimum (L/100km) | bound (L/100km) | above bound (%) |")
    print("| --- | --- | --- | --- | ---: | ---: | ---: |")
    for path in sorted(glob.glob(os.path.join(folder, "*.json"))):
        o = json.load(open(path))
        b = bounds[(o["vehicle"], o["cycle"], o["road"])]
        print(f"| {o['vehicle']} | {o['cycle']} | {o['road']} | {o['status']} | {o['l_per_100km']:.4f} | "
              f"{b['l_per_100km']:.4f} | {100 * (o['l_per_100km'] / b['l_per_100km'] - 1):+.2f} |")
        s = sums[o["vehicle"]]
        for k, x in enumerate((o["fuel_ml"], o["distance_m"], b["fuel_ml"], b["distance_m"])):
            s[k] += x
    for v, (f, d, bf, bd) in sorted(sums.items()):
        print(f"| {v} | all | | | | | {100 * ((f / d) / (bf / bd) - 1):+.2f} |")
