"""Ctrl-C stops every long computation promptly (within about 0.1 s of work; 1.5 s allowed
here on a loaded machine) and the command line exits 130. Each test sends SIGINT only once
the process shows it is inside the long computation (a progress report, a phase's line), so
that the signal never lands before or after it."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import ecotraj_command

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

#: Seconds from SIGINT to the process's exit that the tests accept.
PROMPT = 1.5


class Watched:
    """A process whose stderr is read as it comes, to wait for a marker."""

    def __init__(self, args, **kw):
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
        self.err = ""
        self.out = ""
        self._readers = [threading.Thread(target=self._read, args=(name,), daemon=True) for name in ("err", "out")]
        for r in self._readers:
            r.start()

    def _read(self, name: str):
        stream = self.proc.stderr if name == "err" else self.proc.stdout
        while True:
            c = stream.read(1)
            if not c:
                return
            setattr(self, name, getattr(self, name) + c)

    def wait_for(self, marker: str, timeout: float = 120.0) -> None:
        t0 = time.monotonic()
        while marker not in self.err:
            if self.proc.poll() is not None or time.monotonic() - t0 > timeout:
                self.proc.kill()
                pytest.fail(f"never saw {marker!r} (rc {self.proc.returncode}): {self.err[-2000:]}")
            time.sleep(0.02)

    def interrupt(self):
        """SIGINT; returns (returncode, seconds to exit, stdout)."""
        t0 = time.monotonic()
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(timeout=60)
        took = time.monotonic() - t0
        for r in self._readers:
            r.join(timeout=10)
        return self.proc.returncode, took, self.out


def test_simulate_with_a_long_horizon_stops_at_once():
    # 1500 stages a plan: minutes of work; the bar's first report says the loop is running.
    w = Watched([*ecotraj_command(), "simulate", "--planner", "sqp", "--horizon", "150", "--road", "steep", "--progress"])
    w.wait_for("/7380")
    rc, took, out = w.interrupt()
    assert rc == 130, w.err
    assert took < PROMPT, f"exited {took:.2f} s after SIGINT"
    assert "Traceback" not in w.err and out == ""


def test_optimum_stops_in_its_sqp_and_keeps_the_iterate():
    # The optimum prints nothing until it ends; the warm start (the QP closed loop) takes
    # about 1 s of the solve's 12 s on HWFET steep, so at 4 s the SQP is running.
    w = Watched([*ecotraj_command(), "optimum", "--road", "steep", "--json"])
    time.sleep(4.0)
    assert w.proc.poll() is None, "the optimum ended before the signal"
    rc, took, out = w.interrupt()
    assert rc == 130, w.err
    assert took < PROMPT, f"exited {took:.2f} s after SIGINT"
    assert "PanicException" not in w.err and "NumPy" not in w.err and "Traceback" not in w.err, w.err
    kept = json.loads(out)
    assert kept["status"] == "interrupted"
    # The last accepted iterate: finite, near the limits (an SQP iterate need not meet them).
    assert math.isfinite(kept["max_violation"]) and kept["max_violation"] < 1.0
    assert math.isfinite(kept["fuel_ml"]) and kept["fuel_ml"] > 0


def test_a_sweep_stops_at_once_in_its_bound_phase(tmp_path):
    out = tmp_path / "t"
    w = Watched([*ecotraj_command(), "table", "--vehicles", "truck", "--cycles", "HWFET", "--roads", "steep",
                 "--planners", "qp", "--horizons", "5", "--slope-prediction", "on", "--no-progress",
                 "--fig3", "none", "--out", str(out)])
    w.wait_for("runs in the grid")  # printed when the runs are done, before the bounds start
    time.sleep(0.5)
    rc, took, _ = w.interrupt()
    assert rc == 130, w.err
    assert took < PROMPT + 1.0, f"exited {took:.2f} s after SIGINT"  # + the tables of what is done
    assert "stopped" in w.err and "Traceback" not in w.err, w.err
    assert (out / "runs.jsonl").read_text().count("\n") == 1
    assert not (out / "bounds.jsonl").exists() or (out / "bounds.jsonl").read_text() == ""
