"""The saving of the QP and SQP agents against their leader, ICE against EV, on the same
cycles and roads: sums over the runs of each vehicle, planner, horizon and slope prediction,
per cycle kind
(from results/ev_ice/runs.jsonl and results/ev/runs.jsonl; run from the repository root:
``python results/ev/ice_vs_ev.py``)."""

import json
from collections import defaultdict

from ecotraj.scoring.tables import cycle_kind


def energy(m):
    """Fuel (ml) or, for an EV, battery energy (kWh)."""
    return m["kwh"] if m.get("kwh") is not None else m["fuel_ml"]


def sums(path):
    out = defaultdict(lambda: [0.0, 0.0, 0.0, 0.0, 0])
    for line in open(path):
        r = json.loads(line)
        if r.get("status") != "ok":
            continue
        i, s = r["inputs"], r["summary"]
        for kind in ("all", cycle_kind(i["cycle"])):
            a = out[(i["vehicle"], i["planner"], i["horizon_s"], i["slope_prediction"], kind)]
            a[0] += energy(s["ego"])
            a[1] += s["ego"]["distance_m"]
            a[2] += energy(s["leader"])
            a[3] += s["leader"]["distance_m"]
            a[4] += 1
    return out


rows = {**sums("results/ev_ice/runs.jsonl"), **sums("results/ev/runs.jsonl")}
pairs = [("sedan", "bev-sedan"), ("truck", "bev-van")]
print("| ICE / EV | agent | cycles | runs | ICE saving vs leader (%, L/100km) | EV saving vs leader (%, kWh/100km) |")
print("| --- | --- | --- | ---: | ---: | ---: |")
for ice, ev in pairs:
    for planner in ("qp", "sqp"):
        for h in (5.0, 10.0):
            for slope in (True, False):
                for kind in ("all", "highway", "stop-and-go"):
                    a, b = rows.get((ice, planner, h, slope, kind)), rows.get((ev, planner, h, slope, kind))
                    if not a or not b:
                        continue
                    sa = 100 * (a[2] / a[3] - a[0] / a[1]) / (a[2] / a[3])
                    sb = 100 * (b[2] / b[3] - b[0] / b[1]) / (b[2] / b[3])
                    agent = f"{planner.upper()}-{int(h)}{'' if slope else 'F'}"
                    print(f"| {ice} / {ev} | {agent} | {kind} | {a[4]} / {b[4]} | {sa:.2f} | {sb:.2f} |")
