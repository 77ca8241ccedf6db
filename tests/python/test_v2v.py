"""The `v2v` preset: the `sqp` problem with the leader's future known (perfect preview) and a
small speed-tracking weight. Checked against the `sqp` preset with the same overrides, the
recorded leader, the sweep's resolution of a preset's forecast, and where it cannot run."""

from __future__ import annotations

import numpy as np
import pytest

import ecotraj
from ecotraj import _core, sweep

WINDOW = dict(start=100.0, end=112.0)


def test_the_preset_is_the_sqp_problem_with_preview_and_its_own_w1():
    v2v, sqp = _core.preset_settings("v2v"), _core.preset_settings("sqp")
    assert v2v["forecast"] == {"kind": "preview"} and sqp["forecast"] == {"kind": "constant-acceleration"}
    assert v2v["w1"] < sqp["w1"]
    assert {k: x for k, x in v2v.items() if k not in ("w1", "forecast")} == \
           {k: x for k, x in sqp.items() if k not in ("w1", "forecast")}


def test_a_v2v_run_is_the_sqp_run_with_those_overrides_and_reads_the_recorded_leader():
    w1 = _core.preset_settings("v2v")["w1"]
    a = ecotraj.simulate("sedan", "HWFET", "steep", planner="sqp", horizon=20, preset="v2v",
                         record_problems_every=20, **WINDOW)
    b = ecotraj.simulate("sedan", "HWFET", "steep", planner="sqp", horizon=20, preset="sqp", forecast="preview",
                         w1=w1, **WINDOW)
    assert a.summary["settings"]["forecast"] == "preview" and a.summary["settings"]["forecast_causal"] is False
    assert np.array_equal(a.trajectory["a"], b.trajectory["a"])
    t = a.trajectory
    for j, p in enumerate(a.problems):
        n = min(len(p["leader_s"]), len(t["time"]) - 20 * j)
        assert np.allclose(p["leader_s"][:n], t["leader_s"][20 * j:20 * j + n], rtol=0, atol=1e-9)
        assert p["w1"] == w1


def test_the_sweep_runs_a_preset_with_its_own_forecast_and_keeps_the_other_keys():
    v2v = {"sqp": {"preset": "v2v"}}
    (run,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [50.0], [True], presets="default", weights=v2v)
    assert (run.preset, run.forecast, run.w1) == ("v2v", "preview", _core.preset_settings("v2v")["w1"])
    assert run.agent == "Truck-SQP-50 [preview, energy-credit:0.5]"
    assert run.simulate_kwargs()["forecast"] == "preview"
    # An explicit forecast still overrides the preset's; a default preset's runs keep their keys.
    (causal,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [50.0], [True], presets="default",
                                weights=v2v, forecasts=["constant-acceleration"])
    assert causal.forecast == "constant-acceleration" and "forecast" not in causal.inputs()
    (plain,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True], presets="default")
    (explicit,) = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["sqp"], [5.0], [True], presets="default",
                                  forecasts=["constant-acceleration"])
    assert plain.key == explicit.key and plain.forecast == "constant-acceleration"


def test_forecast_labels_take_names_and_serde_forms_and_name_what_is_wrong():
    assert _core.forecast_label({"kind": "decaying-acceleration", "time_constant": 3.0}) == "decaying-acceleration:3"
    assert _core.forecast_label("preview") == "preview"
    with pytest.raises(ecotraj.InvalidParameterError, match="forecast"):
        _core.forecast_label({"kind": "crystal-ball"})
    with pytest.raises(ecotraj.InvalidParameterError, match="time_constant|forecast"):
        _core.forecast_label({"kind": "decaying-acceleration", "time_constant": -1.0})


def test_a_host_loop_passes_the_leaders_forecast_and_its_state_is_refused():
    p = ecotraj.Planner("sqp", "truck", 3.0, "v2v")
    with pytest.raises(ecotraj.InvalidParameterError, match="leader") as e:
        p.problem(100.0, 15.0, leader=(150.0, 15.0, 0.0))
    assert "preview" in str(e.value)
    ls, lv = 150.0 + 1.5 * np.arange(30), np.full(30, 15.0)
    prob = p.problem(100.0, 15.0, leader_s=ls, leader_v=lv)
    assert np.array_equal(prob["leader_s"], ls) and prob["w1"] == _core.preset_settings("v2v")["w1"]
    assert p.plan(prob)["status"] == "converged"
    with pytest.raises(ecotraj.InvalidParameterError, match="leader"):
        ecotraj.horizon_problem(100.0, 15.0, leader=(150.0, 15.0, 0.0), preset="v2v")
