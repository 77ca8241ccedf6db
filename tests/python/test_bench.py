"""`ecotraj bench` and `_core.solve_sequence`: shapes, parity of the planners' objectives on the
recorded sequence, bad input. A few dozen steps only, and no timing asserted (a shared
machine's timings are not a test)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ecotraj
from ecotraj import _core
from ecotraj.bench import bench, parse_horizons, parse_planners, record_problems

from conftest import one_line_error, run_cli

STEPS = 20
KEYS = {"p50_ms", "p95_ms", "p99_ms", "max_ms", "iterations_mean", "objective_rel_diff_max"}


def _nlp_planners() -> list[str]:
    pytest.importorskip("casadi")
    from ecotraj.nlp import fatrop_available

    return ["nlp-paper", "nlp-tuned"] + (["nlp-fatrop"] if fatrop_available() else [])


@pytest.fixture(scope="module")
def problems():
    return record_problems("truck", "HWFET", "steep", horizon=5.0, steps=STEPS, start=100.0)


def test_solve_sequence_arrays(problems):
    out = _core.solve_sequence("sqp", problems)
    for key in ("solve_ms", "iterations", "qp_solves", "qp_iterations", "objective", "kkt_residual", "gap_violation"):
        assert isinstance(out[key], np.ndarray) and out[key].shape == (STEPS,), key
    assert len(out["status"]) == STEPS and set(out["status"]) <= {"converged", "infeasible_softened", "max_iterations"}
    assert np.all(out["solve_ms"] > 0) and np.all(np.isfinite(out["objective"]))
    assert np.all(out["iterations"] >= 1) and np.all(out["qp_solves"] <= out["iterations"])
    assert np.all(out["qp_iterations"] >= out["qp_solves"])
    # The first plan is cold (QPs); warm plans mostly end in active-set Newton steps alone.
    assert out["qp_solves"][0] >= 1 and out["qp_solves"][1:].mean() < 0.5
    assert np.all(out["kkt_residual"] <= 1e-6)


def test_solve_sequence_is_warm_and_repeatable(problems):
    """The same sequence twice from a reset gives the same plans (the warm start is reset)."""
    a = _core.solve_sequence("sqp", problems)
    b = _core.solve_sequence("sqp", problems, repeat=2)
    assert np.array_equal(a["objective"], b["objective"]) and np.array_equal(a["iterations"], b["iterations"])
    # Warm: after the first step most plans take a single QP.
    assert np.mean(a["iterations"][1:]) < 2.0


def test_recorded_problems_are_consecutive_steps(problems):
    assert len(problems) == STEPS and all(p["stages"] == 50 for p in problems)
    s0 = [p["s0"] for p in problems]
    assert all(b > a for a, b in zip(s0, s0[1:]))


def test_json_shape():
    r = run_cli("bench", "--planners", "qp,sqp", "--horizons", "2,3", "--steps", str(STEPS), "--start", "100",
                "--preset", "sqp", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert set(doc) == {"scenario", "machine", "results"}
    assert doc["scenario"]["steps"] == STEPS and doc["scenario"]["recorded_from"] == "sqp"
    assert doc["scenario"]["settings"] == {"preset": "sqp"}
    rows = doc["results"]
    assert [(x["planner"], x["stages"]) for x in rows] == [("qp", 20), ("sqp", 20), ("qp", 30), ("sqp", 30)]
    for x in rows:
        assert KEYS <= set(x), x
        assert x["timed_in"] == "rust" and x["problems"] == STEPS
        assert 0 < x["p50_ms"] <= x["p95_ms"] <= x["p99_ms"] <= x["max_ms"]
        assert x["ratio_to_fastest"] >= 1.0
    sqp = [x for x in rows if x["planner"] == "sqp"]
    assert all(x["objective_rel_diff_max"] == 0.0 and x["same_objective"] is True for x in sqp)
    assert all(x["same_objective"] is None for x in rows if x["planner"] == "qp")


def test_table_names_the_timing():
    r = run_cli("bench", "--planners", "sqp,qp", "--horizons", "2", "--steps", "10", "--start", "100")
    assert r.returncode == 0, r.stderr
    assert "timed in Rust" in r.stdout and "around plan() in Python" in r.stdout
    assert "horizon 2 s (20 stages)" in r.stdout and "load average" in r.stdout


@pytest.mark.parametrize("preset", ["paper-nlp", "sqp"])
def test_rust_and_nlp_planners_reach_the_same_objective(preset):
    # The paper's problems, and the default preset's with the jerk rows and the terminal
    # condition (which fatrop does not take).
    names = ["qp", "sqp"] + [p for p in _nlp_planners() if preset.startswith("paper") or p != "nlp-fatrop"]
    result = bench("truck", "HWFET", "steep", planners=names, horizons=[5.0], steps=STEPS, start=100.0, preset=preset)
    rows = {x["planner"]: x for x in result.rows()}
    for name in names[2:]:
        x = rows[name]
        assert x["timed_in"] == "python" and x["statuses"] == {"converged": STEPS}, x
        assert x["objective_rel_diff_max"] <= 1e-6, (name, x["objective_rel_diff_max"])
        assert x["same_objective"] is True
        assert x["iterations_mean"] >= 1
    # The QP plans for its own model-agnostic objective: on the full one it is no better.
    assert rows["qp"]["objective_rel_diff_max"] > 0
    doc = json.loads(result.to_json())
    assert len(doc["results"]) == len(names)
    assert all(KEYS <= set(x) for x in doc["results"])


def test_parsers():
    assert parse_planners("qp, sqp,nlp-fatrop") == ["qp", "sqp", "nlp-fatrop"]
    assert parse_horizons("5,10") == [5.0, 10.0]
    with pytest.raises(ecotraj.UnknownNameError):
        parse_planners("qp,ipopt")
    with pytest.raises(ecotraj.InvalidParameterError):
        parse_planners("nlp,nlp-tuned")  # the same planner twice
    with pytest.raises(ecotraj.InvalidParameterError):
        parse_horizons("5,-1")


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--planners", "qp,foo"], "unknown planner `foo`"),
        (["--planners", "sqp,sqp"], "repeats"),
        (["--planners", ""], "planners"),
        (["--horizons", "5,x"], "horizons"),
        (["--horizons", "0"], "horizons"),
        (["--steps", "0"], "steps"),
        (["--steps", "many"], "--steps"),
        (["--vehicle", "bus"], "bus"),
        (["--cycle", "NOPE"], "NOPE"),
    ],
)
def test_bad_input_exits_2(args, needle):
    one_line_error(run_cli("bench", "--planners", "sqp", "--horizons", "2", "--steps", "5", *args), needle)


def test_solve_sequence_bad_input(problems):
    with pytest.raises(ecotraj.UnknownNameError):
        _core.solve_sequence("nope", problems)
    bad = dict(problems[0])
    del bad["v0"]
    with pytest.raises(ecotraj.InvalidParameterError, match="v0"):
        _core.solve_sequence("sqp", [problems[1], bad])
    with pytest.raises(ecotraj.InvalidParameterError):
        _core.solve_sequence("sqp", problems, repeat=0)
    with pytest.raises(ecotraj.InvalidParameterError):
        _core.solve_sequence("sqp", 42)
    empty = _core.solve_sequence("sqp", [])
    assert empty["solve_ms"].shape == (0,) and not math.isnan(float(len(empty["status"])))
