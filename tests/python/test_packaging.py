"""The package as a user installs it: optional extras, output paths checked before a run,
``python -m ecotraj``, results as data frames."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import ecotraj
from conftest import SHORT, run_cli

SHORT_FLAGS = ["--vehicle", "truck", "--cycle", "HWFET", "--road", "steep", "--start", "100", "--end", "140"]


def run_without(module: str, *args: str) -> subprocess.CompletedProcess:
    """The command line in a Python where `module` cannot be imported (as if not installed)."""
    code = (f"import sys; sys.modules[{module!r}] = None\n"
            "from ecotraj.cli import main\n"
            f"sys.exit(main({list(args)!r}))")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("module, extra, args", [
    ("casadi", "nlp", ["simulate", *SHORT_FLAGS, "--planner", "nlp"]),
    ("matplotlib", "plot", ["simulate", *SHORT_FLAGS, "--plot", "fig.png"]),
    ("fastsim", "fastsim", ["simulate", *SHORT_FLAGS, "--score", "fastsim"]),
    ("sumo", "sumo", ["simulate", *SHORT_FLAGS, "--score", "sumo-emissions"]),
    ("distributed", "dask", ["table", "--out", "sweep", "--scheduler", "tcp://127.0.0.1:1", "--vehicles", "truck",
                             "--cycles", "HWFET", "--roads", "flat", "--planners", "qp", "--start", "100", "--end", "110"]),
])
def test_a_missing_extra_exits_2_with_one_line_naming_it(module, extra, args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = run_without(module, *args)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"ecotraj[{extra}]" in lines[0], p.stderr
    assert not (tmp_path / "fig.png").exists()


def test_a_missing_extra_is_a_typed_error_in_python(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(ecotraj.MissingExtraError) as e:
        ecotraj.simulate(planner="nlp", **SHORT)
    assert e.value.extra == "nlp" and e.value.module == "casadi"
    assert isinstance(e.value, ecotraj.EcoError)
    # The Rust planners need no extra.
    assert ecotraj.simulate(planner="qp", **SHORT).steps == 400


def test_outputs_in_a_missing_folder_are_written(tmp_path):
    csv, fig = tmp_path / "out" / "a" / "run.csv", tmp_path / "out" / "b" / "run.png"
    p = run_cli("simulate", *SHORT_FLAGS, "--csv", str(csv), "--plot", str(fig))
    assert p.returncode == 0, p.stderr
    assert csv.stat().st_size > 0 and fig.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("flag", ["--csv", "--plot"])
def test_an_output_that_cannot_be_written_fails_before_the_run(flag, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    # Its folder would have to be made inside a file; the folder itself as the file.
    for target in (blocker / "sub" / "out.x", tmp_path):
        p = run_cli("simulate", *SHORT_FLAGS, "--planner", "sqp", "--progress", flag, str(target))
        assert p.returncode == 2
        assert p.stderr.strip().splitlines() == [p.stderr.strip()] and f"cannot write {flag} {target}" in p.stderr
        assert "step" not in p.stderr  # no progress bar: the run never started


def test_table_out_must_be_a_folder(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    p = run_cli("table", "--out", str(f), "--vehicles", "truck", "--cycles", "HWFET", "--roads", "flat",
                "--planners", "qp", "--start", "100", "--end", "110")
    assert p.returncode == 2 and f"cannot write --out {f}" in p.stderr


def test_python_m_ecotraj_is_the_command_line():
    p = subprocess.run([sys.executable, "-m", "ecotraj", "--version"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == f"ecotraj {ecotraj.__version__}"
    bad = subprocess.run([sys.executable, "-m", "ecotraj", "simulate", "--planner", "nope", *SHORT_FLAGS],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown planner `nope`" in bad.stderr


def test_to_dataframe_holds_the_trajectory():
    import pandas as pd  # the extra `pandas` (make test installs every extra)

    from ecotraj.simulation import TRAJECTORY_COLUMNS

    r = ecotraj.simulate(planner="qp", **SHORT)
    df = r.to_dataframe()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == list(TRAJECTORY_COLUMNS) and len(df) == r.steps
    for k in TRAJECTORY_COLUMNS:
        np.testing.assert_array_equal(df[k].to_numpy(), r.trajectory[k])


@pytest.mark.parametrize("module, scorer", [("fastsim", "fastsim"), ("sumo", "sumo-emissions")])
def test_a_scorer_without_its_extra_is_a_typed_error(module, scorer, monkeypatch):
    result = ecotraj.simulate(planner="qp", **SHORT)
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ecotraj.MissingExtraError) as e:
        result.score(scorer)
    assert e.value.extra == module and e.value.module == module
    assert f"ecotraj[{module}]" in str(e.value)
