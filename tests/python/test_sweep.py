"""`ecotraj table` and `ecotraj.sweep`: a small grid end to end, resume after kill -9 and
Ctrl-C, failing runs recorded and skipped, the weights file, the journal's torn tail, the
process executor (NLP), and the Dask path on a LocalCluster."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import run_cli

import ecotraj
from ecotraj import sweep
from ecotraj.cli import main
from ecotraj.journal import Journal, run_key

# One cycle window of 40 s, two roads, qp and sqp: 4 runs of a few seconds.
SMALL = ["--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat,steep", "--planners", "qp,sqp",
         "--horizons", "5", "--slope-prediction", "on", "--start", "100", "--end", "140", "--no-progress"]
# The same grid with the QP planner alone (2 runs).
SMALL_QP = ["qp" if a == "qp,sqp" else a for a in SMALL]


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _journal_lines(out: Path) -> list[str]:
    p = out / "runs.jsonl"
    return p.read_text().splitlines() if p.exists() else []


def test_small_grid_end_to_end(tmp_path):
    out = tmp_path / "t"
    r = run_cli("table", *SMALL, "--jobs", "2", "--out", str(out), "--fig3", "truck:HWFET:steep")
    assert r.returncode == 0, r.stderr
    for name in ("runs.jsonl", "runs.csv", "table1.md", "table1.csv", "table2.md", "table2.csv",
                 "saving_vs_solve_time.png", "fig3_truck_HWFET_steep.png"):
        assert (out / name).stat().st_size > 0, name
    assert "Truck-QP-5" in r.stdout and "Truck-SQP-5" in r.stdout and "Truck-L" in r.stdout

    runs = _csv(out / "runs.csv")
    assert len(runs) == 4 and all(x["status"] == "ok" for x in runs)
    assert {(x["planner"], x["road"]) for x in runs} == {("qp", "flat"), ("qp", "steep"), ("sqp", "flat"), ("sqp", "steep")}
    row = runs[0]
    # Every input, the settings it ran with, the run's and the leader's metrics.
    for col in ("vehicle", "cycle", "road", "planner", "horizon_s", "slope_prediction", "start_s", "end_s", "preset",
                "w1", "w2", "w3", "d_min", "d_max", "d_init", "settings_w3", "settings_d_max", "ego_fuel_ml",
                "ego_distance_m", "ego_solve_ms_mean", "ego_acc_violations", "leader_fuel_ml", "leader_distance_m",
                "wall_s", "key", "agent"):
        assert col in row, col
    by_planner = {p: [x for x in runs if x["planner"] == p] for p in ("qp", "sqp")}
    # The paper's problems by default: the SQP solves the NLP's.
    assert {x["preset"] for x in by_planner["qp"]} == {"paper-qp"}
    assert {x["preset"] for x in by_planner["sqp"]} == {"paper-nlp"}

    t1 = {x["agent"]: x for x in _csv(out / "table1.csv")}
    assert list(t1) == ["Truck-L", "Truck-QP-5", "Truck-SQP-5"]
    for p, agent in (("qp", "Truck-QP-5"), ("sqp", "Truck-SQP-5")):
        rows = by_planner[p]
        fuel = sum(float(x["ego_fuel_ml"]) for x in rows)
        dist = sum(float(x["ego_distance_m"]) for x in rows)
        time_s = sum(float(x["ego_travel_time_s"]) for x in rows)
        lfuel = sum(float(x["leader_fuel_ml"]) for x in rows)
        ldist = sum(float(x["leader_distance_m"]) for x in rows)
        a = t1[agent]
        assert float(a["fuel_ml"]) == pytest.approx(fuel, rel=1e-12)
        assert float(a["distance_m"]) == pytest.approx(dist, rel=1e-12)
        assert float(a["time_s"]) == pytest.approx(time_s, rel=1e-12)
        assert float(a["l_per_100km"]) == pytest.approx(fuel * 100 / dist, rel=1e-12)
        assert float(a["mean_speed_m_s"]) == pytest.approx(dist / time_s, rel=1e-12)
        lead = lfuel * 100 / ldist
        assert float(a["improvement_pct"]) == pytest.approx((lead - fuel * 100 / dist) / lead * 100, rel=1e-9)
        w = [float(x["ego_travel_time_s"]) for x in rows]
        m = [float(x["ego_solve_ms_mean"]) for x in rows]
        assert float(a["solve_ms_mean"]) == pytest.approx(sum(a_ * b for a_, b in zip(w, m)) / sum(w), rel=1e-9)
        assert float(a["cpu_s"]) == pytest.approx(sum(float(x["cpu_s"]) for x in rows), rel=1e-9)
        assert 0 < float(a["cpu_s"])
    # The leader row: each scenario once.
    qp_rows = by_planner["qp"]
    assert float(t1["Truck-L"]["fuel_ml"]) == pytest.approx(sum(float(x["leader_fuel_ml"]) for x in qp_rows), rel=1e-12)

    t2 = _csv(out / "table2.csv")
    assert len(t2) == 1 and t2[0]["agent"] == "Truck-SQP-5" and t2[0]["baseline"] == "Truck-QP-5"
    lq, ls = float(t1["Truck-QP-5"]["l_per_100km"]), float(t1["Truck-SQP-5"]["l_per_100km"])
    vq, vs = float(t1["Truck-QP-5"]["mean_speed_m_s"]), float(t1["Truck-SQP-5"]["mean_speed_m_s"])
    assert float(t2[0]["fuel_saving_pct"]) == pytest.approx((lq - ls) / lq * 100, rel=1e-9)
    assert float(t2[0]["speed_loss_pct"]) == pytest.approx((vq - vs) / vq * 100, rel=1e-9)
    sq, ss = float(t1["Truck-QP-5"]["solve_ms_mean"]), float(t1["Truck-SQP-5"]["solve_ms_mean"])
    assert float(t2[0]["solve_time_multiple"]) == pytest.approx(ss / sq, rel=1e-9)
    assert "| Truck-SQP-5 |" in (out / "table2.md").read_text()

    # A rerun runs nothing and rewrites the same tables.
    before = _journal_lines(out)
    r2 = run_cli("table", *SMALL, "--jobs", "2", "--out", str(out), "--fig3", "none")
    assert r2.returncode == 0, r2.stderr
    assert "4 already done, 0 run now" in r2.stderr
    assert _journal_lines(out) == before
    assert _csv(out / "table1.csv") == list(t1.values())

    # --report-only runs nothing: the tables of a sub-grid (qp only), and of a grid not run.
    assert main(["table", *SMALL_QP, "--out", str(out), "--report-only", "--fig3", "none"]) == 0
    assert [x["agent"] for x in _csv(out / "table1.csv")] == ["Truck-L", "Truck-QP-5"]
    assert _journal_lines(out) == before
    other = list(SMALL_QP)
    other[other.index("flat,steep")] = "rolling"
    assert main(["table", *other, "--out", str(out), "--report-only", "--fig3", "none"]) == 0
    assert "0 of 1 runs completed, 1 not run yet" in (out / "table1.md").read_text()


# A grid of 4 qp runs of 400 s at a 20 s horizon (about 0.5 s each on a 2-core machine in
# 2026): long enough to kill part way, which the tests need (runs of 80 s at 5 s took 26 ms
# and finished before the signal). No bounds: they are not what is tested here.
RESUME = ["--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat,steep", "--planners", "qp",
          "--horizons", "20", "--slope-prediction", "on,off", "--start", "100", "--end", "500", "--no-progress",
          "--fig3", "none", "--no-bound"]


def _spawn(args: list[str]) -> subprocess.Popen:
    # SIGINT back to Python's handler: a child of a background job inherits it ignored.
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from ecotraj.cli import main; sys.exit(main(sys.argv[1:]))")
    return subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for_lines(out: Path, n: int, proc: subprocess.Popen, timeout: float = 120) -> None:
    t0 = time.monotonic()
    while len(_journal_lines(out)) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "the sweep recorded too few runs in time"
        time.sleep(0.05)


def _check_complete(out: Path, first: list[str], total: int) -> None:
    lines = _journal_lines(out)
    assert lines[: len(first)] == first  # nothing lost or rewritten
    keys = [json.loads(x)["key"] for x in lines]
    assert len(keys) == len(set(keys)) == total  # nothing repeated, nothing missing
    assert all(json.loads(x)["status"] == "ok" for x in lines)
    assert len(_csv(out / "runs.csv")) == total


def _children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("executor", ["threads", "processes"])
def test_resume_after_kill_9(tmp_path, executor):
    out = tmp_path / "k"
    proc = _spawn(["table", *RESUME, "--jobs", "1", "--executor", executor, "--out", str(out)])
    _wait_for_lines(out, 2, proc)
    workers = [c for c in _children(proc.pid) if os.path.isdir("/proc")]
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    if executor == "processes":
        # Orphaned workers notice and exit (they do not wait on their queue forever).
        t0 = time.monotonic()
        while any(_alive(w) for w in workers) and time.monotonic() - t0 < 30:
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)]
    first = _journal_lines(out)
    assert 2 <= len(first) < 4, "the sweep ended before it could be killed"
    for line in first:
        json.loads(line)  # every finished run is readable
    assert main(["table", *RESUME, "--jobs", "2", "--out", str(out)]) == 0
    _check_complete(out, first, 4)


def test_ctrl_c_stops_and_resumes(tmp_path, monkeypatch, capsys):
    # Deterministic: SIGINT is raised in the coordinator right after the first record is on
    # disk, whatever the runs' speed (a signal sent from outside could come after the last).
    import signal as _signal

    from ecotraj import journal

    real_append = journal.Journal.append
    appended = []

    def append_then_interrupt(self, record):
        real_append(self, record)
        appended.append(record["key"])
        if len(appended) == 1:
            _signal.raise_signal(_signal.SIGINT)

    out = tmp_path / "c"
    monkeypatch.setattr(journal.Journal, "append", append_then_interrupt)
    assert main(["table", *RESUME, "--jobs", "2", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "tables of them written" in err
    first = _journal_lines(out)
    assert len(first) == 1
    assert len(_csv(out / "runs.csv")) == 1  # runs.csv written on the way out
    assert "1 of 4 runs completed" in (out / "table1.md").read_text()  # and the tables of what is done
    monkeypatch.setattr(journal.Journal, "append", real_append)
    assert main(["table", *RESUME, "--jobs", "2", "--out", str(out)]) == 0
    _check_complete(out, first, 4)


def test_ctrl_c_while_drawing_figures_still_writes_the_tables(tmp_path, monkeypatch, capsys):
    # Ctrl-C after the last run, while the figures are drawn: exit 130 with the tables written.
    from ecotraj import tables

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tables, "plot_saving_vs_solve_time", interrupted)
    out = tmp_path / "fig"
    assert main(["table", *SMALL_QP, "--out", str(out), "--fig3", "none"]) == 130
    err = capsys.readouterr().err
    assert "tables of them written" in err and "interrupted" in err
    assert "2 of 2 runs completed" in (out / "table1.md").read_text()
    assert not (out / "saving_vs_solve_time.png").exists()


def test_torn_last_line_is_dropped_and_redone(tmp_path):
    out = tmp_path / "torn"
    assert main(["table", *SMALL_QP, "--out", str(out), "--fig3", "none"]) == 0
    lines = _journal_lines(out)
    assert len(lines) == 2
    # As if killed in the middle of writing the second record.
    (out / "runs.jsonl").write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    assert len(Journal(str(out)).records()) == 1
    assert main(["table", *SMALL_QP, "--out", str(out), "--fig3", "none"]) == 0
    again = _journal_lines(out)
    assert len(again) == 2 and again[0] == lines[0]
    assert json.loads(again[1])["key"] == json.loads(lines[1])["key"]


def test_failing_run_is_recorded_and_skipped(tmp_path, capsys):
    out = tmp_path / "f"
    # NYCC lasts 598 s: the window 560..600 s fails on it, and fits HWFET.
    args = ["table", "--vehicles", "truck", "--cycles", "HWFET,NYCC", "--roads", "flat", "--planners", "qp",
            "--horizons", "5", "--slope-prediction", "on", "--start", "560", "--end", "600", "--no-progress",
            "--fig3", "none", "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "1 runs of the grid failed" in err
    runs = {x["cycle"]: x for x in _csv(out / "runs.csv")}
    assert runs["HWFET"]["status"] == "ok" and runs["HWFET"]["error"] == ""
    assert runs["NYCC"]["status"] == "failed" and "InvalidParameterError" in runs["NYCC"]["error"]
    assert runs["NYCC"]["ego_fuel_ml"] == ""
    t1 = {x["agent"]: x for x in _csv(out / "table1.csv")}
    assert t1["Truck-QP-5"]["runs"] == "1/2"
    assert float(t1["Truck-QP-5"]["fuel_ml"]) == pytest.approx(float(runs["HWFET"]["ego_fuel_ml"]))
    # A rerun skips the failed run; --retry-failed runs it again.
    n = len(_journal_lines(out))
    assert main(args) == 1
    assert len(_journal_lines(out)) == n
    assert main([*args, "--retry-failed"]) == 1
    lines = _journal_lines(out)
    assert len(lines) == n + 1 and json.loads(lines[-1])["inputs"]["cycle"] == "NYCC"


def test_weights_file_sets_each_planner_and_bad_settings_fail_runs(tmp_path, write):
    w = write("w.toml", "d_init = 60\n[qp]\nw2 = 3\n[sqp]\nd_min = 200\nd_max = 100\n")
    out = tmp_path / "w"
    assert main(["table", *SMALL, "--weights-file", str(w), "--out", str(out), "--fig3", "none"]) == 1
    runs = _csv(out / "runs.csv")
    qp = [x for x in runs if x["planner"] == "qp"]
    sqp = [x for x in runs if x["planner"] == "sqp"]
    assert all(x["status"] == "ok" and float(x["w2"]) == 3 and float(x["settings_w2"]) == 3 for x in qp)
    assert all(float(x["d_init"]) == 60 and float(x["settings_d_init"]) == 60 for x in qp)
    assert all(x["status"] == "failed" and "d_min" in x["error"] for x in sqp)
    t2 = _csv(out / "table2.csv")
    assert t2[0]["runs"] == "0"  # nothing to compare


def test_bad_weights_file_is_one_line_exit_2(write):
    w = write("bad.toml", "[qp]\nw9 = 1\n")
    r = run_cli("table", *SMALL, "--weights-file", str(w), "--out", str(Path(w).parent / "o"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "unknown setting `w9`" in r.stderr
    r = run_cli("table", *SMALL, "--planners", "qp,warp", "--out", str(Path(w).parent / "o"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "warp" in r.stderr


def test_defaults_are_the_papers_grid_and_names():
    specs = sweep.make_grid()
    assert len(specs) == 432 and len({s.key for s in specs}) == 432
    by = {(s.planner, s.vehicle, s.cycle, s.road, s.horizon_s, s.slope_prediction): s for s in specs}
    qp = by[("qp", "truck", "HWFET", "steep", 5.0, True)]
    assert (qp.preset, qp.w1, qp.w2, qp.d_min, qp.d_max, qp.d_init) == ("paper-qp", 0.1, 2.0, 10.0, 110.0, 50.0)
    assert (qp.start_s, qp.end_s) == (12.0, 750.0)
    nlp = by[("nlp", "sedan", "NYCC", "flat", 10.0, False)]
    assert (nlp.preset, nlp.w2, nlp.w3) == ("paper-nlp", 5.0, 10.0)
    safe = {s.planner: s.preset for s in sweep.make_grid(presets="default")}
    assert safe == {"qp": "qp", "sqp": "sqp", "nlp": "nlp"}
    with pytest.raises(ecotraj.InvalidParameterError):
        sweep.make_grid(presets="fast")
    assert nlp.agent == "Sedan-NLP-10F" and qp.agent == "Truck-QP-5" and sweep.leader_name("truck") == "Truck-L"
    # The key covers every input.
    base = qp.inputs()
    for k, v in base.items():
        changed = dict(base, **{k: (not v) if isinstance(v, bool) else (v + "x" if isinstance(v, str) else v + 1)})
        assert run_key(changed) != qp.key, k
    assert run_key(dict(base, horizon_s=5)) == qp.key  # 5 and 5.0 alike


def test_nlp_runs_in_processes(tmp_path):
    pytest.importorskip("casadi")
    out = tmp_path / "n"
    args = ["table", "--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat,steep", "--planners", "qp,nlp",
            "--horizons", "5", "--slope-prediction", "on", "--start", "100", "--end", "110", "--jobs", "2",
            "--no-progress", "--fig3", "none", "--out", str(out)]
    r = run_cli(*args)
    assert r.returncode == 0, r.stderr
    assert "on processes" in r.stderr
    runs = _csv(out / "runs.csv")
    assert len(runs) == 4 and all(x["status"] == "ok" for x in runs)
    assert len({x["worker"].split("/")[0] for x in runs}) >= 1
    t2 = _csv(out / "table2.csv")
    assert t2[0]["agent"] == "Truck-NLP-5" and math.isfinite(float(t2[0]["solve_time_multiple"]))


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    import ecotraj

    out = tmp_path / "dask"
    grid = [a for a in SMALL]
    grid[grid.index("flat,steep")] = "steep"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        assert main(["table", *grid, "--scheduler", address, "--out", str(out), "--fig3", "truck:HWFET:steep"]) == 0
        # Resumes like a local sweep: nothing to do the second time.
        n = len(_journal_lines(out))
        assert main(["table", *grid, "--scheduler", address, "--out", str(out), "--fig3", "none"]) == 0
        assert len(_journal_lines(out)) == n == 2
    runs = {x["planner"]: x for x in _csv(out / "runs.csv")}
    assert set(runs) == {"qp", "sqp"} and all(x["status"] == "ok" for x in runs.values())
    # Same closed loop as run here directly (deterministic planners).
    direct = ecotraj.simulate("truck", "HWFET", "steep", planner="sqp", start=100, end=140,
                              preset=runs["sqp"]["preset"])
    assert float(runs["sqp"]["ego_fuel_ml"]) == pytest.approx(direct.summary["ego"]["fuel_ml"], rel=1e-9)
    assert [x["agent"] for x in _csv(out / "table1.csv")] == ["Truck-L", "Truck-QP-5", "Truck-SQP-5"]
    assert (out / "fig3_truck_HWFET_steep.png").exists()  # trajectories come back from the workers


def test_dask_unreachable_scheduler_is_an_eco_error(tmp_path):
    pytest.importorskip("distributed")
    from ecotraj import EcoError

    specs = sweep.make_grid(["truck"], ["HWFET"], ["flat"], ["qp"], [5], [True], start=100, end=110)
    with pytest.raises(EcoError, match="cannot reach the Dask scheduler"):
        sweep.run_sweep(specs, str(tmp_path / "u"), scheduler="tcp://127.0.0.1:9", scheduler_timeout=1.0)


def test_second_sweep_on_same_folder_is_refused(tmp_path):
    out = tmp_path / "l"
    j = Journal(str(out)).open_for_append()
    try:
        r = run_cli("table", *SMALL, "--out", str(out))
        assert r.returncode == 2 and "another sweep" in r.stderr
    finally:
        j.close()


def test_python_api(tmp_path):
    specs = sweep.make_grid(["sedan"], ["HWFET"], ["rolling"], ["qp"], [5], [True, False], start=100, end=130)
    seen = []
    rep = sweep.run_sweep(specs, str(tmp_path / "api"), jobs=2, on_record=seen.append)
    assert (rep.total, rep.ran, rep.failed, rep.executor) == (2, 2, 0, "threads")
    recs = sweep.records_for(specs, str(tmp_path / "api"))
    assert [r["key"] for r in recs] == [s.key for s in specs]
    assert {r["agent"] for r in seen} == {"Sedan-QP-5", "Sedan-QP-5F"}
    rep2 = sweep.run_sweep(specs, str(tmp_path / "api"))
    assert (rep2.skipped, rep2.ran) == (2, 0)
    assert os.path.exists(tmp_path / "api" / "runs.csv")


def test_bounds_are_journalled_once_and_a_failed_bound_is_not_fatal(tmp_path, monkeypatch):
    """One bound per scenario (not per planner), journalled; a resumed sweep reads it back
    instead of solving again; a failing bound is recorded and its runs get no gap."""
    import ecotraj.optimum
    from ecotraj import tables

    out = str(tmp_path / "b")
    specs = sweep.make_grid(["truck"], ["HWFET"], ["flat", "steep"], ["qp", "sqp"], [5], [True], start=100, end=160)
    assert sweep.run_sweep(specs, out, jobs=1).failed == 0
    real = ecotraj.optimum.optimum
    calls = []

    def optimum(vehicle, cycle, road, **kw):
        calls.append(road)
        if road == "flat":
            raise ecotraj.InvalidParameterError("injected")
        return real(vehicle, cycle, road, **kw)

    monkeypatch.setattr(ecotraj.optimum, "optimum", optimum)
    rep = sweep.run_bounds(specs, out)
    assert (rep.total, rep.ran, rep.failed) == (2, 2, 1) and sorted(calls) == ["flat", "steep"]
    again = sweep.run_bounds(specs, out)
    assert (again.skipped, again.ran) == (2, 0) and len(calls) == 2
    bounds = sweep.bounds_for(specs, out)
    assert {b["status"] for b in bounds.values()} == {"ok", "failed"}
    recs = sweep.records_for(specs, out)
    rows = {r.agent: r for r in tables.table1(specs, recs, bounds)}
    steep = {s.key: s for s in specs if s.road == "steep"}
    for agent in ("Truck-QP-5", "Truck-SQP-5"):
        r = rows[agent]
        assert r.bound_runs == 1 and r.runs_ok == 2
        # From the sums over the one bounded run: that run's own gap.
        (rec,) = [x for x in recs if x["agent"] == agent and x["key"] in steep]
        gap = tables.run_gap_pct(rec, bounds[rec["key"]])
        assert gap > 0 and math.isclose(r.gap_to_bound_pct, gap, rel_tol=1e-12)
    w = tables.write_reports(specs, out, figures=False)
    assert "above bound (%)" in w.table1_md
    runs = _csv(Path(out) / "runs.csv")
    by_road = {(x["planner"], x["road"]): x for x in runs}
    assert float(by_road[("qp", "steep")]["bound_gap_pct"]) > 0 and by_road[("qp", "flat")]["bound_gap_pct"] == ""
    assert by_road[("qp", "flat")]["bound_status"] == "failed"
    off = tables.write_reports(specs, out, figures=False, bound=False)
    lines = [line.split(" | ") for line in off.table1_md.splitlines() if line.startswith("| Truck-")]
    col = [c.strip() for c in off.table1_md.splitlines()[2].split("|")].index("above bound (%)") - 1
    assert lines and all(cells[col].strip() == "-" for cells in lines)
