"""Usage: python split_table.py DIR (an `ecotraj table --out` folder).

Per vehicle x agent, the sums over the tuning and the held-out cycles of a sweep folder:
L/100km, above the bound (from sums over the bounded runs), ACC violations below d_min,
emergency steps, time-weighted RMS acceleration."""
import json, math, sys
from collections import defaultdict

TUNING = {"HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN"}
out = sys.argv[1]
runs = [json.loads(l) for l in open(f"{out}/runs.jsonl")]
bounds = {}
try:
    for l in open(f"{out}/bounds.jsonl"):
        b = json.loads(l)
        i = b["inputs"]
        if b.get("status") == "ok" and b["summary"]["status"] in ("converged",):
            bounds[(i["vehicle"], i["cycle"], i["road"], i["start_s"], i["end_s"])] = b["summary"]
except FileNotFoundError:
    pass
acc = defaultdict(lambda: defaultdict(float))
for r in runs:
    if r["status"] != "ok":
        continue
    i, e = r["inputs"], r["summary"]["ego"]
    split = "tuning" if i["cycle"] in TUNING else "held-out"
    a = acc[(split, i["vehicle"], r["agent"])]
    a["runs"] += 1
    a["horizon"] = i["horizon_s"]
    a["fuel"] += e["fuel_ml"]; a["dist"] += e["distance_m"]; a["time"] += e["travel_time_s"]
    a["below"] += e["acc_violations_below"]; a["emerg"] += e["emergency_steps"]
    a["rms2t"] += e["rms_accel_m_s2"] ** 2 * e["travel_time_s"]
    a["mingap"] = min(a.get("mingap", math.inf), e["min_gap_m"])
    b = bounds.get((i["vehicle"], i["cycle"], i["road"], i["start_s"], i["end_s"]))
    if b is not None:
        a["bruns"] += 1
        a["bfuel_run"] += e["fuel_ml"]; a["bdist_run"] += e["distance_m"]
        a["bfuel"] += b["fuel_ml"]; a["bdist"] += b["distance_m"]
print("| split | agent | runs | L/100km | above bound (%) | below d_min (steps) | emergency steps | RMS accel (m/s^2) | min gap (m) |")
print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
for key in sorted(acc, key=lambda k: (k[0] != "tuning", k[1], acc[k]["horizon"], "[" in k[2], k[2])):
    split, veh, agent = key
    a = acc[key]
    l = a["fuel"] / a["dist"] * 100
    if a["bruns"]:
        lb = a["bfuel"] / a["bdist"]
        gap = f"{(a['bfuel_run'] / a['bdist_run'] - lb) / lb * 100:+.2f}"
        if a["bruns"] != a["runs"]:
            gap += f" ({int(a['bruns'])} runs)"
    else:
        gap = "n/a"
    print(f"| {split} | {agent} | {int(a['runs'])} | {l:.4f} | {gap} | {int(a['below'])} | {int(a['emerg'])} | "
          f"{math.sqrt(a['rms2t'] / a['time']):.3f} | {a['mingap']:.2f} |")
