"""Usage (from the repository's root; OUT.jsonl is resumable, the table follows the runs):

    python results/analog_forecast/analog.py OUT.jsonl --mode mean|ensemble|stop-credit
        [--k 32] [--horizons 5,10,20] [--credit 1 --look 20] [--cycles C,..]

A probe of the causal gap, built on the planner protocol (no planner setting). The leader's
analogs are the K samples of the tuning cycles' leader traces (leave-one-cycle-out, as the
`learned` forecast) whose speed and speed changes over the last 1, 3 and 10 s are nearest the
leader's now.

- `mean`: the `sqp` planner (the `sqp` preset, horizon H) plans once on the analogs' mean
  future, a nearest-neighbour estimate of the leader's expected future. Each analog's speed
  change over the horizon, added to the leader's speed now, is blended with the
  `decaying-acceleration:3` forecast (weight exp(-t / 3 s) on the latter) and integrated to
  positions.
- `ensemble`: it plans on each analog's future so built (one warm-started planner per
  analog) and executes the mean of the plans' first accelerations: a hedge across futures.
- `stop-credit`: the `sqp` preset as it is (constant acceleration), with the energy credit's
  scale set each step to CREDIT x (1 - p), p the share of analogs whose leader comes within
  0.5 m/s of a stop in the LOOK s after the horizon: kinetic energy that a stop will brake
  away is worth less.

The closed loop runs with emergency braking off: its supervisor checks a plan against the
forecast of the problem it handed out, which is not the one planned on here. Safety is
judged by the steps below d_min, which the table counts. The bounds are those of
`results/terminal_cost*`."""
import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ecotraj import _core
from ecotraj.simulation import load_cycle, load_road, simulate

HERE = os.path.dirname(os.path.abspath(__file__))
TUNING = ("HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN")
DT = 0.1
BLEND_S = 3.0
NOMINAL = "decaying-acceleration:3"
#: Feature i: the speed (scaled by 5 m/s) and its change over the last LOOK_BACK[i] samples
#: (scaled by SCALE[i] m/s).
LOOK_BACK, SCALE = (10, 30, 100), (1.0, 2.0, 4.0)


def features(v_past):
    """The features of the last sample of a speed record (m/s, step DT)."""
    v = v_past[-1]
    return np.array([v / 5.0] + [(v - v_past[max(len(v_past) - 1 - k, 0)]) / s for k, s in zip(LOOK_BACK, SCALE)])


class Library:
    """Every 0.5 s of the cycles' leader traces: its features and its next `stages` speed
    changes."""

    def __init__(self, cycles, stages, stride=5):
        feats, futures = [], []
        for name in cycles:
            c = load_cycle(name)
            v = np.asarray(_core.leader_trace(c, load_road("flat"), DT, 0.0, c.duration)["v"])
            padded = np.concatenate([v, np.full(stages, v[-1])])
            for j in range(0, len(v), stride):
                feats.append(features(v[: j + 1]))
                futures.append(padded[j: j + stages] - v[j])
        self.features, self.futures = np.array(feats), np.array(futures)

    def nearest(self, f, k):
        d = ((self.features - f) ** 2).sum(axis=1)
        return self.futures[np.argpartition(d, k)[:k]]


class AnalogPlanner:
    def __init__(self, vehicle, test_cycle, horizon, mode, k, credit=1.0, look=20.0):
        self.stages, self.mode, self.k, self.credit = int(round(horizon / DT)), mode, k, credit
        self.look = int(round(look / DT)) if mode == "stop-credit" else 0
        self.library = Library([c for c in TUNING if c != test_cycle], self.stages + self.look)
        count = k if mode == "ensemble" else 1
        forecast = "constant-acceleration" if mode == "stop-credit" else NOMINAL
        self.planners = [_core.Planner("sqp", vehicle, horizon, "sqp", forecast=forecast) for _ in range(count)]
        self.weight = np.exp(-np.arange(self.stages) * DT / BLEND_S)
        self.name = f"sqp-analog-{mode}"
        self.past = []

    def reset(self):
        self.past = []
        for p in self.planners:
            p.reset()

    def with_future(self, problem, dv):
        nominal = np.asarray(problem["leader_v"])
        v = self.weight * nominal + (1.0 - self.weight) * np.maximum(nominal[0] + dv[: self.stages], 0.0)
        s = np.empty_like(v)
        s[0] = problem["leader_s"][0]
        s[1:] = s[0] + np.cumsum(v[1:] * DT)
        return dict(problem, leader_v=v, leader_s=s)

    def plan(self, problem):
        self.past.append(float(problem["leader_v"][0]))
        futures = self.library.nearest(features(np.asarray(self.past)), self.k)
        if self.mode == "stop-credit":
            after = np.maximum(problem["leader_v"][0] + futures[:, self.stages:], 0.0)
            p_stop = float(np.mean(after.min(axis=1) < 0.5))
            cost = {"kind": "energy-credit", "scale": self.credit * (1.0 - p_stop)}
            return self.planners[0].plan(dict(problem, terminal_cost=cost))
        if self.mode == "mean":
            return self.planners[0].plan(self.with_future(problem, futures.mean(axis=0)))
        plans = [p.plan(self.with_future(problem, dv)) for p, dv in zip(self.planners, futures)]
        usable = [x for x in plans if x["status"] in ("converged", "max_iterations")] or plans
        out = dict(usable[0])
        out["a"] = np.array(out["a"], dtype=float)
        out["a"][0] = float(np.mean([x["a"][0] for x in usable]))
        return out


def label(mode, k, credit, look):
    return f"stop-credit {credit:g} x (1 - p), {look:g} s, K = {k}" if mode == "stop-credit" else f"{mode}, K = {k}"


def run(vehicle, cycle, road, horizon, mode, k, credit, look):
    planner = AnalogPlanner(vehicle, cycle, horizon, mode, k, credit, look)
    r = simulate(vehicle, cycle, road, planner=planner, horizon=horizon, preset="sqp", emergency_braking=False)
    e = r.summary["ego"]
    return dict(vehicle=vehicle, cycle=cycle, road=road, horizon_s=horizon, probe=label(mode, k, credit, look),
                fuel_ml=e["fuel_ml"], distance_m=e["distance_m"], below_d_min=e["acc_violations_below"],
                min_gap_m=e["min_gap_m"], rms_accel_m_s2=e["rms_accel_m_s2"], travel_time_s=e["travel_time_s"])


def table(out):
    bounds = {}
    for folder in ("terminal_cost", "terminal_cost_heldout"):
        for line in open(os.path.join(HERE, "..", folder, "bounds.jsonl")):
            b = json.loads(line)
            bounds[tuple(b["inputs"][k] for k in ("vehicle", "cycle", "road"))] = b["summary"]
    sums = {}
    for line in open(out):
        r = json.loads(line)
        b = bounds[(r["vehicle"], r["cycle"], r["road"])]
        a = sums.setdefault((r["vehicle"], r["probe"], r["horizon_s"]), np.zeros(7))
        a += [r["fuel_ml"], r["distance_m"], b["fuel_ml"], b["distance_m"], r["below_d_min"],
              r["rms_accel_m_s2"] ** 2 * r["travel_time_s"], r["travel_time_s"]]
    print("| vehicle | probe | H (s) | above bound (%) | below d_min | RMS accel (m/s^2) |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for (v, m, h), a in sorted(sums.items()):
        print(f"| {v} | {m} | {h:g} | {100 * ((a[0] / a[1]) / (a[2] / a[3]) - 1):+.2f} | {int(a[4])} | "
              f"{(a[5] / a[6]) ** 0.5:.3f} |")


def arguments():
    a = argparse.ArgumentParser(description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("out")
    a.add_argument("--mode", choices=("mean", "ensemble", "stop-credit"), required=True)
    a.add_argument("--k", type=int, default=32)
    a.add_argument("--horizons", default="5,10,20")
    a.add_argument("--credit", type=float, default=1.0)
    a.add_argument("--look", type=float, default=20.0)
    a.add_argument("--cycles", default=",".join(TUNING))
    a.add_argument("--one", nargs=4, metavar=("VEHICLE", "CYCLE", "ROAD", "H"), help=argparse.SUPPRESS)
    return a.parse_args()


if __name__ == "__main__":
    args = arguments()
    if args.one:  # a single run, in its own process
        v, c, r, h = args.one
        print(json.dumps(run(v, c, r, float(h), args.mode, args.k, args.credit, args.look)))
        sys.exit()
    probe = label(args.mode, args.k, args.credit, args.look)
    done = set()
    if os.path.exists(args.out):
        done = {(r["vehicle"], r["cycle"], r["road"], r["horizon_s"], r["probe"]) for r in map(json.loads, open(args.out))}
    jobs = [(v, c, r, float(h)) for v in ("sedan", "truck") for c in args.cycles.split(",") for r in ("flat", "steep")
            for h in args.horizons.split(",") if (v, c, r, float(h), probe) not in done]
    options = ["--mode", args.mode, "--k", str(args.k), "--credit", str(args.credit), "--look", str(args.look)]

    def one(job):
        command = [sys.executable, os.path.abspath(__file__), args.out, *options, "--one", *map(str, job)]
        return subprocess.run(command, capture_output=True, text=True, check=True).stdout.strip()

    with ThreadPoolExecutor(2) as pool, open(args.out, "a") as f:
        for line in pool.map(one, jobs):
            f.write(line + "\n")
            f.flush()
    table(args.out)
