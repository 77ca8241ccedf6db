"""The clairvoyant optimum against an independent CasADi/IPOPT build of the same problem, the
closed loops it bounds, and its command line."""

import json

import numpy as np
import pytest

import ecotraj
from ecotraj.cli import main
from ecotraj.optimum import SUMMARY_KEYS, optimum, solve_ipopt


@pytest.mark.parametrize("vehicle,road,end", [("truck", "steep", 160.0), ("sedan", "rolling", 220.0)])
def test_rust_optimum_matches_ipopt_and_bounds_the_closed_loops(vehicle, road, end):
    r = optimum(vehicle, "HWFET", road, start=100.0, end=end)
    s = r.summary
    assert s["status"] == "converged" and s["kkt_residual"] <= 1e-6 and s["max_violation"] <= 1e-6
    qp = ecotraj.simulate(vehicle, "HWFET", road, planner="qp", preset="sqp", start=100.0, end=end)
    ip = solve_ipopt(r.problem, qp.trajectory)
    assert ip["success"], ip["status"]
    assert abs(ip["objective"] - s["objective_value"]) <= 1e-6 * abs(ip["objective"])
    # Never above any planner's closed-loop fuel on the same window.
    for planner in ("qp", "sqp"):
        run = ecotraj.simulate(vehicle, "HWFET", road, planner=planner, start=100.0, end=end)
        assert run.summary["ego"]["acc_violations"] == 0
        assert s["fuel_ml"] <= run.summary["ego"]["fuel_ml"]
        assert r.gap_pct(run.summary["ego"]["l_per_100km"]) > 0


@pytest.mark.parametrize("vehicle,road", [("truck", "steep"), ("sedan", "rolling")])
def test_stop_and_go_optimum_matches_ipopt(vehicle, road):
    # 60 s of NYCC in which the leader stops for 13 s (the optimum creeps behind it).
    r = optimum(vehicle, "NYCC", road, start=230.0, end=290.0)
    s = r.summary
    assert s["status"] == "converged" and s["kkt_residual"] <= 1e-6 and s["max_violation"] <= 1e-6
    assert min(r.trajectory["v"]) < 1.6
    qp = ecotraj.simulate(vehicle, "NYCC", road, planner="qp", preset="sqp", start=230.0, end=290.0)
    ip = solve_ipopt(r.problem, qp.trajectory)
    assert ip["success"], ip["status"]
    assert abs(ip["objective"] - s["objective_value"]) <= 1e-6 * abs(ip["objective"])


def test_mpc_objective_matches_ipopt():
    r = optimum("truck", "HWFET", "steep", objective="mpc", start=100.0, end=160.0)
    ip = solve_ipopt(r.problem)
    assert ip["success"]
    assert abs(ip["objective"] - r.summary["objective_value"]) <= 1e-6 * abs(ip["objective"])


def test_cli_json_keys_and_bad_windows(capsys):
    assert main(["optimum", "--cycle", "HWFET", "--start", "100", "--end", "130", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert tuple(d)[: len(SUMMARY_KEYS)] == SUMMARY_KEYS
    assert main(["optimum", "--start", "700", "--end", "900"]) == 2
    assert "outside cycle" in capsys.readouterr().err
    assert main(["optimum", "--start", "200", "--end", "100"]) == 2
    assert "start must be before end" in capsys.readouterr().err


def test_a_leader_faster_than_v_max_has_a_bound_that_ipopt_confirms():
    # 32 m/s against the truck's v_max of 27 m/s: no trajectory keeps d_max after ~30 s. The
    # band is softened under the planners' penalties, in Rust and in the CasADi build alike.
    fast = ecotraj.Cycle([0.0, 40.0], [32.0, 32.0], name="fast")
    r = optimum("truck", fast, "flat", start=0.0, end=40.0)
    s = r.summary
    assert s["status"] == "converged" and s["max_violation"] <= 1e-6
    assert s["band_above_m"] > 1.0 and s["band_violations"] > 0 and s["band_below_m"] <= 1e-6
    ip = solve_ipopt(r.problem)
    assert ip["success"], ip["status"]
    assert abs(ip["objective"] - s["objective_value"]) <= 1e-6 * abs(ip["objective"])
    assert abs(ip["sigma_above"].max() - s["band_above_m"]) <= 1e-4
    # A start inside the band's lower side (a cut-in) has a bound too, its violation reported.
    cut_in = optimum("truck", "HWFET", "flat", start=100.0, end=130.0, d_init=10.0).summary
    assert cut_in["status"] == "converged" and cut_in["band_below_m"] > 1.0


def test_simulate_reports_the_gap_to_the_optimum(capsys):
    args = ["simulate", "--vehicle", "truck", "--road", "steep", "--start", "100", "--end", "160", "--json"]
    assert main([*args, "--optimum"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["optimum_status"] == "converged"
    expected = 100 * (d["ego"]["l_per_100km"] - d["optimum_l_per_100km"]) / d["optimum_l_per_100km"]
    assert np.isclose(d["gap_to_optimum_pct"], expected) and expected > 0


def test_simulate_bounds_a_run_under_its_own_preset(capsys):
    """The bound of `simulate --preset paper-sqp --optimum` is the optimum under that preset's
    band (10..210 m), not the default preset's (10..110 m): the wider band lets the optimum
    lag further on the climb and use less fuel."""
    paper = optimum("truck", "HWFET", "steep", preset="paper-sqp", start=100.0, end=130.0)
    default = optimum("truck", "HWFET", "steep", preset="sqp", start=100.0, end=130.0)
    assert paper.summary["fuel_ml"] < 0.99 * default.summary["fuel_ml"]
    args = ["simulate", "--vehicle", "truck", "--road", "steep", "--start", "100", "--end", "130",
            "--preset", "paper-sqp", "--planner", "sqp", "--json", "--optimum"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["settings"]["preset"] == "paper-sqp"
    assert np.isclose(d["optimum_fuel_ml"], paper.summary["fuel_ml"], rtol=1e-9), (d["optimum_fuel_ml"], paper.summary)
