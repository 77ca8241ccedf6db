"""Tests of the CasADi NLP reference planner (ecotraj.nlp). Standalone: no Rust module needed."""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")

_PY = Path(__file__).resolve().parents[2] / "python"


def _load_nlp():
    try:
        return importlib.import_module("ecotraj.nlp")
    except ImportError:
        pass
    if str(_PY) not in sys.path:
        sys.path.insert(0, str(_PY))
    try:
        return importlib.import_module("ecotraj.nlp")
    except ImportError:
        # The package __init__ may need the compiled Rust module: load the file on its own.
        spec = importlib.util.spec_from_file_location("ecotraj_nlp_standalone", _PY / "ecotraj" / "nlp.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        return mod


nlp = _load_nlp()

G = 9.81
# data/README.md, paper appendix (checked against the authors' code).
VEHICLES = {
    "truck": dict(M=4800.0, Av=2.5, rho=1.184, Cd=0.6, mu=0.006, v_max=27.0, u_max=3.0, idle=0.058,
                  o=[3.35052784e-1, 9.09017093e-3, 3.75745106e-8, 3.49357492e-8, 6.97402869e-8],
                  c=[1.65498859e-1, 3.60700787e-1, 2.42297665e-4]),
    "sedan": dict(M=1200.0, Av=2.5, rho=1.184, Cd=0.32, mu=0.015, v_max=30.0, u_max=9.0, idle=0.052,
                  o=[1.46269884e-1, 1.02544085e-2, -9.2819697e-4, 2.154232e-5, -4.242666666666667e-7],
                  c=[0.07224, 0.09681, 0.001075]),
}


def steep(s):
    s = np.asarray(s, dtype=float)
    return (0.02 + 0.05 * np.sin(2 * np.pi * s / 2380) + 0.02 * np.sin(2 * np.pi * s / 1860)
            + 0.01 * np.sin(2 * np.pi * s / 1430))


def make_problem(vehicle="truck", road="steep", n=50, s0=1000.0, v0=15.0, gap=50.0, leader_acc=0.3,
                 weights=(0.1, 5.0, 10.0), band=(10.0, 110.0)):
    """A horizon problem: the leader `gap` m ahead of the headway point, at constant acceleration."""
    veh = VEHICLES[vehicle]
    dt = 0.1
    t = dt * np.arange(n)
    vl = np.maximum(v0 + leader_acc * t, 0.0)
    sl = s0 + gap + 1.5 * v0 + v0 * t + 0.5 * leader_acc * t * t
    grade = steep(s0 + v0 * t) if road == "steep" else np.zeros(n)
    return dict(
        dt=dt, s0=s0, v0=v0, a_prev=0.0, w1=weights[0], w2=weights[1], w3=weights[2],
        d_min=band[0], d_max=band[1], time_headway=1.5, a_min=-3.0, a_max=2.0,
        k1=veh["Cd"] * veh["rho"] * veh["Av"] / (2 * veh["M"]), k2=veh["mu"] * G, k3=G,
        v_max=veh["v_max"], u_max=veh["u_max"], b_max=5.0, idle_rate=veh["idle"], stages=n,
        fuel_o=list(veh["o"]), fuel_c=list(veh["c"]), leader_s=sl, leader_v=vl, grade=grade,
    )


def shifted(problem, plan, executed_a=None):
    """The next step's problem: the ego advanced along the plan's first step, the leader
    prediction one stage on (its last stage extrapolated), the grade at the shifted plan."""
    p = dict(problem)
    dt = p["dt"]
    a = plan["a"][0] if executed_a is None else executed_a
    p["s0"] = p["s0"] + p["v0"] * dt + 0.5 * a * dt * dt
    p["v0"] = p["v0"] + a * dt
    ls, lv = np.asarray(p["leader_s"]), np.asarray(p["leader_v"])
    p["leader_s"] = np.append(ls[1:], ls[-1] + lv[-1] * dt + 0.5 * (lv[-1] - lv[-2]) * dt)
    p["leader_v"] = np.append(lv[1:], 2 * lv[-1] - lv[-2])
    pos = np.append(plan["s"][1:], plan["s"][-1])
    p["grade"] = steep(pos) if np.any(problem["grade"]) else np.zeros(p["stages"])
    p["a_prev"] = a
    return p


def assert_feasible(problem, plan, tol=1e-6):
    ev = nlp.evaluate_trajectory(problem, plan)
    assert ev["initial_violation"] <= tol
    assert ev["dynamics_violation"] <= tol, ev
    assert ev["bound_violation"] <= tol, ev
    return ev


def assert_finite_plan(plan, n):
    for k in ("s", "v", "a", "u", "b"):
        arr = np.asarray(plan[k])
        assert arr.shape == (n,), k
        assert np.all(np.isfinite(arr)), k
    assert isinstance(plan["iterations"], int)
    assert plan["status"] in ("converged", "max_iterations", "infeasible_softened", "failed")


@pytest.fixture(scope="module")
def planners():
    out = {"paper": nlp.NlpPlanner("paper"), "tuned": nlp.NlpPlanner("tuned")}
    if nlp.fatrop_available():
        out["fatrop"] = nlp.NlpPlanner("fatrop")
    return out


@pytest.mark.parametrize("vehicle", ["truck", "sedan"])
@pytest.mark.parametrize("road", ["flat", "steep"])
@pytest.mark.parametrize("config", ["paper", "tuned", "fatrop"])
def test_converges_feasible_and_kkt(planners, vehicle, road, config):
    if config not in planners:
        pytest.skip("no fatrop in this CasADi build")
    pl = planners[config]
    pl.reset()
    p = make_problem(vehicle, road)
    r = pl.plan(p)
    assert r["status"] == "converged", r["solver_status"]
    assert r["s"][0] == p["s0"] and r["v"][0] == p["v0"]
    ev = assert_feasible(p, r)
    assert ev["gap_violation"] <= 1e-6 and ev["gap_excess"] <= 1e-6
    assert ev["stationarity"] <= 1e-6, ev
    assert ev["sign_violation"] <= 1e-6, ev
    assert math.isclose(r["objective"], ev["objective"], rel_tol=1e-12)
    assert r["kkt_residual"] <= 1e-6
    assert r["iterations"] > 0


def test_band_binding_holds():
    """A braking leader close ahead: the lower side is active but can be met."""
    p = make_problem("truck", "steep", gap=12.0, leader_acc=-1.5)
    r = nlp.NlpPlanner("paper").plan(p)
    assert r["status"] == "converged"
    ev = assert_feasible(p, r)
    assert ev["gap_violation"] <= 1e-6
    term = p["leader_s"][1:] - (r["s"][1:] + 1.5 * r["v"][1:])
    assert term.min() < p["d_min"] + 1e-3  # the band binds somewhere
    assert ev["stationarity"] <= 1e-6 and ev["sign_violation"] <= 1e-6


@pytest.mark.parametrize("config", ["paper", "tuned", "fatrop"])
def test_start_inside_d_min_is_softened(config):
    if config == "fatrop" and not nlp.fatrop_available():
        pytest.skip("no fatrop")
    p = make_problem("truck", "steep", v0=20.0, gap=2.0, leader_acc=-2.0)
    r = nlp.NlpPlanner(config).plan(p)
    assert_finite_plan(r, p["stages"])
    assert r["status"] == "infeasible_softened"
    assert r["gap_violation"] > 1e-6 and r["penalty"] > 0
    assert_feasible(p, r)


def test_solver_failure_returns_finite_plan():
    # The current speed is far above v_max: V_1 <= v_max cannot hold, whatever the plan.
    p = make_problem("truck", "flat", v0=40.0)
    for config in ("paper", "tuned"):
        r = nlp.NlpPlanner(config).plan(p)
        assert r["status"] == "failed"
        assert_finite_plan(r, p["stages"])
        assert r["s"][0] == p["s0"] and r["v"][0] == p["v0"]


def test_iteration_limit_maps_to_max_iterations():
    p = make_problem("sedan", "steep")
    r = nlp.NlpPlanner("paper", max_iter=2).plan(p)
    assert r["status"] == "max_iterations"
    assert_finite_plan(r, p["stages"])
    if nlp.fatrop_available():
        r = nlp.NlpPlanner("fatrop", max_iter=2).plan(p)
        assert r["status"] == "max_iterations"
        assert_finite_plan(r, p["stages"])


def test_warm_start_reduces_iterations_and_reset_forgets_it():
    p1 = make_problem("truck", "steep", leader_acc=0.5)
    warm = nlp.NlpPlanner("tuned")
    r1 = warm.plan(p1)
    p2 = shifted(p1, r1)
    r2 = warm.plan(p2)
    cold = nlp.NlpPlanner("tuned")
    c2 = cold.plan(p2)
    assert r2["status"] == c2["status"] == "converged"
    assert r2["iterations"] < c2["iterations"]
    assert math.isclose(r2["objective"], c2["objective"], rel_tol=1e-6)
    warm.reset()
    assert warm.plan(p2)["iterations"] == c2["iterations"]
    # The paper configuration's primal warm start must not change the optimum either.
    paper = nlp.NlpPlanner("paper")
    paper.plan(p1)
    assert math.isclose(paper.plan(p2)["objective"], c2["objective"], rel_tol=1e-6)


@pytest.mark.parametrize("vehicle", ["truck", "sedan"])
def test_configs_reach_the_same_optimum_over_a_closed_loop(vehicle):
    configs = ["paper", "tuned"] + (["fatrop"] if nlp.fatrop_available() else [])
    pls = {c: nlp.NlpPlanner(c) for c in configs}
    p = make_problem(vehicle, "steep", leader_acc=0.4)
    for _ in range(6):
        plans = {c: pl.plan(p) for c, pl in pls.items()}
        ref = plans["paper"]
        assert ref["status"] == "converged"
        for c, r in plans.items():
            assert r["status"] == ref["status"], c
            total = r["objective"] + r["penalty"]
            ref_total = ref["objective"] + ref["penalty"]
            assert abs(total - ref_total) <= 1e-6 * abs(ref_total), c
            for k in ("s", "v", "a", "u", "b"):
                assert np.max(np.abs(np.asarray(r[k]) - ref[k])) <= 1e-4, (c, k)
        p = shifted(p, ref)


def test_quadratic_limit_matches_numpy_least_squares():
    """With w3 = 0 and the band out of reach, the NLP is the QP
    min sum w1 (V - VL)^2 + w2 A^2 over A_0..A_{N-2} (A_{N-1} = B = 0): check it in numpy."""
    n = 40
    p = make_problem("truck", "flat", n=n, v0=12.0, leader_acc=0.8, weights=(0.1, 2.0, 0.0),
                     band=(-1e6, 1e6))
    r = nlp.NlpPlanner("paper").plan(p)
    assert r["status"] == "converged"
    dt, w1, w2 = p["dt"], p["w1"], p["w2"]
    # V = v0 + L A with L[i, j] = dt for j < i.
    L = np.tril(np.ones((n, n - 1)), -1) * dt
    lhs = w1 * L.T @ L + w2 * np.eye(n - 1)
    rhs = w1 * L.T @ (p["leader_v"] - p["v0"])
    a = np.linalg.solve(lhs, rhs)
    v = p["v0"] + L @ a
    assert np.all(a >= 0)  # accelerating: no brake, so B = 0 is right
    a_full = np.append(a, 0.0)
    expected = float(np.sum(w1 * (v - p["leader_v"]) ** 2 + w2 * a_full**2))
    assert math.isclose(r["objective"], expected, rel_tol=1e-6)
    assert np.max(np.abs(r["a"] - a_full)) <= 1e-5
    assert np.max(np.abs(r["v"] - v)) <= 1e-6
    # B = 0 is a degenerate bound here (zero cost gradient there), so the interior point
    # leaves it at about sqrt(barrier) ~ 3e-5: immaterial for the objective (w2 B^2 ~ 1e-9).
    assert np.max(np.abs(r["b"])) <= 1e-4


def test_evaluate_trajectory_flags_a_non_optimal_plan():
    p = make_problem("sedan", "steep")
    r = nlp.NlpPlanner("paper").plan(p)
    bad = {k: np.array(r[k], dtype=float) for k in ("s", "v", "a", "u", "b")}
    # Perturb the accelerations and re-integrate: still feasible, no longer optimal.
    bad["a"][1:-1] += 0.05
    dt = p["dt"]
    for i in range(p["stages"] - 1):
        bad["s"][i + 1] = bad["s"][i] + bad["v"][i] * dt + 0.5 * bad["a"][i] * dt * dt
        bad["v"][i + 1] = bad["v"][i] + bad["a"][i] * dt
    need = bad["a"] + p["k1"] * bad["v"] ** 2 + p["k2"] * np.cos(p["grade"]) + p["k3"] * np.sin(p["grade"])
    bad["u"], bad["b"] = np.maximum(need, 0), np.maximum(-need, 0)
    ev = nlp.evaluate_trajectory(p, bad)
    assert ev["dynamics_violation"] <= 1e-9
    assert ev["stationarity"] > 1e-3
    assert ev["objective"] > r["objective"]
    broken = dict(bad, v=bad["v"] + 0.1)
    assert nlp.evaluate_trajectory(p, broken)["dynamics_violation"] > 1e-3


def test_planner_protocol_and_horizons():
    pl = nlp.NlpPlanner()
    assert pl.name == "nlp" and nlp.NlpPlanner("paper").name == "nlp-paper"
    for n in (20, 100):
        p = make_problem("truck", "steep", n=n)
        r = pl.plan(p)
        assert r["status"] == "converged"
        assert_finite_plan(r, n)
    pl.reset()


@pytest.mark.parametrize(
    "change, match",
    [
        ({"dt": 0.0}, "dt"),
        ({"d_min": 200.0}, "d_min"),
        ({"a_min": 3.0}, "a_min"),
        ({"v0": float("nan")}, "v0"),
        ({"stages": 49}, "leader_s"),
        ({"stages": 1}, "stages"),
        ({"fuel_o": [1.0, 2.0]}, "fuel_o"),
        ({"grade": np.full(50, np.inf)}, "grade"),
        ({"w1": "heavy"}, "w1"),
    ],
)
def test_bad_problem_raises_value_error(change, match):
    p = make_problem()
    p.update(change)
    with pytest.raises(ValueError, match=match):
        nlp.NlpPlanner("paper").plan(p)


def test_missing_field_and_bad_options_raise_value_error():
    p = make_problem()
    del p["leader_v"]
    with pytest.raises(ValueError, match="leader_v"):
        nlp.NlpPlanner("paper").plan(p)
    with pytest.raises(ValueError, match="config"):
        nlp.NlpPlanner("fast")
    with pytest.raises(ValueError, match="tol"):
        nlp.NlpPlanner(tol=-1.0)
    with pytest.raises(ValueError, match="max_iter"):
        nlp.NlpPlanner(max_iter=0)
    with pytest.raises(ValueError, match="solver"):
        nlp.NlpPlanner(solver="snopt")


def test_gap_penalties_are_the_problems():
    """The problem's penalties, by default eco-core's 1e4 per metre below d_min and 1e3 above
    d_max (DESIGN.md): with 1e2 above, the fuel term buys lag beyond d_max when the leader pulls
    away; with 1e3 the band's upper side holds."""
    assert nlp.default_penalties() == (1e4, 1e3)
    assert nlp.validate_problem(make_problem())["penalty_above"] == 1e3
    p = make_problem("truck", "steep", v0=15.0, gap=105.0, leader_acc=1.0)
    hard = nlp.NlpPlanner("tuned").plan(p)
    assert hard["status"] == "converged"
    assert hard["gap_excess"] <= 1e-9 and hard["penalty"] <= 1e-6  # tuned: no bound relaxation
    term = p["leader_s"][1:] - (hard["s"][1:] + 1.5 * hard["v"][1:])
    assert term.max() > p["d_max"] - 1e-3  # the upper side binds
    cheap = nlp.NlpPlanner("tuned").plan({**p, "penalty_above": 1e2})
    assert cheap["status"] == "infeasible_softened" and cheap["gap_excess"] > 0.1
    assert cheap["objective"] < hard["objective"]  # the lag was bought with fuel


def test_the_problem_dict_carries_the_penalties_to_every_planner():
    """A Rust problem dict holds the band's penalties (eco-core's defaults), and the Rust side
    reads them back from a dict: a penalty out of range is refused naming it, by the Rust
    planners as by the NLP."""
    _core = pytest.importorskip("ecotraj._core")
    rust_problem = _core.horizon_problem(100.0, 15.0, leader=(160.0, 12.0, 0.0))
    assert (rust_problem["penalty_below"], rust_problem["penalty_above"]) == nlp.default_penalties()
    p = make_problem()
    for key in ("penalty_below", "penalty_above"):
        with pytest.raises(_core.InvalidParameterError, match=key):
            _core.solve_horizon("sqp", {**p, key: -1.0})
        with pytest.raises(ValueError, match=key):
            nlp.NlpPlanner("tuned").plan({**p, key: 0.0})


def test_bound_relaxation_is_not_softening():
    """The paper configuration keeps IPOPT's bound relaxation (1e-8 relative: 1.1e-6 m on
    d_max = 110 m); a plan that sits there with zero slack is still a hard plan."""
    p = make_problem("truck", "steep", v0=15.0, gap=105.0, leader_acc=1.0)
    r = nlp.NlpPlanner("paper").plan(p)
    assert 1e-6 < r["gap_excess"] < 2e-6
    assert r["status"] == "converged"
