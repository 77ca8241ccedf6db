"""Usage: python summary.py DIR [DIR ...] (`ecotraj table --out` folders, each run with one
weights file `w.toml`).

Percent above the clairvoyant bound per vehicle, forecast and terminal cost (summed fuel over
summed distance against the bounds' sums), one column per horizon; the steps below d_min, the
emergency steps (summed over the horizons) and the time-weighted RMS acceleration over all of
a row's runs."""
import json, sys, tomllib
from collections import defaultdict

acc = defaultdict(lambda: defaultdict(float))
for out in sys.argv[1:]:
    with open(f"{out}/w.toml", "rb") as f:
        w = tomllib.load(f)["sqp"]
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
        row = (w.get("w1", 0.1), w.get("w2", 5.0), i["vehicle"], i.get("forecast", "constant-acceleration"),
               i.get("terminal_cost") or "none")
        a, h = acc[row], i["horizon_s"]
        for k, x in (("fuel", e["fuel_ml"]), ("dist", e["distance_m"]), ("bfuel", b["fuel_ml"]), ("bdist", b["distance_m"])):
            a[(h, k)] += x
        a["below"] += e["acc_violations_below"]
        a["emerg"] += e["emergency_steps"]
        a["a2t"] += e["rms_accel_m_s2"] ** 2 * e["travel_time_s"]
        a["t"] += e["travel_time_s"]
horizons = sorted({k[0] for a in acc.values() for k in a if isinstance(k, tuple)})
print("| w1 | w2 | vehicle | forecast | terminal cost | " + " | ".join(f"H = {h:g} s" for h in horizons)
      + " | below d_min | emergency | RMS accel (m/s^2) |")
print("| ---: | ---: | --- | --- | --- | " + " | ".join("---:" for _ in horizons) + " | ---: | ---: | ---: |")
for row in sorted(acc, key=lambda r: (r[2], r[3], r[4], -r[0], -r[1])):
    a, cells = acc[row], []
    for h in horizons:
        if a[(h, "dist")] == 0:
            cells.append("")
            continue
        run, bound = a[(h, "fuel")] / a[(h, "dist")], a[(h, "bfuel")] / a[(h, "bdist")]
        cells.append(f"{(run - bound) / bound * 100:+.2f}")
    print(f"| {row[0]:g} | {row[1]:g} | {row[2]} | {row[3]} | {row[4]} | " + " | ".join(cells)
          + f" | {int(a['below'])} | {int(a['emerg'])} | {(a['a2t'] / a['t']) ** 0.5:.3f} |")
