"""Usage: python diagnose.py

Where a longer horizon's extra fuel goes, on two tuning scenarios (truck, MANHATTAN, the
`sqp` preset with `decaying-acceleration:3`; two controls on the flat road): fuel, the brake's and the traction's specific
work, the share of steps at the band's upper side, the mean gap, and the forecast's speed
error t s ahead (the decaying forecast from the leader's recorded speed and its central
difference acceleration, against the recorded speed t s later)."""
import numpy as np

import ecotraj

DT = 0.1


def forecast_error(lv: np.ndarray, t: float, tau: float = 3.0) -> float:
    """RMS error (m/s) of the decaying-acceleration forecast t s ahead."""
    la = np.gradient(lv, DT)
    k = int(round(t / DT))
    pred = np.maximum(lv[:-k] + la[:-k] * tau * (1 - np.exp(-t / tau)), 0.0)
    return float(np.sqrt(np.mean((pred - lv[k:]) ** 2)))


def row(road: str, horizon: float, fade, what: str = "sqp preset", **settings):
    r = ecotraj.simulate("truck", "MANHATTAN", road, "sqp", horizon=horizon, forecast="decaying-acceleration:3",
                         tracking_fade=fade, **settings)
    t, e = r.trajectory, r.summary["ego"]
    v, u, b, term = (np.asarray(t[k]) for k in ("v", "u", "b", "headway_term"))
    return (f"| {what} | {road} | {horizon:g} | {'none' if fade is None else fade} | {e['l_per_100km']:.3f} "
            f"| {np.sum(b * v) * DT / 1e3:.3f} | {np.sum(np.maximum(u, 0) * v) * DT / 1e3:.3f} "
            f"| {100 * np.mean(term > r.summary['settings']['d_max'] - 5):.1f} | {np.mean(np.asarray(t['gap'])):.1f} |"), np.asarray(t["leader_v"])


if __name__ == "__main__":
    print("| problem | road | H (s) | fade (s) | L/100km | brake work (kJ/kg) | traction work (kJ/kg) | steps within 5 m of d_max (%) | mean gap (m) |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    lv = None
    for road, h, fade in (("steep", 5, None), ("steep", 20, None), ("steep", 20, 2.0),
                          ("flat", 5, 2.0), ("flat", 20, 2.0)):
        line, lv = row(road, h, fade)
        print(line)
    # Controls: a wider band's upper side, and the problem without the jerk rows and the
    # terminal safe-stopping condition (the paper's, with the preset's credit).
    for h in (5, 20):
        print(row("flat", h, 2.0, "d_max = 200 m", d_max=200.0)[0])
    for h in (5, 20):
        print(row("flat", h, 2.0, "paper-nlp + credit", preset="paper-nlp", terminal_cost="energy-credit:0.5")[0])
    print("\nforecast speed error (RMS, m/s), MANHATTAN's leader: "
          + ", ".join(f"{t:g} s ahead {forecast_error(lv, t):.2f}" for t in (1, 5, 10, 20))
          + f"; the leader's RMS speed {np.sqrt(np.mean(lv ** 2)):.2f} m/s")
