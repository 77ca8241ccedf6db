"""``ecotraj compare`` and ``ecotraj.compare``: several planners on one scenario."""

from __future__ import annotations

import json
import math

import pytest
from conftest import one_line_error, run_cli

import ecotraj
from ecotraj.compare import compare

# 5 s of the cycle (50 steps): the NLP included, each run well under a second.
WINDOW = ["--vehicle", "truck", "--cycle", "HWFET", "--road", "steep", "--start", "100", "--end", "105"]




def test_json_is_one_object_with_every_planner(tmp_path):
    png = tmp_path / "fig.png"
    out = run_cli("compare", *WINDOW, "--planners", "qp,sqp,nlp", "--json", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    obj, end = json.JSONDecoder().raw_decode(out.stdout)
    assert out.stdout[end:].strip() == ""
    assert (obj["vehicle"], obj["cycle"], obj["road"], obj["horizon_s"]) == ("truck", "HWFET", "steep", 5.0)
    assert obj["window_s"] == [100.0, 105.0] and obj["default_window_s"] == [12.0, 750.0]
    assert obj["planners"] == ["qp", "sqp", "nlp"] and list(obj["runs"]) == ["qp", "sqp", "nlp"]
    assert obj["baseline"] == "qp"
    lead = obj["leader"]["l_per_100km"]
    qp = obj["runs"]["qp"]["ego"]["l_per_100km"]
    for name, run in obj["runs"].items():
        e = run["ego"]
        assert e["planner_failures"] == 0
        assert {"p50", "p95"} <= set(e["solve_ms"]) and e["solve_ms"]["p50"] > 0
        assert math.isclose(run["saving_vs_leader_pct"], 100 * (lead - e["l_per_100km"]) / lead, rel_tol=1e-9)
        assert math.isclose(run["saving_vs_leader_pct"], e["improvement_pct"], rel_tol=1e-6, abs_tol=1e-9)
        assert math.isclose(run["saving_vs_qp_pct"], 100 * (qp - e["l_per_100km"]) / qp, rel_tol=1e-9, abs_tol=1e-12)
        assert run["settings"]["preset"] == name  # each planner with its own preset
        assert run["wall_s"] > 0
    assert obj["runs"]["qp"]["saving_vs_qp_pct"] == 0.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_readable_table_names_the_window_and_every_row():
    out = run_cli("compare", *WINDOW, "--planners", "qp,sqp")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "HWFET (100..105 s, a window of the paper's 12..750 s)" in text
    header = next(line for line in text.splitlines() if "leader" in line and "qp" in line)
    assert header.split() == ["leader", "qp", "sqp"]
    for row in ("L/100km", "fuel (ml)", "saved vs leader (%)", "saved vs qp (%)", "solve p50 (ms)",
                "solve p95 (ms)", "min gap (m)", "ACC violations"):
        assert row in text, row


def test_settings_flags_apply_to_every_planner():
    out = run_cli("compare", *WINDOW, "--planners", "qp,sqp", "--d-max", "90", "--json")
    assert out.returncode == 0, out.stderr
    runs = json.loads(out.stdout)["runs"]
    assert runs["qp"]["settings"]["d_max"] == runs["sqp"]["settings"]["d_max"] == 90.0


@pytest.mark.parametrize(
    "args, words",
    [
        (["--planners", "qp,warp"], ["unknown planner", "warp"]),
        (["--planners", "qp,qp"], ["qp", "twice"]),
        (["--planners", "qp,,sqp"], ["planners"]),
        (["--start", "800", "--end", "900"], []),
        (["--horizon", "0.1"], []),
        (["--vehicle", "bus"], ["bus"]),
        (["--json", "--bogus"], ["--bogus"]),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, words):
    base = ["--cycle", "HWFET", "--road", "steep", "--start", "100", "--end", "105", "--planners", "qp"]
    one_line_error(run_cli("compare", *base, *args), *words)


def test_help_lists_compare():
    out = run_cli("--help")
    assert out.returncode == 0 and "compare" in out.stdout


def test_api_progress_and_planner_objects():
    class Hold:
        """A planner of one's own: keep the current speed."""

        name = "hold"

        def plan(self, p):
            import numpy as np

            n, dt = p["stages"], p["dt"]
            v = np.full(n, p["v0"])
            r = p["k1"] * v * v + p["k2"] * np.cos(p["grade"]) + p["k3"] * np.sin(p["grade"])
            return {"s": p["s0"] + v * dt * np.arange(n), "v": v, "a": np.zeros(n), "u": np.maximum(r, 0),
                    "b": np.maximum(-r, 0), "status": "converged"}

    seen = []
    c = compare("truck", "HWFET", "steep", planners=["qp", Hold()], start=100, end=130,
                progress=lambda done, total, name: seen.append((done, total, name)))
    assert c.planners == ["qp", "hold"] and c.baseline == "qp"
    assert seen and seen[-1][0] == seen[-1][1] == 600
    assert [d for d, _, _ in seen] == sorted(d for d, _, _ in seen)
    assert {n for _, _, n in seen} == {"qp", "hold"}
    assert c.savings("qp")["vs_baseline_pct"] == 0.0
    assert "hold" in c.table()
    d = c.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["runs"]["hold"]["ego"]["planner_failures"] == 0


def test_api_rejects_before_running():
    with pytest.raises(ecotraj.EcoError, match="twice"):
        compare(planners="sqp,sqp")
    with pytest.raises(ecotraj.UnknownNameError):
        compare(planners=["qp", "nope"])
    with pytest.raises(ecotraj.InvalidParameterError):
        compare(planners=[])


def test_plot_runs_labels():
    from ecotraj.plots import plot_runs

    r = ecotraj.simulate("truck", "HWFET", "steep", planner="qp", start=100, end=110)
    fig = plot_runs([r, r], labels=["a", "b"])
    texts = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    assert "a" in texts and "b" in texts
    with pytest.raises(ValueError, match="labels"):
        plot_runs([r], labels=["a", "b"])


def test_simulate_planner_nlp_end_to_end():
    """`--planner nlp` runs the CasADi/IPOPT reference in the Rust closed loop, timed by Rust."""
    pytest.importorskip("casadi")
    out = run_cli("simulate", *WINDOW, "--planner", "nlp", "--json")
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout)
    assert obj["planner"] == "nlp" and obj["settings"]["preset"] == "nlp"
    e = obj["ego"]
    assert e["planner_failures"] == 0 and e["softened_plans"] == 0
    assert 0 < e["solve_ms"]["p50"] <= e["solve_ms"]["p95"] <= e["solve_ms"]["max"]
    assert e["iterations_mean"] > 1  # IPOPT's iterations, reported through the protocol
