"""A failed cluster is a failure, not a run's: against a real Dask scheduler and worker
(subprocesses on the loopback interface), each step bounded in time."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ecotraj_command, run_cli

distributed = pytest.importorskip("distributed")

# Six runs of about a second each (HWFET's paper window, qp): a sweep takes several seconds.
GRID = ["--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat,rolling,steep", "--planners", "qp",
        "--horizons", "5,10", "--slope-prediction", "on", "--no-progress", "--no-bound", "--fig3", "none"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(cond, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and one single-threaded worker (with its nanny) as subprocesses; yields
    (address, scheduler process, worker process, env overrides it was started with)."""
    procs = []

    def start(env_extra=None):
        port = free_port()
        address = f"tcp://127.0.0.1:{port}"
        env = {**os.environ, **(env_extra or {})}
        log = open(tmp_path / "cluster.log", "a")
        sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], env=env, stdout=log, stderr=log)
        procs.append(sched)
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1",
                                   "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                                  stdout=log, stderr=log)
        procs.append(worker)
        with distributed.Client(address, timeout="30s") as c:
            c.wait_for_workers(1, timeout=60)
        return address, sched, worker

    yield start
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=30)


def journal_lines(out: Path) -> list[dict]:
    path = out / "runs.jsonl"
    return [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []


def test_a_silent_port_is_refused_quickly(tmp_path):
    # A port that accepts and never speaks (as the dashboard's HTTP port): the client used
    # to wait forever for the scheduler's handshake.
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        t0 = time.monotonic()
        r = run_cli("table", *GRID, "--scheduler", address, "--out", str(tmp_path / "s"))
        took = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no Dask scheduler" in lines[0] and "handshake" in lines[0], r.stderr
    assert took < 30, f"took {took:.1f} s"


def test_a_lost_scheduler_leaves_an_unfinished_sweep_with_exit_3(tmp_path, cluster):
    address, sched, _ = cluster()
    out = tmp_path / "lost"
    sweep = subprocess.Popen([*ecotraj_command(), "table", *GRID, "--scheduler", address, "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Killed once the first run is journalled: the other five are queued or running.
    wait_until(lambda: len(journal_lines(out)) >= 1 or sweep.poll() is not None, 120, "the first record")
    sched.send_signal(signal.SIGKILL)
    _, err = sweep.communicate(timeout=180)
    done = journal_lines(out)
    assert sweep.returncode == 3, err
    assert 1 <= len(done) < 6 and all(r["status"] == "ok" for r in done)
    lines = err.strip().splitlines()
    unfinished = [x for x in lines if "unfinished" in x]
    assert len(unfinished) == 1, err
    assert f"{6 - len(done)} runs of the grid are not recorded" in unfinished[0]
    assert f"ecotraj table --vehicles truck" in unfinished[0] and str(out) in unfinished[0]
    assert "Traceback" not in err and "CommClosedError" not in err, err
    assert len(lines) <= 3, err  # the sweep's line, the unfinished line (and the lost runs' note)


def test_a_killed_worker_is_retried_not_journalled_as_failed(tmp_path, cluster):
    # With no failures allowed, the scheduler fails a task whose worker dies (KilledWorker);
    # the nanny starts a new worker and the sweep submits the run again.
    address, _, _ = cluster({"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"})
    out = tmp_path / "killed"
    sweep = subprocess.Popen([*ecotraj_command(), "table", *GRID, "--roads", "steep", "--horizons", "5",
                              "--scheduler", address, "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    with distributed.Client(address, timeout="30s") as c:
        # Kill the worker while it runs the sweep's task (not before, not after).
        wait_until(lambda: any(c.processing().values()) or sweep.poll() is not None, 120, "a running task")
        assert sweep.poll() is None
        (pid,) = c.run(os.getpid).values()
        os.kill(pid, signal.SIGKILL)
        _, err = sweep.communicate(timeout=180)
    assert sweep.returncode == 0, err
    recs = journal_lines(out)
    assert len(recs) == 1 and recs[0]["status"] == "ok", recs
