"""Fuel by engine-map mode under the polynomial and the engine map, truck, qp and sqp, H = 5 s."""
import sys
import numpy as np
import ecotraj
from ecotraj import scoring
cycles = ["HWFET", "INDIA_HWY", "INDIA_URBAN", "MANHATTAN", "NYCC", "NYCTRUCK"]
roads = ["flat", "rolling", "steep"]
tot = {}
for planner in ("qp", "sqp"):
    for c in cycles:
        for r in roads:
            res = ecotraj.simulate("truck", c, r, planner=planner)
            for who, tr in (("ego", scoring.ego_trace(res)), ("leader", scoring.leader_trace(res))):
                if who == "leader" and planner == "sqp":
                    continue
                poly = scoring.score_trace("polynomial", "truck", tr)
                em = scoring.score_trace("engine-map", "truck", tr)
                dt = 0.1
                modes = np.array(em["mode"])
                u = np.array([max(0.0, a + res.vehicle.resistance(v, g)) for v, a, g in zip(tr["v"], tr["a"], tr["grade"])])
                high = (u > 1.0) & np.isin(modes, ["traction", "clutch-slip", "above-full-load"])
                groups = {"overrun": modes == "overrun", "idle": modes == "idle", "clutch-slip": modes == "clutch-slip",
                          "traction u<=1": np.isin(modes, ["traction", "above-full-load"]) & ~high, "traction u>1": high}
                key = "leader" if who == "leader" else planner
                d = tot.setdefault(key, {g: [0, 0.0, 0.0] for g in groups})
                for g, m in groups.items():
                    d[g][0] += int(m.sum())
                    d[g][1] += float(np.sum(poly["rate_ml_s"][m]) * dt)
                    d[g][2] += float(np.sum(em["rate_ml_s"][m]) * dt)
            print(planner, c, r, file=sys.stderr)

for k, d in tot.items():
    n = sum(x[0] for x in d.values())
    print(k, {g: (f"{x[0]/n*100:.1f}% steps", f"poly {x[1]:.0f} ml", f"map {x[2]:.0f} ml") for g, x in d.items()})
