"""``ecotraj gap``: the decomposition's rows against the runs and optima they are made of."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_cli

import ecotraj
from ecotraj.gap import decompose
from ecotraj.optimum import optimum

SCENARIO = dict(vehicle="truck", cycle="HWFET", road="steep", start=100.0, end=130.0)


def test_rows_are_the_optima_and_runs_they_name():
    rows = decompose(SCENARIO["vehicle"], SCENARIO["cycle"], SCENARIO["road"], "sqp", start=100.0, end=130.0,
                     preview_horizons=[5.0, 10.0])
    assert [r.kind for r in rows] == ["bound", "objective", "preview", "preview", "as run"]
    b = optimum("truck", "HWFET", "steep", start=100.0, end=130.0).summary
    mpc = optimum("truck", "HWFET", "steep", objective="mpc", start=100.0, end=130.0).summary
    bound = b["l_per_100km"]
    assert rows[0].l_per_100km == bound and rows[0].above_bound_pct == 0.0
    # The bound is on fuel (ml): the other objective's optimum drives further on more fuel
    # (on this short downhill window its L/100km is even below the bound's).
    assert rows[1].l_per_100km == mpc["l_per_100km"] and mpc["fuel_ml"] >= b["fuel_ml"]
    run = ecotraj.simulate("truck", "HWFET", "steep", planner="sqp", horizon=10.0, forecast="preview",
                           start=100.0, end=130.0).summary["ego"]
    assert rows[3].l_per_100km == run["l_per_100km"] and rows[3].forecast == "preview" and not rows[3].causal
    for r in rows:
        assert np.isclose(r.above_bound_pct, 100 * (r.l_per_100km - bound) / bound)
        # No run uses less fuel than the bound (they keep the band here, so it holds for them).
        assert r.fuel_ml >= b["fuel_ml"] - 1e-9 and r.acc_violations == 0
    assert rows[-1].forecast == "constant-acceleration" and rows[-1].causal and rows[-1].horizon_s == 5.0


def test_cli_json_and_bad_input():
    out = run_cli("gap", "--cycle", "HWFET", "--start", "100", "--end", "115", "--preview-horizons", "5", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert [r["kind"] for r in d["rows"]] == ["bound", "objective", "preview", "as run"]
    bad = run_cli("gap", "--preview-horizons", "5,-1")
    assert bad.returncode == 2 and "horizons" in bad.stderr
    bad = run_cli("gap", "--cycle", "HWFET", "--start", "100", "--end", "115", "--forecast", "oracle")
    assert bad.returncode == 2 and "oracle" in bad.stderr


def test_grid_sums_its_scenarios_and_resumes_from_its_folder(tmp_path, monkeypatch):
    import ecotraj.gap as gap
    from ecotraj._core import InvalidParameterError

    settings = dict(start=100.0, end=115.0, preview_horizons=[5.0])
    grid = gap.decompose_grid(["truck"], ["HWFET"], ["flat", "steep"], "sqp", out=str(tmp_path), jobs=2, **settings)
    assert sorted(grid) == [("truck", "HWFET", "flat"), ("truck", "HWFET", "steep")]
    alone = {road: decompose("truck", "HWFET", road, "sqp", **settings) for road in ("flat", "steep")}
    for road, rows in alone.items():
        assert [(r.label, r.fuel_ml, r.distance_m) for r in grid[("truck", "HWFET", road)]] == \
            [(r.label, r.fuel_ml, r.distance_m) for r in rows]
    total = gap.summed(grid)["truck"]
    for k, row in enumerate(total):
        flat, steep = alone["flat"][k], alone["steep"][k]
        fuel, dist = flat.fuel_ml + steep.fuel_ml, flat.distance_m + steep.distance_m
        assert np.isclose(row.l_per_100km, 100 * fuel / dist)
        bound = 100 * (alone["flat"][0].fuel_ml + alone["steep"][0].fuel_ml) / total[0].distance_m
        assert np.isclose(row.above_bound_pct, 100 * (row.l_per_100km - bound) / bound)
        # Equal windows: the RMS acceleration of the two runs together.
        assert np.isclose(row.rms_accel_m_s2, np.sqrt((flat.rms_accel_m_s2 ** 2 + steep.rms_accel_m_s2 ** 2) / 2))
        assert row.emergency_steps == flat.emergency_steps + steep.emergency_steps
    # A second call reads the folder instead of solving again...
    def solve_again(*args, **kwargs):
        raise AssertionError("solved again")

    monkeypatch.setattr(gap, "decompose", solve_again)
    again = gap.decompose_grid(["truck"], ["HWFET"], ["flat", "steep"], "sqp", out=str(tmp_path), **settings)
    assert [r.fuel_ml for r in again[("truck", "HWFET", "steep")]] == [r.fuel_ml for r in alone["steep"]]
    # ...and refuses a folder made with other settings.
    with pytest.raises(InvalidParameterError, match="truck_HWFET_flat.json holds a decomposition with other settings"):
        gap.decompose_grid(["truck"], ["HWFET"], ["flat"], "sqp", out=str(tmp_path), **{**settings, "horizon": 10.0})


def test_cli_grid_flags_need_a_folder():
    bad = run_cli("gap", "--vehicles", "truck,sedan")
    assert bad.returncode == 2 and "--out" in bad.stderr
