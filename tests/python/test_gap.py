"""``ecotraj gap``: the decomposition's rows against the runs and optima they are made of."""

from __future__ import annotations

import json

import numpy as np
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
