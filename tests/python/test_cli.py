"""The command line through the installed `ecotraj` script."""

from __future__ import annotations

import json

from conftest import run_cli

WINDOW = ["--cycle", "HWFET", "--start", "100", "--end", "140"]


def test_json_is_exactly_one_object():
    out = run_cli("simulate", "--vehicle", "truck", "--road", "steep", "--planner", "qp", *WINDOW, "--json")
    assert out.returncode == 0, out.stderr
    decoder = json.JSONDecoder()
    obj, end = decoder.raw_decode(out.stdout)
    assert out.stdout[end:].strip() == ""  # nothing but the one object
    assert isinstance(obj, dict)
    assert list(obj)[:8] == ["vehicle", "cycle", "road", "planner", "horizon_s", "slope_prediction", "ego", "leader"]
    assert obj["planner"] == "qp" and obj["horizon_s"] == 5.0 and obj["slope_prediction"] is True
    ego = obj["ego"]
    for k in ("travel_time_s", "distance_m", "fuel_ml", "fuel_rate_ml_s", "l_per_100km", "mean_speed_m_s",
              "improvement_pct", "min_gap_m", "acc_violations", "max_acc_violation_m", "max_jerk_m_s3",
              "rms_accel_m_s2", "planner_failures", "iterations_mean"):
        assert k in ego, k
    assert set(ego["solve_ms"]) >= {"mean", "p50", "p95", "max"}
    assert set(obj["leader"]) >= {"travel_time_s", "distance_m", "fuel_ml", "fuel_rate_ml_s", "l_per_100km", "mean_speed_m_s"}


def test_flags_reach_the_run():
    out = run_cli("simulate", "--vehicle", "sedan", "--road", "rolling", *WINDOW, "--horizon", "3",
                  "--no-slope-prediction", "--w1", "0.2", "--w2", "3", "--d-min", "12", "--d-max", "90", "--json")
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout)
    assert (obj["vehicle"], obj["road"], obj["horizon_s"], obj["slope_prediction"]) == ("sedan", "rolling", 3.0, False)
    st = obj["settings"]
    assert (st["w1"], st["w2"], st["d_min"], st["d_max"]) == (0.2, 3.0, 12.0, 90.0)
    assert obj["window_s"] == [100.0, 140.0]


def test_readable_summary_csv_and_plot(tmp_path):
    csv_path, png_path = tmp_path / "traj.csv", tmp_path / "fig.png"
    out = run_cli("simulate", *WINDOW, "--road", "steep", "--csv", str(csv_path), "--plot", str(png_path))
    assert out.returncode == 0, out.stderr
    assert "L/100km" in out.stdout and "leader" in out.stdout
    assert csv_path.read_text().splitlines()[0].startswith("time_s,")
    assert len(csv_path.read_text().splitlines()) == 401
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_user_cycle_runs_whole(tmp_path):
    cyc = tmp_path / "mine.csv"
    cyc.write_text("time_s,speed_m_s\n0,8\n15,12\n30,10\n")
    out = run_cli("simulate", "--cycle", str(cyc), "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["window_s"] == [0.0, 30.0]


def test_help_lists_simulate():
    out = run_cli("--help")
    assert out.returncode == 0 and "simulate" in out.stdout
