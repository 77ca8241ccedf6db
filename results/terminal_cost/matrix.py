"""Usage: python matrix.py DIR [DIR ...] (`ecotraj table --out` folders).

The gap to the clairvoyant bound (%, from sums over each vehicle's runs and bounds) per
vehicle x forecast x terminal cost, one column per horizon, with the steps below d_min and
the emergency steps summed over the horizons."""
import json, sys
from collections import defaultdict

acc = defaultdict(lambda: defaultdict(float))
for out in sys.argv[1:]:
    bounds = {}
    for line in open(f"{out}/bounds.jsonl"):
        b = json.loads(line)
        i = b["inputs"]
        if b.get("status") == "ok" and b["summary"]["status"] == "converged":
            bounds[(i["vehicle"], i["cycle"], i["road"], i["start_s"], i["end_s"])] = b["summary"]
    for line in open(f"{out}/runs.jsonl"):
        r = json.loads(line)
        if r["status"] != "ok":
            continue
        i, e = r["inputs"], r["summary"]["ego"]
        b = bounds[(i["vehicle"], i["cycle"], i["road"], i["start_s"], i["end_s"])]
        row = (i["vehicle"], i.get("forecast", "constant-acceleration"), i.get("terminal_cost", "none"))
        a = acc[row]
        h = i["horizon_s"]
        for k, x in (("fuel", e["fuel_ml"]), ("dist", e["distance_m"]), ("bfuel", b["fuel_ml"]), ("bdist", b["distance_m"])):
            a[(h, k)] += x
        a["below"] += e["acc_violations_below"]
        a["emerg"] += e["emergency_steps"]
horizons = sorted({h for a in acc.values() for (h, *_) in [k for k in a if isinstance(k, tuple)]})
print("| vehicle | forecast | terminal cost | " + " | ".join(f"H = {h:g} s" for h in horizons) + " | below d_min | emergency |")
print("| --- | --- | --- | " + " | ".join("---:" for _ in horizons) + " | ---: | ---: |")
for row in sorted(acc):
    a = acc[row]
    cells = []
    for h in horizons:
        if a[(h, "dist")] == 0:
            cells.append("")
            continue
        run, bound = a[(h, "fuel")] / a[(h, "dist")], a[(h, "bfuel")] / a[(h, "bdist")]
        cells.append(f"{(run - bound) / bound * 100:+.2f}")
    print(f"| {row[0]} | {row[1]} | {row[2]} | " + " | ".join(cells) + f" | {int(a['below'])} | {int(a['emerg'])} |")
