"""The Python API round trip: simulate, the summary's shape and types, the trajectory."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ecotraj
from conftest import SHORT

EGO_KEYS = {
    "travel_time_s", "distance_m", "fuel_ml", "fuel_rate_ml_s", "l_per_100km", "mean_speed_m_s",
    "improvement_pct", "min_gap_m", "acc_violations", "max_acc_violation_m", "max_jerk_m_s3",
    "rms_accel_m_s2", "planner_failures", "solve_ms", "iterations_mean",
}
LEADER_KEYS = {"travel_time_s", "distance_m", "fuel_ml", "fuel_rate_ml_s", "l_per_100km", "mean_speed_m_s"}
TRAJ_KEYS = {
    "time", "s", "v", "a", "u", "b", "fuel_rate", "gap", "headway_term", "leader_s", "leader_v",
    "grade", "elevation", "solve_ms", "status", "iterations", "kkt_residual", "emergency",
}


@pytest.fixture(scope="module")
def result():
    return ecotraj.simulate(**SHORT)


def test_import_has_no_side_effects_and_exports():
    assert set(ecotraj.__all__) <= set(dir(ecotraj))
    assert issubclass(ecotraj.EcoError, ValueError)
    for name in ("InvalidParameterError", "DataError", "UnknownNameError", "SolverError", "PlannerError"):
        assert issubclass(getattr(ecotraj, name), ecotraj.EcoError)
    assert "qp" in ecotraj.planner_names()


def test_summary_shape_and_types(result):
    s = result.summary
    for k, t in [("vehicle", str), ("cycle", str), ("road", str), ("planner", str),
                 ("horizon_s", float), ("slope_prediction", bool)]:
        assert isinstance(s[k], t), k
    assert (s["vehicle"], s["cycle"], s["road"], s["planner"]) == ("truck", "HWFET", "steep", "qp")
    assert EGO_KEYS <= set(s["ego"])
    assert LEADER_KEYS <= set(s["leader"])
    assert {"mean", "p50", "p95", "max"} <= set(s["ego"]["solve_ms"])
    for k in ("acc_violations", "planner_failures"):
        assert isinstance(s["ego"][k], int)
    for k in EGO_KEYS - {"acc_violations", "planner_failures", "solve_ms"}:
        assert isinstance(s["ego"][k], float), k
    for k in LEADER_KEYS:
        assert isinstance(s["leader"][k], float), k
    # The window and the settings the run used are recorded.
    assert s["window_s"] == [100.0, 140.0]
    assert s["settings"]["preset"] == "qp"
    assert (s["settings"]["d_min"], s["settings"]["d_max"]) == (10.0, 110.0)
    # A QP run on a short highway window: safe, no failures, jerk within its bound.
    e = s["ego"]
    assert e["acc_violations"] == 0 and e["planner_failures"] == 0
    assert e["max_jerk_m_s3"] <= 1.0 + 1e-9
    assert math.isclose(e["travel_time_s"], 39.9, abs_tol=1e-6)
    json.loads(result.to_json())  # JSON-ready


def test_trajectory_arrays(result):
    t = result.trajectory
    assert TRAJ_KEYS <= set(t)
    n = len(t["time"])
    assert n == 400
    for k in TRAJ_KEYS:
        assert isinstance(t[k], np.ndarray), k
        assert t[k].shape == (n,), k
    assert t["v"].dtype == np.float64 and t["emergency"].dtype == bool
    assert set(t["status"]) <= {"converged", "max_iterations", "infeasible_softened", "failed"}
    assert np.allclose(np.diff(t["time"]), 0.1)
    fuel = float(np.sum(t["fuel_rate"]) * 0.1)
    assert math.isclose(fuel, result.summary["ego"]["fuel_ml"], rel_tol=1e-12)


def test_csv_round_trip(result, tmp_path):
    path = tmp_path / "traj.csv"
    result.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("time_s,s_m,v_m_s,")
    assert len(lines) == 1 + result.steps


def test_windows_default_to_the_paper_for_standard_cycles_and_whole_for_user_cycles():
    c = ecotraj.Cycle.standard("nycc")
    assert c.default_window == (70.0, 570.0)
    t = np.arange(0.0, 31.0)
    user = ecotraj.Cycle(t, 10.0 + 0.1 * t, name="ramp")
    assert user.default_window == (0.0, 30.0)
    r = ecotraj.simulate("sedan", user, "flat")
    assert r.summary["window_s"] == [0.0, 30.0]
    assert r.steps == 300


def test_custom_objects_and_overrides():
    truck = ecotraj.Vehicle.truck()
    heavy = truck.replace(mass=6000.0, name="heavy")
    assert heavy.mass == 6000.0 and heavy.k1 < truck.k1
    custom = ecotraj.Vehicle(**{k: v for k, v in truck.to_dict().items()})
    assert custom == truck
    road = ecotraj.Road.sines(0.01, [0.02], [1500.0], name="wavy")
    assert math.isclose(road.grade(0.0), 0.01)
    assert road.grade(np.array([0.0, 375.0])).shape == (2,)
    table = ecotraj.Road.from_elevation([0.0, 1000.0, 2000.0], [0.0, 10.0, 0.0])
    assert table.grade(500.0) > 0 > table.grade(1500.0)
    r = ecotraj.simulate(heavy, "HWFET", road, start=100, end=130, w1=0.2, d_max=150.0)
    st = r.summary["settings"]
    assert (st["w1"], st["d_max"], r.summary["vehicle"], r.summary["road"]) == (0.2, 150.0, "heavy", "wavy")


def test_road_and_cycle_from_csv(write):
    road = write("hill.csv", "distance_m,elevation_m\n0,0\n500,5\n3000,5\n")
    cyc = write("mine.csv", "time_s,speed_m_s\n0,10\n10,12\n20,12\n")
    r = ecotraj.simulate("truck", str(cyc), str(road))
    assert r.summary["cycle"] == "mine" and r.summary["road"] == "hill"
    assert r.summary["window_s"] == [0.0, 20.0]


def test_rust_planner_registry_is_used():
    # Every Rust planner the registry knows runs by name.
    for name in ecotraj.planner_names():
        r = ecotraj.simulate(**{**SHORT, "end": 110.0}, planner=name)
        assert r.summary["planner"] == name
        assert r.summary["ego"]["planner_failures"] == 0


def test_recorded_problems_round_trip_through_solve_horizon():
    r = ecotraj.simulate(**{**SHORT, "end": 105.0}, record_problems_every=10)
    assert len(r.problems) == 5
    p = r.problems[0]
    assert p["stages"] == 50 and p["leader_s"].shape == (50,)
    plan = ecotraj.solve_horizon("qp", p)
    assert plan["status"] == "converged"
    assert plan["s"][0] == pytest.approx(p["s0"])


def test_progress_callback_and_interrupt():
    calls = []
    ecotraj.simulate(**SHORT, progress=lambda k, n: calls.append((k, n)))
    assert calls and calls[-1] == (400, 400)

    def stop(k, n):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ecotraj.simulate(**SHORT, progress=stop)


def test_the_gil_is_released_during_a_run():
    # While a Rust planner runs the closed loop in a thread, Python keeps running here.
    import threading

    done = threading.Event()
    worker = threading.Thread(target=lambda: (ecotraj.simulate("truck", "HWFET", "steep", start=100, end=200), done.set()))
    ticks = 0
    worker.start()
    while not done.is_set() and worker.is_alive():
        ticks += 1
    worker.join()
    assert done.is_set()
    assert ticks > 10_000, ticks
