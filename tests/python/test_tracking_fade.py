"""The forecast fade (eco-core's ``problem::tracking_weight``): the speed-tracking weight of
stage i is w1 exp(-i dt / tau). Its expression in the CasADi NLP against a hand computation
(and the NLP's optimum a KKT point by the independent numpy check), the SQP's and the QP's
optimum with it, and the settings plumbing (bad values are typed errors naming the setting,
runs record it, the sweep names it in the agent and keeps the keys of runs without it)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import ecotraj
from ecotraj import _core
from ecotraj.nlp import evaluate_trajectory, protocol_problem, reference_planner

PROBLEMS = Path(__file__).resolve().parents[1] / "fixtures" / "horizon_problems.json"


def _problems(kinds=("even", "braking", "gap")):
    entries = json.loads(PROBLEMS.read_text())["problems"]
    out = []
    for kind in kinds:
        for road in ("flat", "steep"):
            hit = [e for e in entries if e["kind"] == kind and e["road"] == road]
            out += [protocol_problem(e["problem"]) for e in hit[:1]]
    assert len(out) >= 2, kinds
    return out


def _hand_objective(p: dict, r: dict, tau: float) -> float:
    """The stage sum by hand with w1_i = w1 exp(-i dt / tau) (the problems have no terminal cost)."""
    s, v, a, u, b = (np.asarray(r[k]) for k in ("s", "v", "a", "u", "b"))
    o, c = p["fuel_o"], p["fuel_c"]
    fuel = o[0] + v * (o[1] + v * (o[2] + v * (o[3] + v * o[4]))) + (c[0] + v * (c[1] + c[2] * v)) * u
    w1 = np.array([p["w1"] * math.exp(-i * p["dt"] / tau) for i in range(len(v))])
    return float(np.sum(w1 * (v - p["leader_v"]) ** 2 + p["w2"] * (a * a + b * b) + p["w3"] * fuel))


def test_the_nlp_optimum_with_a_fade_is_a_kkt_point_of_the_hand_objective():
    ipopt = reference_planner()
    for p in _problems(kinds=("even", "braking")):
        p = dict(p, terminal_cost=None, tracking_fade=1.5)
        r = ipopt.plan(p)
        assert r["status"] == "converged"
        hand = _hand_objective(p, r, 1.5)
        assert r["objective"] == pytest.approx(hand, rel=1e-9, abs=1e-9)
        ev = evaluate_trajectory(p, r)
        assert ev["objective"] == pytest.approx(hand, rel=1e-9, abs=1e-9)
        assert ev["stationarity"] < 1e-5, ev
        assert ev["sign_violation"] < 1e-5, ev


def test_the_sqp_reaches_ipopts_optimum_with_a_fade_and_the_fade_moves_it():
    ipopt = reference_planner()
    moved = 0.0
    for k, p in enumerate(_problems()):
        faded = dict(p, terminal_cost=None, tracking_fade=1.0)
        sqp, nlp = _core.solve_horizon("sqp", faded), ipopt.plan(faded)
        assert sqp["status"] == nlp["status"] == "converged", k
        assert abs(sqp["objective"] - nlp["objective"]) <= 1e-6 * max(1.0, abs(nlp["objective"])), k
        assert np.max(np.abs(np.asarray(sqp["v"]) - nlp["v"])) <= 1e-4, k
        plain = _core.solve_horizon("sqp", dict(p, terminal_cost=None, tracking_fade=None))
        moved = max(moved, float(np.max(np.abs(np.asarray(sqp["v"]) - plain["v"]))))
    assert moved > 1e-3, moved


def test_the_qp_with_a_fade_tracks_the_far_stages_less():
    """The QP's plan with a fade: a very long fade is no fade; a short one follows a forecast
    leader that speeds away less at the far stages (it is weighted less there)."""
    p = dict(_problems(kinds=("even",))[0], terminal_cost=None)
    n = len(p["leader_v"])
    p["leader_v"] = [p["v0"] + 0.1 * i for i in range(n)]
    p["leader_s"] = [p["s0"] + 40.0 + sum(p["leader_v"][:i]) * p["dt"] for i in range(n)]
    plain = _core.solve_horizon("qp", dict(p, tracking_fade=None))
    same = _core.solve_horizon("qp", dict(p, tracking_fade=1e9))
    short = _core.solve_horizon("qp", dict(p, tracking_fade=0.5))
    assert np.max(np.abs(np.asarray(same["v"]) - plain["v"])) < 1e-6
    assert short["v"][-1] < plain["v"][-1] - 1e-3


def test_bad_fades_are_typed_errors_and_a_run_records_its_fade():
    for bad in (0.0, -2.0, float("nan"), float("inf")):
        with pytest.raises(ecotraj.InvalidParameterError, match="tracking_fade"):
            ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", start=12, end=14, tracking_fade=bad)
    with pytest.raises(ValueError, match="tracking_fade"):
        evaluate_trajectory(dict(_problems()[0], tracking_fade=-1.0), {k: np.zeros(50) for k in "svaub"})
    r = ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", start=12, end=14, tracking_fade=5)
    assert r.summary["settings"]["tracking_fade"] == 5.0
    r = ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", start=12, end=14)
    assert r.summary["settings"]["tracking_fade"] is None
    for preset in _core.preset_names():
        assert _core.preset_settings(preset)["tracking_fade"] is None, preset


def test_the_sweep_names_a_fade_in_the_agent_and_keeps_the_keys_without_one():
    from ecotraj import sweep

    plain, faded = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [20.0], [True], presets="default",
                                   tracking_fades=[None, 5])
    assert faded.agent == "Truck-SQP-20 [energy-credit:0.5, fade:5]"
    assert plain.agent == "Truck-SQP-20 [energy-credit:0.5]"
    assert "tracking_fade" not in plain.inputs() and faded.inputs()["tracking_fade"] == 5.0
    assert faded.simulate_kwargs()["tracking_fade"] == 5.0
    (before,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [20.0], [True], presets="default")
    assert before.key == plain.key != faded.key
    with pytest.raises(ecotraj.InvalidParameterError, match="tracking_fade"):
        sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True], tracking_fades=[0.0])


def test_the_safety_check_runs_with_a_fade():
    from ecotraj.safety import check_safety

    (run,) = check_safety("sqp", "truck", scenarios=["hard-stop-8.5"], tracking_fade=5.0)
    assert run["tracking_fade"] == 5.0
