"""Usage: python matrix.py DIR [H] (an `ecotraj table --out` folder of EV runs; H the horizon, default 5).

One row per sqp setting (w2, w3, terminal cost) at horizon H: the saving against the qp of the
same runs per EV (%, from the sums of kWh over distance) and their mean, then over both EVs
the ACC violations (steps below d_min / all steps outside the band), emergency steps, the
time-weighted RMS acceleration and the mean speed; the qp's row first, the best mean next."""
import json, math, sys
from collections import defaultdict

out, horizon = sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 5.0
acc = defaultdict(lambda: defaultdict(float))
for line in open(f"{out}/runs.jsonl"):
    r = json.loads(line)
    i, s = r["inputs"], r["summary"]
    if r["status"] != "ok" or i["horizon_s"] != horizon:
        continue
    e, st = s["ego"], s["settings"]
    row = "qp (qp preset)" if i["planner"] == "qp" else f"w2 {st['w2']:g}, w3 {st['w3']:g}, {st['terminal_cost']}"
    a = acc[row]
    a[("kwh", i["vehicle"])] += e["kwh"]
    a[("dist", i["vehicle"])] += e["distance_m"]
    a["below"] += e["acc_violations_below"]; a["viol"] += e["acc_violations"]; a["emerg"] += e["emergency_steps"]
    a["rms2t"] += e["rms_accel_m_s2"] ** 2 * e["travel_time_s"]; a["time"] += e["travel_time_s"]
    a["dist"] += e["distance_m"]
qp = acc["qp (qp preset)"]
vehicles = sorted({k[1] for a in acc.values() for k in a if isinstance(k, tuple)})


def saving(a, veh):
    base = qp[("kwh", veh)] / qp[("dist", veh)]
    return 100 * (base - a[("kwh", veh)] / a[("dist", veh)]) / base


rows = sorted(acc, key=lambda k: (k != "qp (qp preset)", -sum(saving(acc[k], v) for v in vehicles)))
print(f"| sqp settings (H = {horizon:g} s) | " + " | ".join(f"{v} vs qp (%)" for v in vehicles)
      + " | mean (%) | ACC violations (below d_min / all) | emergency steps | RMS accel (m/s^2) | mean speed (m/s) |")
print("| --- | " + " | ".join("---:" for _ in vehicles) + " | ---: | ---: | ---: | ---: | ---: |")
for row in rows:
    a = acc[row]
    sv = [saving(a, v) for v in vehicles]
    print(f"| {row} | " + " | ".join(f"{x:+.2f}" for x in sv) + f" | {sum(sv) / len(sv):+.2f} | "
          f"{int(a['below'])} / {int(a['viol'])} | {int(a['emerg'])} | {math.sqrt(a['rms2t'] / a['time']):.3f} | "
          f"{a['dist'] / a['time']:.3f} |")
