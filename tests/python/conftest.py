"""Shared helpers of the Python tests. They run through the installed package (`make test`
installs it): `import ecotraj` and the `ecotraj` console script."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

# A short window of a bundled cycle keeps every closed-loop test well under a second.
SHORT = dict(vehicle="truck", cycle="HWFET", road="steep", start=100.0, end=140.0)


def ecotraj_command() -> list[str]:
    exe = shutil.which("ecotraj")
    return [exe] if exe else [sys.executable, "-m", "ecotraj.cli"]


def run_cli(*args: str, cwd: os.PathLike | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*ecotraj_command(), *args], capture_output=True, text=True, cwd=cwd, timeout=120
    )


def one_line_error(out: subprocess.CompletedProcess, *needles: str) -> str:
    """Asserts the CLI's bad-input contract on a finished run: exit code 2, nothing on stdout,
    exactly one line on stderr (no traceback) holding each of ``needles``; returns the line."""
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    assert out.stdout == ""
    lines = out.stderr.splitlines()
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture
def write(tmp_path: Path):
    """write(name, text) -> path of a file in the test's temporary folder."""

    def _write(name: str, text: str) -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p

    return _write
