"""The safety scenario library through the bindings: the NLP reference (IPOPT, a Python
planner in the Rust loop) on every scenario, truck and sedan, H = 5 and 10 s, as the Rust
planners are in tests/safety.rs; the expectations are eco-core's (``scenarios.rs``)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import ecotraj
from ecotraj.safety import check_safety, scenario_names


@pytest.mark.parametrize("vehicle,horizon", [("truck", 5.0), ("truck", 10.0), ("sedan", 5.0), ("sedan", 10.0)])
def test_the_nlp_keeps_every_scenario_safe(vehicle, horizon):
    pytest.importorskip("casadi")
    runs = check_safety("nlp", vehicle, horizon)
    assert [r["scenario"] for r in runs] == scenario_names()
    for r in runs:
        assert r["preset"] == "nlp" and r["planner"] == "nlp"
        assert not r["failures"], f"nlp {vehicle} H={horizon} on {r['scenario']}: {r['failures']}"
        if r["within_comfort"]:
            assert r["ego"]["emergency_steps"] == 0 and r["ego"]["min_gap_m"] >= 10.0 - 1e-6


def test_the_paper_problem_fails_the_gentle_stop():
    """The check can fail: the paper's problem (no plan jerk, no terminal condition) needs
    emergency braking behind the leader that slows down gently from above v_max."""
    (r,) = check_safety("qp", "truck", 5.0, preset="paper-qp", scenarios=["above-vmax-then-stop"])
    assert r["ego"]["emergency_steps"] > 0
    assert any("emergency steps" in f for f in r["failures"]), r["failures"]


def test_a_python_planner_is_checked_too():
    """A planner object of the Python protocol that brakes late is caught: it forwards the
    paper problem's QP plan, ignoring the jerk and terminal rows."""

    class PaperQp:
        name = "paper-qp-in-python"

        def plan(self, problem):
            p = dict(problem)
            p.pop("jerk_max", None)
            p.pop("leader_decel", None)
            return ecotraj.solve_horizon("qp", p)

    (r,) = check_safety(PaperQp(), "truck", 5.0, preset="qp", scenarios=["above-vmax-then-stop"])
    assert r["failures"], r["ego"]


def test_bad_names_are_typed_errors():
    with pytest.raises(ecotraj.UnknownNameError, match="safety scenario"):
        check_safety("sqp", scenarios=["no-such-scenario"])
    with pytest.raises(ecotraj.UnknownNameError):
        check_safety("no-such-planner")


def test_the_command_lists_checks_and_exits_by_the_verdict():
    cli = [sys.executable, "-m", "ecotraj", "safety"]
    listed = subprocess.run(cli + ["--list"], capture_output=True, text=True, check=True).stdout.split()
    assert listed == scenario_names()
    ok = subprocess.run(cli + ["--planner", "sqp", "--json"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    out = json.loads(ok.stdout)
    assert out["passed"] and len(out["runs"]) == len(listed)
    bad = subprocess.run(cli + ["--planner", "qp", "--preset", "paper-qp", "--scenario", "above-vmax-then-stop"],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and "FAIL" in bad.stdout, (bad.returncode, bad.stdout, bad.stderr)
    unknown = subprocess.run(cli + ["--scenario", "nope"], capture_output=True, text=True)
    assert unknown.returncode == 2 and unknown.stderr.count("\n") == 1, unknown.stderr


def test_a_candidate_forecast_and_terminal_cost_are_checked_as_given():
    """The library runs a candidate preset's forecast and terminal cost, records them, and they
    change the run: perfect preview of a braking leader is seen coming, so the ego brakes
    earlier and more gently than with the leader's speed held constant."""
    name = "comfort-brake-from-30"
    assert name in scenario_names()
    (seen,) = check_safety("sqp", "truck", 5.0, scenarios=[name], forecast="preview")
    (blind,) = check_safety("sqp", "truck", 5.0, scenarios=[name], forecast="constant-speed", terminal_cost="none")
    assert (seen["forecast"], seen["terminal_cost"]) == ("preview", "energy-credit:0.5")
    assert (blind["forecast"], blind["terminal_cost"]) == ("constant-speed", "none")
    assert seen["ego"]["max_decel_m_s2"] < blind["ego"]["max_decel_m_s2"] - 1e-3, (seen["ego"], blind["ego"])
    (default,) = check_safety("sqp", "truck", 5.0, scenarios=[name])
    assert (default["forecast"], default["terminal_cost"]) == ("constant-acceleration", "energy-credit:0.5")
    # The terminal cost reaches the planner: it is recorded and it changes the run.
    (plain,) = check_safety("sqp", "truck", 5.0, scenarios=[name], terminal_cost="none")
    assert plain["terminal_cost"] == "none"
    assert plain["ego"] != default["ego"]
    with pytest.raises(ecotraj.UnknownNameError, match="forecast"):
        check_safety("sqp", scenarios=[name], forecast="crystal-ball")
    with pytest.raises(ecotraj.InvalidParameterError, match="forecast"):
        check_safety("sqp", scenarios=[name], forecast=3)
