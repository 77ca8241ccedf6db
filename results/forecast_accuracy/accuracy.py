"""Usage: python accuracy.py

How far ahead a causal forecast knows where the leader will be. For each causal forecast,
the RMS error (and the mean error) of the leader's predicted position and speed t s ahead,
against the recorded leader, over the paper windows of the held-out cycles (INDIA_HWY,
NYCTRUCK), one forecast per second of the window. The forecasts are eco-core's
(README "Leader forecasts"), written out here in eco-core's discretisation (v_i, then
s_i = s_{i-1} + v_i dt, a braking leader stopping at 0) and checked against
`ecotraj.horizon_problem` for constant acceleration, and one fitted here for comparison: `least-squares`, the leader's displacement t s ahead beyond constant
speed as a linear function of its acceleration, its last second's mean acceleration, its
speed and 1, one fit per lead time on the tuning cycles' windows (HWFET, MANHATTAN, NYCC,
INDIA_URBAN) and never on a held-out one. It is the forecast whose positions are right on
average, the best any linear model of these features can do, and not a planner setting.
`least-squares + mean speeds` adds the leader's mean speed over its last 10, 30 and 60 s (over
what the window has recorded so far where it is shorter): whether the leader's recent
history says more about where it will be than its current state does."""
import numpy as np

import ecotraj
from ecotraj import _core

DT = 0.1
LEADS = (1, 2, 5, 10, 20)                     # s ahead
FORECASTS = ("constant-speed", "constant-acceleration", "decaying-acceleration:1", "decaying-acceleration:3")
TUNING = ("HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN")
HELD_OUT = ("INDIA_HWY", "NYCTRUCK")
EVERY = int(round(1.0 / DT))                  # one forecast a second
PAST = EVERY                                  # the last second, for the mean acceleration


def trace(cycle: str):
    c = _core.Cycle.standard(cycle)
    t = _core.leader_trace(c, _core.Road.flat(), DT, *c.default_window)
    v = np.asarray(t["v"])
    # The trace's positions: s_{i+1} = s_i + v_{i+1} dt (eco-core's LeaderTrace).
    s = np.concatenate(([0.0], np.cumsum(v[1:]) * DT))
    return s, v, np.asarray(t["a"])


def predict(forecast: str, s0: float, v0: float, a0: float, n: int):
    """The leader's predicted (positions, speeds) over n stages from its state."""
    t = np.arange(n) * DT
    if forecast == "constant-speed":
        v = np.full(n, v0)
    elif forecast == "constant-acceleration":
        v = v0 + a0 * t
    else:
        tau = float(forecast.split(":")[1])
        v = v0 + a0 * tau * (1.0 - np.exp(-t / tau))
    v = np.maximum(v, 0.0)
    return s0 + np.concatenate(([0.0], np.cumsum(v[1:]) * DT)), v


def samples(s, v):
    """The forecast times: a second of past behind and the longest lead ahead."""
    return range(PAST, len(v) - int(round(max(LEADS) / DT)), EVERY)


MEAN_SPEED_SPANS = (10.0, 30.0, 60.0)         # s of past, for `least-squares + mean speeds`


def features(s, v, a, k, spans=()):
    recent = [np.mean(v[max(0, k - int(round(span / DT))):k + 1]) for span in spans]
    return np.array([a[k], (v[k] - v[k - PAST]) / (PAST * DT), v[k], 1.0, *recent])


LINEAR_MODELS = {"least-squares": (), "least-squares + mean speeds": MEAN_SPEED_SPANS}


def fit_least_squares(spans=()):
    """One coefficient vector per lead: displacement beyond constant speed on the features."""
    x, y = [], {t: [] for t in LEADS}
    for cycle in TUNING:
        s, v, a = trace(cycle)
        for k in samples(s, v):
            x.append(features(s, v, a, k, spans))
            for t in LEADS:
                y[t].append(s[k + int(round(t / DT))] - s[k] - v[k] * t)
    return {t: np.linalg.lstsq(np.array(x), np.array(y[t]), rcond=None)[0] for t in LEADS}


def errors():
    """{forecast: {lead: (position errors, speed errors)}} over the held-out windows."""
    coefficients = {name: fit_least_squares(spans) for name, spans in LINEAR_MODELS.items()}
    out = {f: {t: ([], []) for t in LEADS} for f in (*FORECASTS, *LINEAR_MODELS)}
    n = int(round(max(LEADS) / DT)) + 1
    for cycle in HELD_OUT:
        s, v, a = trace(cycle)
        for k in samples(s, v):
            for f in FORECASTS:
                ps, pv = predict(f, s[k], v[k], a[k], n)
                for t in LEADS:
                    i = int(round(t / DT))
                    out[f][t][0].append(ps[i] - s[k + i])
                    out[f][t][1].append(pv[i] - v[k + i])
            for name, spans in LINEAR_MODELS.items():
                x = features(s, v, a, k, spans)
                for t in LEADS:
                    i = int(round(t / DT))
                    out[name][t][0].append(s[k] + v[k] * t + x @ coefficients[name][t] - s[k + i])
                    out[name][t][1].append(np.nan)      # a position model only
    return out


def check_against_eco_core():
    for v0, a0 in ((12.0, 0.8), (6.0, -1.5)):
        p = ecotraj.horizon_problem(0.0, 0.0, leader=[30.0, v0, a0], horizon=25.0, dt=DT)
        ps, pv = predict("constant-acceleration", 30.0, v0, a0, len(p["leader_v"]))
        assert np.allclose(ps, p["leader_s"], atol=1e-9) and np.allclose(pv, p["leader_v"], atol=1e-12)


if __name__ == "__main__":
    check_against_eco_core()
    e = errors()
    print("| forecast | " + " | ".join(f"{t} s" for t in LEADS) + " |")
    print("| --- |" + " ---: |" * len(LEADS))
    for f, by_lead in e.items():
        cells = []
        for t in LEADS:
            ds, dv = (np.asarray(x) for x in by_lead[t])
            speed = "" if np.isnan(dv).all() else f", {np.sqrt(np.mean(dv ** 2)):.2f}"
            cells.append(f"{np.sqrt(np.mean(ds ** 2)):.1f} ({np.mean(ds):+.1f}){speed}")
        print(f"| {f} | " + " | ".join(cells) + " |")
    print(f"\n{len(e['constant-speed'][1][0])} forecasts: RMS position error in m (mean error in m, "
          "+ ahead of the leader), RMS speed error in m/s")
