"""A planner of your own, in Python, run by the Rust closed loop: any object with
plan(problem) -> plan. This one is a constant-time-gap controller (no optimisation): it steers
the gap towards the middle of the ACC band and the speed towards the leader's.

    python examples/custom_planner.py
"""

import numpy as np

import ecotraj


class TimeGapController:
    name = "time-gap"

    def __init__(self, k_gap: float = 0.05, k_speed: float = 0.4):
        self.k_gap, self.k_speed = k_gap, k_speed

    def reset(self) -> None:
        """Called when a run starts (nothing is carried between steps here)."""

    def plan(self, p: dict) -> dict:
        n, dt = p["stages"], p["dt"]
        s, v, a = np.empty(n), np.empty(n), np.empty(n)
        s[0], v[0] = p["s0"], p["v0"]
        target = 0.5 * (p["d_min"] + p["d_max"])  # the middle of the band on SL - (S + t_h V)
        for i in range(n):
            term = p["leader_s"][i] - (s[i] + p["time_headway"] * v[i])
            a[i] = np.clip(self.k_gap * (term - target) + self.k_speed * (p["leader_v"][i] - v[i]),
                           p["a_min"], p["a_max"])
            if i + 1 < n:
                s[i + 1] = s[i] + v[i] * dt + 0.5 * a[i] * dt * dt
                v[i + 1] = max(v[i] + a[i] * dt, 0.0)
        # Traction u and brake b from the apparent acceleration: a = u - b - R(v, grade).
        r = p["k1"] * v * v + p["k2"] * np.cos(p["grade"]) + p["k3"] * np.sin(p["grade"])
        u = np.clip(a + r, 0.0, p["u_max"])
        b = np.clip(-(a + r), 0.0, p["b_max"])
        return {"s": s, "v": v, "a": a, "u": u, "b": b, "status": "converged"}


mine = ecotraj.simulate(vehicle="truck", cycle="NYCC", road="flat", planner=TimeGapController(), start=70, end=250)
qp = ecotraj.simulate(vehicle="truck", cycle="NYCC", road="flat", planner="qp", start=70, end=250)
for r in (mine, qp):
    e = r.summary["ego"]
    print(f"{r.summary['planner']:>9}: {e['l_per_100km']:.2f} L/100km, min gap {e['min_gap_m']:.1f} m, "
          f"{e['acc_violations']} band violations")
