"""The stub against eco-core's definitions: the attributes and keywords `_core.pyi` declares
for a vehicle and the settings are exactly the keys of the Rust values' serde form (what
crosses the bindings), so that a field added in Rust and not in the stub fails here; and the
dicts cross both ways whole."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import ecotraj
from ecotraj import _core

STUB = Path(_core.__file__).with_name("_core.pyi")


def _stub_class(name: str) -> ast.ClassDef:
    tree = ast.parse(STUB.read_text())
    return next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)


def _attributes(cls: ast.ClassDef) -> set[str]:
    names = {n.target.id for n in cls.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
    return {n for n in names if not n.startswith("__")}


def _keywords(cls: ast.ClassDef, method: str) -> set[str]:
    fn = next(n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == method)
    return {a.arg for a in fn.args.kwonlyargs}


@pytest.mark.parametrize("preset", ["truck", "bev-sedan"])
def test_the_vehicle_stub_has_the_vehicle_serde_fields(preset):
    keys = set(ecotraj.Vehicle.preset(preset).to_dict())
    assert _attributes(_stub_class("Vehicle")) == keys
    assert _keywords(_stub_class("Vehicle"), "__new__") == keys


@pytest.mark.parametrize("preset", _core.preset_names())
def test_the_settings_stub_has_the_settings_serde_fields(preset):
    declared = _attributes(_stub_class("_Settings")) | _attributes(_stub_class("_ProblemSettings"))
    assert declared == set(_core.preset_settings(preset))


def test_a_vehicle_round_trips_through_its_dict():
    for preset in ("sedan", "bev-van"):
        v = ecotraj.Vehicle.preset(preset)
        d = v.to_dict()
        assert ecotraj.Vehicle(**d) == v
        assert all(getattr(v, k) == d[k] for k in d)
    assert ecotraj.Vehicle.sedan().electric is None
    assert ecotraj.Vehicle.sedan().replace(mass=1500.0).mass == 1500.0
    with pytest.raises(AttributeError):
        ecotraj.Vehicle.sedan().weight  # noqa: B018 (the attribute lookup is the test)


def test_every_setting_is_a_keyword_and_an_unknown_one_is_named():
    p = ecotraj.Planner("sqp", d_min=12.0, emergency_release_steps=4, forecast="constant-speed",
                        terminal_cost="end-speed:0.5")
    s = p.settings
    assert (s["d_min"], s["emergency_release_steps"]) == (12.0, 4)
    assert s["forecast"] == {"kind": "constant-speed"}
    assert s["terminal_cost"] == {"kind": "end-speed", "weight": 0.5}
    with pytest.raises(ecotraj.UnknownNameError) as e:
        ecotraj.Planner("sqp", d_mni=12.0)
    assert (e.value.kind, e.value.name) == ("setting", "d_mni")
    assert "d_min" in e.value.known
    with pytest.raises(ecotraj.InvalidParameterError) as e:
        ecotraj.Planner("sqp", emergency_release_steps=True)
    assert e.value.parameter == "emergency_release_steps"


def test_a_problem_and_its_plan_cross_whole():
    problem = ecotraj.horizon_problem(0.0, 20.0, leader=(60.0, 20.0, 0.0), preset="qp", leader_decel=2.5)
    assert problem["stages"] == 50 and problem["leader_decel"] == 2.5 and problem["electric"] is None
    assert isinstance(problem["leader_s"], np.ndarray) and isinstance(problem["fuel_o"], list)
    plan = _core.solve_horizon("qp", problem)
    assert plan["status"] == "converged" and isinstance(plan["v"], np.ndarray)
    # What a dict leaves out takes the Rust default; what it lacks without one is named.
    del problem["penalty_below"]
    assert _core.solve_horizon("qp", problem)["objective"] == pytest.approx(plan["objective"], rel=1e-12)
    del problem["d_min"]
    with pytest.raises(ecotraj.InvalidParameterError) as e:
        _core.solve_horizon("qp", problem)
    assert e.value.parameter == "d_min"
