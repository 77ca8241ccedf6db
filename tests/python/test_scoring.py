"""Scoring runs with energy models the planner did not optimise: the polynomial is the
simulator's accounting, the engine map cuts the fuel and idles, FASTSim and SUMO's HBEFA4
drive short traces, and the command line's --score, `ecotraj score` and `table --score`."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import ecotraj
from ecotraj import scoring
from conftest import SHORT, run_cli


@pytest.fixture(scope="module")
def run():
    return ecotraj.simulate(planner="qp", **{**SHORT, "cycle": "NYCC", "start": 70.0, "end": 130.0})


def test_polynomial_is_the_simulators_accounting(run):
    sc = run.score("polynomial")
    ego, led = run.summary["ego"], run.summary["leader"]
    assert sc["fuel_ml"] == pytest.approx(ego["fuel_ml"], rel=1e-12)
    assert sc["leader_fuel_ml"] == pytest.approx(led["fuel_ml"], rel=1e-12)
    assert sc["saving_vs_leader_pct"] == pytest.approx(ego["improvement_pct"], rel=1e-9)
    assert set(scoring.RUN_KEYS) <= set(sc)


def _trace(v0, accel, grade=0.0, dt=0.1):
    v = [v0]
    for a in accel[:-1]:
        v.append(max(0.0, v[-1] + a * dt))
    n = len(accel)
    return {"time": np.arange(n) * dt, "v": np.array(v), "a": np.array(accel, dtype=float), "grade": np.full(n, grade)}


def test_engine_map_idles_and_cuts_the_fuel():
    truck = ecotraj.Vehicle.preset("truck")
    still = scoring.score_trace("engine-map", truck, _trace(0.0, [0.0] * 20))
    assert np.all(still["rate_ml_s"] == 0.058) and still["modes"]["idle"] == 20
    assert still["distance_m"] == 0.0 and np.isnan(still["l_per_100km"])
    cut = scoring.score_trace("engine-map", truck, _trace(20.0, [-1.0] * 10))
    assert cut["fuel_ml"] == 0.0 and cut["modes"]["overrun"] == 10
    no_cut = scoring.score_trace("engine-map", truck, _trace(20.0, [-1.0] * 10), cut_off=False)
    assert no_cut["fuel_ml"] == pytest.approx(0.058 * 10 * 0.1, rel=1e-9)
    poly = scoring.score_trace("polynomial", truck, _trace(20.0, [-1.0] * 10))
    assert poly["fuel_ml"] > 10 * 0.1 * 0.4  # the polynomial charges F(v, 0) while coasting
    with pytest.raises(ecotraj.InvalidParameterError, match="`sedan` has no engine map"):
        scoring.score_trace("engine-map", "sedan", _trace(10.0, [0.0] * 5))


def test_bad_traces_are_typed_errors():
    t = _trace(10.0, [0.0] * 5)
    t["v"][2] = np.nan
    with pytest.raises(ecotraj.InvalidParameterError, match=r"trace.v.*step 2 is NaN"):
        scoring.score_trace("polynomial", "truck", t)
    t = _trace(10.0, [0.0] * 5)
    t["time"][3] = t["time"][2]
    for name in ("engine-map", "sumo-emissions", "fastsim"):
        with pytest.raises(ecotraj.InvalidParameterError, match="must increase strictly"):
            scoring.score_trace(name, "truck", t)
    with pytest.raises(ecotraj.UnknownNameError, match="unknown scorer `bsfc`"):
        scoring.parse_scorers("engine-map,bsfc")


def _road_load_work(vehicle, trace):
    """The wheel work the trace needs (J): drag, rolling and grade at each step's speed."""
    v, g = trace["v"], trace["grade"]
    force = (0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area * v**2
             + vehicle.mass * vehicle.gravity * (vehicle.rolling_resistance * np.cos(g) + np.sin(g)))
    return float(np.sum(force * v * 0.1))


def test_fastsim_drives_a_short_trace_with_its_grade():
    pytest.importorskip("fastsim")
    sedan = ecotraj.Vehicle.preset("sedan")
    flat = _trace(15.0, [0.0] * 300)
    climb = _trace(15.0, [0.0] * 300, grade=0.04)
    f = scoring.score_trace("fastsim", sedan, flat)
    c = scoring.score_trace("fastsim", sedan, climb)
    for s in (f, c):
        assert s["trace_misses"] == 0 and s["grade_frozen_from_step"] is None and s["flagged_steps"] == 0
    # The fuel's energy exceeds the wheel work (an engine is less than 45 % efficient) and the
    # climb's extra fuel pays for at least its extra potential energy.
    for s, tr in ((f, flat), (c, climb)):
        assert s["fuel_ml"] * scoring.fastsim.GASOLINE_J_PER_ML > _road_load_work(sedan, tr) / 0.45
    extra = (c["fuel_ml"] - f["fuel_ml"]) * scoring.fastsim.GASOLINE_J_PER_ML
    assert extra > sedan.mass * sedan.gravity * np.sin(0.04) * 15.0 * 30.0
    shipped = scoring.score_trace("fastsim-shipped", sedan, flat)
    assert "as shipped" in shipped["fastsim_vehicle"] and shipped["fuel_ml"] != f["fuel_ml"]


def test_sumo_emissions_on_a_short_trace():
    pytest.importorskip("sumo")
    truck = ecotraj.Vehicle.preset("truck")
    flat = scoring.score_trace("sumo-emissions", truck, _trace(12.0, [0.0] * 100))
    climb = scoring.score_trace("sumo-emissions", truck, _trace(12.0, [0.0] * 100, grade=0.03))
    still = scoring.score_trace("sumo-emissions", truck, _trace(0.0, [0.0] * 100))
    assert flat["emission_class"] == "HBEFA4/RT_le7.5t_Euro-VI_A-C"
    assert len(flat["rate_ml_s"]) == 100
    assert climb["fuel_ml"] > flat["fuel_ml"] > still["fuel_ml"] > 0.0
    assert flat["fuel_ml"] == pytest.approx(float(np.sum(flat["rate_ml_s"]) * 0.1), rel=1e-12)
    with pytest.raises(ecotraj.EcoError, match="emissionsDrivingCycle failed"):
        scoring.score_trace("sumo-emissions", truck, _trace(12.0, [0.0] * 5), emission_class="HBEFA4/no_such_class")


def test_cli_simulate_score_and_score_a_saved_trajectory(tmp_path):
    traj = tmp_path / "t.csv"
    out = run_cli("simulate", "--vehicle", "truck", "--cycle", "NYCC", "--road", "steep", "--start", "70",
                  "--end", "110", "--score", "polynomial,engine-map", "--csv", str(traj), "--json")
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout)
    for name in ("polynomial", "engine-map"):
        assert set(obj["scores"][name]) >= {"fuel_ml", "l_per_100km", "leader_fuel_ml", "leader_l_per_100km",
                                            "saving_vs_leader_pct", "flagged_steps"}
    assert obj["scores"]["polynomial"]["fuel_ml"] == pytest.approx(obj["ego"]["fuel_ml"], rel=1e-12)
    out = run_cli("score", str(traj), "--vehicle", "truck", "--road", "steep", "--scorer", "polynomial,engine-map", "--json")
    assert out.returncode == 0, out.stderr
    saved = json.loads(out.stdout)["scores"]
    assert saved["engine-map"]["fuel_ml"] == pytest.approx(obj["scores"]["engine-map"]["fuel_ml"], rel=1e-9)
    # The leader is rebuilt from the CSV's columns (its speeds a step earlier): close, not equal.
    assert saved["polynomial"]["leader_fuel_ml"] == pytest.approx(obj["leader"]["fuel_ml"], rel=0.02)
    out = run_cli("score", str(traj), "--vehicle", "truck", "--scorer", "engine-map")
    assert out.returncode == 2 and "not driven on road `flat`" in out.stderr
    rows = list(csv.reader(traj.open()))
    rows[5][rows[0].index("v_m_s")] = "nan"
    bad = tmp_path / "bad.csv"
    with bad.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    out = run_cli("score", str(bad), "--road", "steep")
    assert out.returncode == 2 and "trace.v" in out.stderr and "step 4 is NaN" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_table_score_columns(tmp_path):
    out = run_cli("table", "--vehicles", "truck", "--cycles", "NYCC", "--roads", "flat", "--planners", "qp,sqp",
                  "--horizons", "5", "--slope-prediction", "on", "--start", "70", "--end", "100", "--no-bound",
                  "--no-progress", "--fig3", "none", "--jobs", "1", "--score", "polynomial,engine-map", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    rows = {(r["agent"], r["kind"]): r for r in csv.DictReader((tmp_path / "table1_scores.csv").open())}
    t1 = {r["agent"]: r for r in csv.DictReader((tmp_path / "table1.csv").open())}
    qp, sqp = rows[("Truck-QP-5", "all")], rows[("Truck-SQP-5", "all")]
    assert float(qp["polynomial vs leader (%)"]) == pytest.approx(float(t1["Truck-QP-5"]["improvement_pct"]), abs=0.01)
    assert sqp["engine-map vs QP (%)"] != "" and qp["engine-map vs QP (%)"] == ""
    assert ("Truck-SQP-5", "stop-and-go") in rows
    runs = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert all(float(r["score_polynomial_fuel_ml"]) == pytest.approx(float(r["ego_fuel_ml"]), rel=1e-12) for r in runs)
    assert all(float(r["score_engine-map_saving_vs_leader_pct"]) < 100 for r in runs)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_fastsim_without_its_power_ramp_keeps_the_trace_and_the_grade(monkeypatch):
    """On the leader's NYCC trace over the steep road the shipped Fusion, with its engine power
    ramp, misses the trace and FASTSim 3.1.0 then holds the grade; the adapter's setting (full
    power at once) misses nothing and keeps the grade."""
    fastsim = pytest.importorskip("fastsim")
    from ecotraj.scoring import fastsim as adapter

    cycle, road = ecotraj.Cycle.standard("NYCC"), ecotraj.Road.preset("steep")
    trace = ecotraj._core.leader_trace(cycle, road, 0.1, *cycle.default_window)
    ours = scoring.score_trace("fastsim-shipped", "sedan", trace)
    assert ours["trace_misses"] == 0 and ours["grade_frozen_from_step"] is None

    plain = adapter.fastsim_vehicle

    def with_the_ramp(vehicle, body="project"):
        d, name = plain(vehicle, body)
        shipped = fastsim.Vehicle.from_resource(adapter.VEHICLES[vehicle.name]).to_pydict()
        d["pt_type"]["Conv"]["fc"]["pwr_out_max_init_watts"] = shipped["pt_type"]["Conv"]["fc"]["pwr_out_max_init_watts"]
        return d, name

    monkeypatch.setattr(adapter, "fastsim_vehicle", with_the_ramp)
    ramped = scoring.score_trace("fastsim-shipped", "sedan", trace)
    assert ramped["trace_misses"] > 0 and ramped["grade_frozen_from_step"] is not None
    assert ramped["flagged_steps"] >= len(trace["time"]) - ramped["grade_frozen_from_step"]
