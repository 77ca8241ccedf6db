"""The terminal cost (eco-core's ``terminal_cost``): its expression in the CasADi NLP against a
hand computation, the NLP's optimum with it a KKT point by the independent numpy check of
``evaluate_trajectory``, the physics it encodes (credited energy makes plans end faster), and
the settings plumbing (bad names are typed errors, the result records the cost), and the SQP's
optimum with it against IPOPT's, plan by plan and in closed loop."""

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
COSTS = ({"kind": "energy-credit", "scale": 1.0}, {"kind": "end-speed", "weight": 2.0})


def _problems(kinds=("even", "braking"), count=2):
    entries = json.loads(PROBLEMS.read_text())["problems"]
    out = []
    for kind in kinds:
        for road in ("flat", "steep"):
            hit = [e for e in entries if e["kind"] == kind and e["road"] == road]
            out += [protocol_problem(e["problem"]) for e in hit[:count // 2 or 1]]
    return out


def _hand_terminal_cost(p: dict, cost: dict, s: np.ndarray, v: np.ndarray, a: np.ndarray) -> float:
    """T by hand: the end state one step past the last stage, the energy's fuel value at c1."""
    dt = p["dt"]
    s_end = s[-1] + v[-1] * dt + a[-1] * dt * dt / 2
    v_end = v[-1] + a[-1] * dt
    if cost["kind"] == "energy-credit":
        fuel_ml = p["fuel_c"][1] * (v_end ** 2 / 2 + 9.81 * math.sin(p["grade"][-1]) * (s_end - p["s0"]))
        return -cost["scale"] * p["w3"] / dt * fuel_ml
    return cost["weight"] * (v_end - p["leader_v"][-1]) ** 2


@pytest.mark.parametrize("cost", COSTS, ids=lambda c: c["kind"])
def test_the_nlp_optimum_with_a_terminal_cost_is_a_kkt_point_of_the_hand_objective(cost):
    ipopt = reference_planner()
    for p in _problems():
        p = dict(p, terminal_cost=cost)
        r = ipopt.plan(p)
        assert r["status"] == "converged"
        s, v, a, u, b = (np.asarray(r[k]) for k in ("s", "v", "a", "u", "b"))
        ev = evaluate_trajectory(p, r)
        o, c = p["fuel_o"], p["fuel_c"]
        fuel = o[0] + v * (o[1] + v * (o[2] + v * (o[3] + v * o[4]))) + (c[0] + v * (c[1] + c[2] * v)) * u
        stages = np.sum(p["w1"] * (v - p["leader_v"]) ** 2 + p["w2"] * (a * a + b * b) + p["w3"] * fuel)
        hand = float(stages) + _hand_terminal_cost(p, cost, s, v, a)
        assert r["objective"] == pytest.approx(hand, rel=1e-9, abs=1e-9)
        assert ev["objective"] == pytest.approx(hand, rel=1e-9, abs=1e-9)
        # The numpy gradient (written by hand) and CasADi's (automatic) agree at the optimum.
        assert ev["stationarity"] < 1e-5, ev
        assert ev["sign_violation"] < 1e-5, ev


def test_crediting_the_end_state_energy_makes_plans_end_faster():
    # Physics: an end speed worth its kinetic energy's fuel is not sacrificed to save fuel
    # inside the horizon, so the plan ends at least as fast; on some problem strictly faster.
    ipopt = reference_planner()
    gains = []
    for p in _problems(kinds=("even", "gap"), count=2):
        base = ipopt.plan(dict(p, terminal_cost=None))
        credit = ipopt.plan(dict(p, terminal_cost={"kind": "energy-credit", "scale": 1.0}))
        dt = p["dt"]
        end = lambda r: r["v"][-1] + r["a"][-1] * dt  # noqa: E731
        gains.append(end(credit) - end(base))
    assert min(gains) > -1e-6, gains
    assert max(gains) > 1e-3, gains


def test_bad_terminal_costs_are_typed_errors_and_a_run_records_its_cost():
    with pytest.raises(ecotraj.EcoError, match="terminal cost"):
        ecotraj.simulate("truck", "HWFET", "flat", planner="qp", start=12, end=14, terminal_cost="cost-to-go")
    with pytest.raises(ecotraj.EcoError, match="terminal_cost"):
        ecotraj.simulate("truck", "HWFET", "flat", planner="qp", start=12, end=14, terminal_cost="energy-credit:-1")
    with pytest.raises(ValueError, match="terminal_cost"):
        evaluate_trajectory(dict(_problems()[0], terminal_cost={"kind": "energy-credit"}),
                            {k: np.zeros(50) for k in "svaub"})
    # The QP (no fuel in its objective) does not model an end-speed cost: refused, not ignored.
    with pytest.raises(ecotraj.EcoError, match="qp planner has no terminal cost"):
        ecotraj.simulate("truck", "HWFET", "flat", planner="qp", start=12, end=14, terminal_cost="end-speed:1")
    r = ecotraj.simulate("truck", "HWFET", "flat", planner="qp", start=12, end=14, terminal_cost="energy-credit:0.5")
    assert r.summary["settings"]["terminal_cost"] == "energy-credit:0.5"
    r = ecotraj.simulate("truck", "HWFET", "flat", planner="qp", start=12, end=14)
    assert r.summary["settings"]["terminal_cost"] == "none"


def test_a_named_override_replaces_the_presets_cost_and_none_keeps_it():
    """The sqp preset credits the end state: the name `none` removes its cost, a named cost
    replaces it whole (no field of the preset's cost left over), None is "not given"."""
    assert _core.Planner("sqp", terminal_cost="none").settings["terminal_cost"] is None
    assert _core.Planner("sqp", terminal_cost=None).settings["terminal_cost"] == {"kind": "energy-credit", "scale": 0.5}
    assert _core.Planner("sqp", terminal_cost="end-speed:2").settings["terminal_cost"] == {"kind": "end-speed", "weight": 2.0}
    # The label of a cost given by name or in its serde form (None: none) is the same.
    for name in ("none", "energy-credit:0.25", "end-speed:2"):
        serde = _core.Planner("sqp", terminal_cost=name).settings["terminal_cost"]
        assert _core.terminal_cost_label(serde) == _core.terminal_cost_label(name) == name
    with pytest.raises(ecotraj.InvalidParameterError, match="terminal_cost"):
        _core.terminal_cost_label({"kind": "free-lunch"})
    # A serde form is checked as a name is: a negative scale names the cost and its field.
    for bad in ({"kind": "energy-credit", "scale": -0.5}, {"kind": "end-speed", "weight": float("nan")}):
        with pytest.raises(ecotraj.InvalidParameterError, match="terminal_cost.*(scale|weight)"):
            _core.terminal_cost_label(bad)
    with pytest.raises(ecotraj.InvalidParameterError, match="terminal_cost"):
        _core.terminal_cost_label("energy-credit:-0.5")


def test_the_sweep_names_a_terminal_cost_in_the_agent_and_keeps_default_keys():
    from ecotraj import sweep

    base, credit = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True], presets="default",
                                   terminal_costs=["none", "energy-credit"])
    assert credit.terminal_cost == "energy-credit:1"
    assert credit.agent == "Truck-SQP-5 [energy-credit:1]" and base.agent == "Truck-SQP-5"
    # A run without a terminal cost keeps the key it had before terminal costs were a setting.
    assert "terminal_cost" not in base.inputs() and base.key != credit.key
    assert credit.simulate_kwargs()["terminal_cost"] == "energy-credit:1"
    with pytest.raises(ecotraj.EcoError, match="terminal cost"):
        sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True], terminal_costs=["free-lunch"])
    # By default each planner runs with its preset's own terminal cost, named in the agent:
    # the default family's sqp credits the end state, its qp and the paper presets do not.
    qp, sqp = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["qp", "sqp"], [5.0], [True], presets="default")
    assert (qp.terminal_cost, sqp.terminal_cost) == ("none", "energy-credit:0.5")
    assert sqp.agent == "Truck-SQP-5 [energy-credit:0.5]" and sqp.key == credit_half_key()
    (paper,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True])
    assert paper.terminal_cost == "none" and paper.agent == "Truck-SQP-5"


def credit_half_key() -> str:
    from ecotraj import sweep

    (spec,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True], presets="default",
                              terminal_costs=["energy-credit:0.5"])
    return spec.key


def test_the_sqp_and_nlp_presets_credit_half_the_end_state_energy():
    """The default `sqp` and `nlp` presets carry `energy-credit:0.5`, which their runs record;
    the `ev` preset `end-speed:10` (an energy credit large enough to beat the QP on an EV
    fails the safety library's hard stop: RESULTS.md); `qp` and the paper presets carry none."""
    for planner in ("sqp", "nlp"):
        assert _core.preset_settings(planner)["terminal_cost"] == {"kind": "energy-credit", "scale": 0.5}
    assert _core.preset_settings("ev")["terminal_cost"] == {"kind": "end-speed", "weight": 10.0}
    for preset in ("qp", "paper-qp", "paper-nlp", "paper-sqp"):
        assert _core.preset_settings(preset)["terminal_cost"] is None, preset
    r = ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", start=12, end=14)
    assert r.summary["settings"]["terminal_cost"] == "energy-credit:0.5"


def _assert_same_optimum(p: dict, sqp: dict, ipopt: dict, what: str) -> None:
    """The parity tolerances: objective within 1e-6 (relative, floor 1e-6), variables 1e-4."""
    assert sqp["status"] == ipopt["status"] != "failed", (what, sqp["status"], ipopt["status"])
    gap = abs(sqp["objective"] - ipopt["objective"])
    assert gap <= 1e-6 * max(1.0, abs(ipopt["objective"])), (what, sqp["objective"], ipopt["objective"])
    for key in ("s", "v", "a", "u", "b"):
        assert np.max(np.abs(np.asarray(sqp[key]) - ipopt[key])) <= 1e-4, (what, key)


@pytest.mark.parametrize("cost", COSTS + ({"kind": "energy-credit", "scale": 0.5},), ids=lambda c: c["kind"])
def test_the_sqp_reaches_ipopts_optimum_with_a_terminal_cost(cost):
    """Recorded paper problems (flat and steep, cruising, braking and gap-closing), solved cold by
    the SQP and live by IPOPT with the terminal cost; and the cost moves the optimum, so the
    agreement is not the no-cost optimum's."""
    ipopt = reference_planner()
    moved = 0.0
    for k, p in enumerate(_problems(kinds=("even", "braking", "gap"), count=2)):
        with_cost = dict(p, terminal_cost=cost)
        sqp = _core.solve_horizon("sqp", with_cost)
        _assert_same_optimum(with_cost, sqp, ipopt.plan(with_cost), f"#{k} {cost}")
        plain = _core.solve_horizon("sqp", dict(p, terminal_cost=None))
        moved = max(moved, float(np.max(np.abs(np.asarray(sqp["v"]) - plain["v"]))))
    assert moved > 1e-3, moved


def test_the_sqp_reaches_ipopts_optimum_with_a_terminal_cost_and_the_safe_rows():
    """The default preset's problems (jerk rows, the terminal safe-stopping condition) on a
    steep road with the energy credit, recorded in closed loop."""
    run = ecotraj.simulate("truck", "HWFET", "steep", "sqp", start=100.0, end=120.0, record_problems_every=25,
                           terminal_cost="energy-credit:0.5")
    ipopt = reference_planner()
    assert len(run.problems) >= 6
    for k, p in enumerate(run.problems):
        assert p["jerk_max"] is not None and p["terminal_cost"] == {"kind": "energy-credit", "scale": 0.5}
        _assert_same_optimum(p, _core.solve_horizon("sqp", p), ipopt.plan(p), f"step {25 * k}")


def test_the_closed_loop_with_a_terminal_cost_agrees_with_the_nlp():
    """60 s of HWFET on the steep road, truck, energy-credit:0.5: the SQP and IPOPT in the same
    Rust loop use the same fuel (as without a terminal cost, `test_parity`), and the credit
    changes the run."""
    window = dict(vehicle="truck", cycle="HWFET", road="steep", start=100.0, end=160.0)
    sqp, nlp = (ecotraj.simulate(planner=pl, terminal_cost="energy-credit:0.5", **window).summary["ego"]
                for pl in ("sqp", "nlp"))
    plain = ecotraj.simulate(planner="sqp", terminal_cost="none", **window).summary["ego"]
    rel = abs(nlp["fuel_ml"] - sqp["fuel_ml"]) / sqp["fuel_ml"]
    print(f"\nenergy-credit:0.5, 60 s: fuel sqp {sqp['fuel_ml']:.4f} ml, nlp {nlp['fuel_ml']:.4f} ml ({100 * rel:.2e} %),"
          f" without the credit {plain['fuel_ml']:.4f} ml")
    assert rel <= 0.003
    assert abs(nlp["distance_m"] - sqp["distance_m"]) <= 0.01 * sqp["distance_m"]
    assert abs(sqp["fuel_ml"] - plain["fuel_ml"]) > 10 * abs(nlp["fuel_ml"] - sqp["fuel_ml"])
