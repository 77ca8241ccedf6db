"""Usage: python split_table.py [--by-road] DIR [DIR ...] (`ecotraj table --out` folders of EV runs).

Per split (tuning: HWFET, MANHATTAN, NYCC, INDIA_URBAN; held-out: the others) x vehicle x
horizon x settings, summed over the runs: kWh/100km (net battery energy over distance), the
saving against the leader and against the QP of the same runs (both from the sums), regen,
mean speed, ACC violations (steps outside the band: below d_min, and all), emergency steps
and the time-weighted RMS acceleration. With --by-road, one row per road as well."""
import json, math, sys
from collections import defaultdict

TUNING = {"HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN"}


def settings_label(r):
    s, i = r["summary"]["settings"], r["inputs"]
    if i["planner"] == "qp":
        return f"qp ({s['preset']})"
    return f"{i['planner']} ({s['preset']}) w2 {s['w2']:g}, w3 {s['w3']:g}, {s['terminal_cost']}"


args = sys.argv[1:]
by_road = "--by-road" in args
runs = []
for out in [a for a in args if a != "--by-road"]:
    runs += [json.loads(line) for line in open(f"{out}/runs.jsonl")]
acc = defaultdict(lambda: defaultdict(float))
seen = set()  # the QP's runs recur in every folder and under every terminal cost: count them once
for r in runs:
    if r["status"] != "ok":
        continue
    i, e, lead = r["inputs"], r["summary"]["ego"], r["summary"]["leader"]
    key = (i["vehicle"], i["cycle"], i["road"], i["horizon_s"], i["slope_prediction"], settings_label(r))
    if key in seen:
        continue
    seen.add(key)
    split = "tuning" if i["cycle"] in TUNING else "held-out"
    if by_road:
        split += f", {i['road']}"
    scen = (i["cycle"], i["road"], i["slope_prediction"])
    a = acc[(split, i["vehicle"], i["horizon_s"], settings_label(r))]
    a["runs"] += 1
    a["kwh"] += e["kwh"]; a["dist"] += e["distance_m"]; a["time"] += e["travel_time_s"]
    a["lkwh"] += lead["kwh"]; a["ldist"] += lead["distance_m"]
    a["regen"] += e["regen_kwh"]
    a["below"] += e["acc_violations_below"]; a["viol"] += e["acc_violations"]
    a["emerg"] += e["emergency_steps"]
    a["rms2t"] += e["rms_accel_m_s2"] ** 2 * e["travel_time_s"]
    a.setdefault("scen", set()).add(scen)
print("| split | vehicle | H (s) | settings | runs | kWh/100km | vs leader (%) | vs QP (%) | regen (kWh) "
      "| mean speed (m/s) | ACC violations (below d_min / all, steps) | emergency steps | RMS accel (m/s^2) |")
print("| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
for key in sorted(acc, key=lambda k: (not k[0].startswith("tuning"), k[1], k[2], not k[3].startswith("qp"), k[3])):
    split, veh, h, label = key
    a = acc[key]
    rate = a["kwh"] / a["dist"] * 1e5
    lrate = a["lkwh"] / a["ldist"] * 1e5
    qp = [b for k, b in acc.items() if k[:3] == key[:3] and k[3].startswith("qp") and b["scen"] == a["scen"]]
    vs_qp = f"{(qp[0]['kwh'] / qp[0]['dist'] * 1e5 - rate) / (qp[0]['kwh'] / qp[0]['dist'] * 1e5) * 100:+.2f}" if qp else "n/a"
    print(f"| {split} | {veh} | {h:g} | {label} | {int(a['runs'])} | {rate:.4f} | {(lrate - rate) / lrate * 100:+.2f} | "
          f"{vs_qp} | {a['regen']:.3f} | {a['dist'] / a['time']:.3f} | {int(a['below'])} / {int(a['viol'])} | "
          f"{int(a['emerg'])} | {math.sqrt(a['rms2t'] / a['time']):.3f} |")
