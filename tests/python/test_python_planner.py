"""A Python object with plan(problem) -> dict, run by the Rust closed loop."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ecotraj
from conftest import SHORT

PROBLEM_FLOATS = (
    "dt", "s0", "v0", "a_prev", "w1", "w2", "w3", "d_min", "d_max", "time_headway", "a_min",
    "a_max", "k1", "k2", "k3", "v_max", "u_max", "b_max", "idle_rate",
)


class HoldSpeed:
    """Plans to close the speed gap to the leader's current speed at a gentle rate, then to
    hold it: a simple, feasible planner that needs no solver."""

    name = "hold"

    def __init__(self):
        self.calls = 0
        self.resets = 0
        self.problems = []

    def reset(self):
        self.resets += 1

    def plan(self, p):
        self.calls += 1
        if self.calls <= 2:
            self.problems.append(p)
        n, dt = p["stages"], p["dt"]
        a_target = np.clip((p["leader_v"][0] - p["v0"]) / 2.0, -1.0, 1.0)
        a = np.full(n, a_target)
        s = np.empty(n)
        v = np.empty(n)
        s[0], v[0] = p["s0"], p["v0"]
        for i in range(n - 1):
            s[i + 1] = s[i] + v[i] * dt + a[i] * dt * dt / 2
            v[i + 1] = max(v[i] + a[i] * dt, 0.0)
        r = p["k1"] * v**2 + p["k2"] * np.cos(p["grade"]) + p["k3"] * np.sin(p["grade"])
        u = np.maximum(a + r, 0.0)
        b = np.maximum(-(a + r), 0.0)
        return {"s": s, "v": v, "a": a, "u": u, "b": b, "status": "converged", "iterations": 1, "kkt_residual": 0.0}


def test_python_planner_runs_in_the_rust_loop():
    planner = HoldSpeed()
    r = ecotraj.simulate(**SHORT, planner=planner)
    assert planner.resets == 1
    assert planner.calls >= r.steps == 400  # emergency re-plans may add calls
    assert r.summary["planner"] == "hold"
    assert r.summary["settings"]["preset"] == "sqp"  # a Python planner gets the NLP's settings
    assert r.summary["ego"]["planner_failures"] == 0
    assert set(r.trajectory["status"]) == {"converged"}
    # The protocol dict, as documented.
    p = planner.problems[0]
    assert isinstance(p["stages"], int) and p["stages"] == 50
    for k in PROBLEM_FLOATS:
        assert isinstance(p[k], float), k
    assert len(p["fuel_o"]) == 5 and len(p["fuel_c"]) == 3
    for k in ("leader_s", "leader_v", "grade"):
        assert isinstance(p[k], np.ndarray) and p[k].dtype == np.float64 and p[k].shape == (50,)
    # Lists work as well as arrays in the return value, and a preset can be chosen.
    class Listy(HoldSpeed):
        def plan(self, p):
            return {k: (list(v) if isinstance(v, np.ndarray) else v) for k, v in super().plan(p).items()}

    r2 = ecotraj.simulate(**SHORT, planner=Listy(), preset="qp")
    assert r2.summary["ego"]["fuel_ml"] == pytest.approx(r.summary["ego"]["fuel_ml"], rel=1e-12)


def test_a_failed_plan_is_recorded_and_the_run_goes_on():
    class Flaky(HoldSpeed):
        def plan(self, p):
            out = super().plan(p)
            if self.calls % 7 == 0:
                out = {k: np.full(p["stages"], np.nan) for k in "svaub"} | {"status": "failed"}
            return out

    r = ecotraj.simulate(**SHORT, planner=Flaky())
    assert r.summary["ego"]["planner_failures"] > 0
    assert "failed" in set(r.trajectory["status"])


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda out: "not a dict", "must return a dict"),
        (lambda out: {k: v for k, v in out.items() if k != "u"}, "no `u`"),
        (lambda out: {**out, "v": out["v"][:-1]}, "has 49 values"),
        (lambda out: {**out, "a": np.where(np.arange(len(out["a"])) == 3, np.inf, out["a"])}, "`a[3]` is inf"),
        (lambda out: {**out, "status": "great"}, "`status` must be one of"),
        (lambda out: {**out, "s": out["s"] + 5.0}, "must start at the current state"),
        (lambda out: {**out, "b": ["x"] * len(out["b"])}, "`b` must be a 1-D array"),
    ],
)
def test_a_bad_return_is_a_typed_error(damage, message):
    class Broken(HoldSpeed):
        def plan(self, p):
            return damage(super().plan(p))

    with pytest.raises(ecotraj.PlannerError, match=re.escape(message)):
        ecotraj.simulate(**SHORT, planner=Broken())


def test_a_planner_exception_propagates_unchanged():
    class Raises(HoldSpeed):
        def plan(self, p):
            raise RuntimeError("solver exploded")

    with pytest.raises(RuntimeError, match="solver exploded"):
        ecotraj.simulate(**SHORT, planner=Raises())


def test_not_a_planner():
    with pytest.raises(ecotraj.InvalidParameterError, match="plan"):
        ecotraj.simulate(**SHORT, planner=object())
    with pytest.raises(ecotraj.UnknownNameError, match="known: .*qp"):
        ecotraj.simulate(**SHORT, planner="simplex")


def test_nlp_without_its_module_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ecotraj.nlp", None)  # as if the module were absent
    with pytest.raises(ecotraj.EcoError, match="nlp"):
        ecotraj.simulate(**SHORT, planner="nlp")


def test_ctrl_c_stops_a_long_run():
    # A full HWFET run of the SQP with a 20 s horizon takes seconds; SIGINT after 0.5 s must
    # stop it at the next check.
    code = textwrap.dedent(
        """
        import os, signal, threading, time, ecotraj
        threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        t = time.perf_counter()
        try:
            ecotraj.simulate("truck", "HWFET", "steep", planner="sqp", horizon=20.0)
            print("finished", round(time.perf_counter() - t, 2))
        except KeyboardInterrupt:
            print("interrupted", round(time.perf_counter() - t, 2))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.startswith("interrupted"), out.stdout + out.stderr
    assert float(out.stdout.split()[1]) < 3.0


class Liar:
    """Reports a converged plan whose accelerations no vehicle can drive (1e300 m/s^2)."""

    name = "liar"

    def plan(self, p):
        n = p["stages"]
        s = np.full(n, p["s0"])
        v = np.full(n, p["v0"])
        a = np.full(n, 1e300)
        return {"s": s, "v": v, "a": a, "u": a.copy(), "b": np.zeros(n), "status": "converged"}


def test_a_lying_planner_is_clamped_to_the_vehicle_and_its_collision_counted():
    r = ecotraj.simulate(planner=Liar(), **SHORT)
    e, t = r.summary["ego"], r.trajectory
    # Every action was beyond the traction limit: clamped to it, and counted.
    assert e["clamped_actions"] == r.steps
    assert bool(np.all(t["clamped"]))
    v, grade = t["v"], t["grade"]
    truck = ecotraj.Vehicle.preset("truck")
    r_res = truck.k1 * v**2 + truck.k2 * np.cos(grade) + truck.k3 * np.sin(grade)
    top = np.minimum(truck.u_max - r_res, (truck.v_max - v) / 0.1)
    assert np.all(t["a"] <= top + 1e-9) and np.all(v <= truck.v_max + 1e-9)
    # Driving at full traction the ego reaches the leader: the overlap is counted, not hidden.
    if e["min_gap_m"] <= 0:
        assert e["collisions"] >= 1
    assert e["collisions"] == int(np.sum(np.diff(np.concatenate([[0], (t["gap"] <= 0).astype(int)])) == 1))
