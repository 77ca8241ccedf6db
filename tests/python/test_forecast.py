"""Leader forecasts as a setting: what reaches the planner's problem, checked against the
recorded leader and against hand computations; the learned forecast's fit redone here by
least squares on the cycles it may see."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_cli

import ecotraj
from ecotraj import _core
from ecotraj.sweep import make_grid

WINDOW = dict(start=100.0, end=120.0)


def _run(forecast, planner="qp", **kw):
    return ecotraj.simulate("truck", "HWFET", "flat", planner=planner, forecast=forecast,
                            record_problems_every=10, **WINDOW, **kw)


def test_preview_is_the_recorded_leader_and_labelled_non_causal():
    r = _run("preview")
    t = r.trajectory
    steps = len(t["time"])
    assert r.summary["settings"]["forecast"] == "preview" and r.summary["settings"]["forecast_causal"] is False
    for j, p in enumerate(r.problems):
        k = 10 * j
        n = min(len(p["leader_s"]), steps - k)
        # The trajectory records the leader at every step: the preview is that, stage by stage.
        assert np.allclose(p["leader_s"][:n], t["leader_s"][k:k + n], rtol=0, atol=1e-9)
        assert np.allclose(p["leader_v"][:n], t["leader_v"][k:k + n], rtol=0, atol=1e-12)


def test_constant_speed_and_decaying_acceleration_by_hand():
    r = _run("constant-speed")
    t = r.trajectory
    for j, p in enumerate(r.problems):
        v = t["leader_v"][10 * j]
        assert np.all(np.asarray(p["leader_v"]) == v)
        assert np.allclose(np.diff(p["leader_s"]), v * 0.1, atol=1e-9)
    r = _run("decaying-acceleration:3")
    assert r.summary["settings"]["forecast"] == "decaying-acceleration:3"
    t = r.trajectory
    for j, p in enumerate(r.problems[1:], start=1):
        k = 10 * j
        # The leader's speed now and its backward difference, from the run's own record.
        v0, a0 = t["leader_v"][k], (t["leader_v"][k] - t["leader_v"][k - 1]) / 0.1
        i = np.arange(len(p["leader_v"]))
        hand = np.maximum(v0 + a0 * 3.0 * (1 - np.exp(-i * 0.1 / 3.0)), 0.0)
        assert np.allclose(p["leader_v"], hand, atol=1e-9), j


def _fit_by_hand(cycles, dt=0.1):
    """The learned model's least squares, written independently: rows (a_now, a_last, v, 1)
    -> the next second's mean acceleration, over the leader traces of ``cycles``."""
    rows, target = [], []
    lag = round(1.0 / dt)
    for name in cycles:
        # The leader's trace as the closed loop builds it: speed interpolated on t0 + k dt,
        # acceleration the backward difference.
        c = _core.Cycle.standard(name)
        time, speed = np.asarray(c.time), np.asarray(c.speed)
        steps = int(np.floor((time[-1] - time[0]) / dt + 1e-9))
        v = np.interp(time[0] + dt * np.arange(steps + 1), time, speed)
        a = np.r_[0.0, np.diff(v) / dt]
        k = np.arange(lag, len(v) - lag)
        rows.append(np.c_[a[k], (v[k] - v[k - lag]) / (lag * dt), v[k], np.ones(len(k))])
        target.append((v[k + lag] - v[k]) / (lag * dt))
    return np.linalg.lstsq(np.vstack(rows), np.concatenate(target), rcond=None)[0]


def test_learned_forecast_never_sees_the_cycle_it_runs_on():
    r = _run("learned")
    st = r.summary["settings"]
    assert st["forecast"] == "learned" and st["forecast_causal"] is True
    # HWFET is a tuning cycle: the model is fitted on the other three.
    expected = _fit_by_hand(["MANHATTAN", "NYCC", "INDIA_URBAN"])
    assert np.allclose(st["forecast_coefficients"], expected, rtol=1e-6, atol=1e-9)
    assert not np.allclose(expected, _fit_by_hand(["HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN"]), rtol=1e-3)
    # A held-out cycle: fitted on all four tuning cycles.
    held = ecotraj.simulate("truck", "NYCTRUCK", "flat", planner="qp", forecast="learned", start=200.0, end=210.0)
    assert np.allclose(held.summary["settings"]["forecast_coefficients"],
                       _fit_by_hand(["HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN"]), rtol=1e-6, atol=1e-9)


def test_the_default_forecast_is_the_papers_and_forecasts_change_the_run():
    base = ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", **WINDOW)
    same = ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", forecast="constant-acceleration", **WINDOW)
    assert base.summary["settings"]["forecast"] == "constant-acceleration"
    assert base.summary["ego"]["fuel_ml"] == same.summary["ego"]["fuel_ml"]
    # (On 100..120 s the plans are jerk-limited whatever the forecast says: 100..200 s.)
    a, b = (ecotraj.simulate("truck", "HWFET", "flat", planner="sqp", forecast=f, start=100.0, end=200.0)
            for f in ("constant-acceleration", "preview"))
    assert a.summary["ego"]["fuel_ml"] != b.summary["ego"]["fuel_ml"]


@pytest.mark.parametrize("bad", ["oracle", "decaying-acceleration:0", "decaying-acceleration:x", "preview:2"])
def test_bad_forecasts_are_typed_errors(bad):
    with pytest.raises(ecotraj.EcoError, match="forecast"):
        ecotraj.simulate("truck", "HWFET", "flat", forecast=bad, **WINDOW)
    with pytest.raises(ecotraj.InvalidParameterError, match="forecast"):
        ecotraj.simulate("truck", "HWFET", "flat", forecast=3, **WINDOW)
    with pytest.raises(ecotraj.EcoError, match="forecast"):
        make_grid(["truck"], ["HWFET"], ["flat"], ["qp"], [5.0], [True], forecasts=[bad])


def test_cli_flag_and_grid_agents():
    out = run_cli("simulate", "--planner", "qp", "--cycle", "HWFET", "--start", "100", "--end", "110",
                  "--forecast", "preview")
    assert out.returncode == 0, out.stderr
    assert "leader forecast preview (non-causal" in out.stdout
    bad = run_cli("simulate", "--cycle", "HWFET", "--start", "100", "--end", "110", "--forecast", "oracle")
    assert bad.returncode == 2 and "oracle" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    specs = make_grid(["truck"], ["HWFET"], ["flat"], ["qp", "sqp"], [5.0], [True],
                      forecasts=["constant-acceleration", "decaying-acceleration"])
    assert [s.agent for s in specs] == ["Truck-QP-5", "Truck-QP-5 [decaying-acceleration:2]", "Truck-SQP-5",
                                        "Truck-SQP-5 [decaying-acceleration:2]"]
    # The default forecast keeps the run keys recorded before forecasts were a setting.
    assert "forecast" not in specs[0].inputs() and specs[1].inputs()["forecast"] == "decaying-acceleration:2"
