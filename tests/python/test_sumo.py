"""SUMO co-simulation (ecotraj.sumo, ``ecotraj sumo``) on a small scenario of 60 s simulated
time, with libsumo: a two-lane hilly road, a leader whose speed SUMO's Krauss model varies,
and the ego departing behind it."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import ecotraj
from ecotraj.sumo import coupling, scenarios

END_S = 60.0


def _write_small(folder: str, *, end: float = END_S, ego: str = "ego") -> str:
    xs = [0.0, 300.0, 600.0, 900.0, 1200.0, 1500.0, 1800.0]
    zs = [0.0, 9.0, 3.0, -6.0, 2.0, 8.0, 0.0]
    scenarios._xml(os.path.join(folder, "net.nod.xml"), "nodes",
                   [f'<node id="n{i}" x="{x}" y="0" z="{z}" type="priority"/>' for i, (x, z) in enumerate(zip(xs, zs))])
    scenarios._xml(os.path.join(folder, "net.edg.xml"), "edges",
                   [f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="2" speed="25"/>' for i in range(len(xs) - 1)])
    edges = " ".join(f"e{i}" for i in range(len(xs) - 1))
    routes = scenarios._ego_types() + [
        '<vType id="slow" vClass="passenger" maxSpeed="16" sigma="0.9" accel="1.5"/>',
        f'<route id="main" edges="{edges}"/>',
        '<vehicle id="lead" type="slow" route="main" depart="0" departLane="0" departSpeed="10"/>',
        f'<vehicle id="{ego}" type="ego" route="main" depart="4" departLane="0" departSpeed="10"/>',
    ]
    scenarios._xml(os.path.join(folder, "routes.rou.xml"), "routes", routes)
    scenarios.netconvert(folder, [])
    cfg = os.path.join(folder, "small.sumocfg")
    with open(cfg, "w", encoding="utf-8") as f:
        f.write('<configuration><input><net-file value="net.net.xml"/><route-files value="routes.rou.xml"/></input>'
                f'<time><begin value="0"/><end value="{end:g}"/></time></configuration>\n')
    return cfg


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return _write_small(str(tmp_path_factory.mktemp("sumo")))


@pytest.fixture(scope="module")
def runs(small, tmp_path_factory):
    fcd = str(tmp_path_factory.mktemp("fcd") / "fcd.xml")
    krauss = ecotraj.sumo.run(sumocfg=small, driver="krauss", end=END_S)
    sqp = ecotraj.sumo.run(sumocfg=small, driver="sqp", end=END_S, fcd_output=fcd)
    return krauss, sqp, fcd


def test_sqp_drives_without_collision_and_saves_fuel_over_krauss(runs):
    krauss, sqp, _ = runs
    assert sqp.summary["sumo_interface"] == "libsumo"
    for r in (krauss, sqp):
        assert r.summary["ego"]["collisions"] == 0
        assert r.summary["sim_s"] <= END_S
        assert r.leaders == ["lead"]
    e_k, e_s = krauss.summary["ego"], sqp.summary["ego"]
    assert e_s["min_gap_m"] > 10.0 - 1e-6
    # Per distance driven, under ecotraj's model and under SUMO's HBEFA4 class.
    assert e_s["l_per_100km"] < e_k["l_per_100km"]
    assert e_s["l_per_100km_sumo"] < e_k["l_per_100km_sumo"]
    # The trace's fuel is the model's integral over the steps.
    t = sqp.trajectory
    assert math.isclose(e_s["fuel_ml"], float(np.sum(t["fuel_rate"])) * 0.1, rel_tol=1e-9)


def test_the_record_is_sumos_own_state(runs):
    # SUMO's FCD output of the same run, read independently: the ego's speed at every step is
    # what the run recorded, and so is every advance along a lane (the FCD's lane position).
    _, sqp, fcd = runs
    t = sqp.trajectory
    fcd_state = {}
    for step in ET.parse(fcd).getroot().iter("timestep"):
        for veh in step.iter("vehicle"):
            if veh.get("id") == "ego":
                fcd_state[round(float(step.get("time")), 3)] = (veh.get("lane"), float(veh.get("pos")), float(veh.get("speed")))
    rows = [fcd_state[round(x, 3)] for x in t["time"]]
    np.testing.assert_allclose([r[2] for r in rows], t["v"], atol=1e-6)
    same_lane = np.array([a[0] == b[0] for a, b in zip(rows, rows[1:])])
    assert same_lane.sum() > 0.9 * len(rows)
    advance = np.diff([r[1] for r in rows])
    np.testing.assert_allclose(advance[same_lane], np.diff(t["s"])[same_lane], atol=1e-6)
    # Ballistic integration, as ecotraj's own loop: s' = s + (v + v') dt / 2.
    np.testing.assert_allclose(np.diff(t["s"]), 0.05 * (t["v"][:-1] + t["v"][1:]), atol=1e-6)
    # The gap band sees SUMO's bumper-to-bumper gap: never below d_min here.
    assert np.all(t["gap"][t["leader_id"] == "lead"] >= 10.0 - 1e-6)


def test_compare_json_layout(small):
    c = ecotraj.sumo.compare(sumocfg=small, drivers="idm,qp", end=20.0)
    d = json.loads(c.to_json())
    assert d["planners"] == ["idm", "qp"]
    for name in ("idm", "qp"):
        ego = d["runs"][name]["ego"]
        for key in ("fuel_ml", "l_per_100km", "travel_time_s", "min_gap_m", "collisions", "fuel_sumo_ml",
                    "followers_travel_time_s", "emergency_steps"):
            assert key in ego
        assert d["runs"][name]["real_time_factor"] > 0
    assert "krauss" not in c.table() and "qp" in c.table()


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ecotraj", "sumo", *args], capture_output=True, text=True, check=False)


def _run(capfd, *args: str) -> subprocess.CompletedProcess:
    """``ecotraj sumo ARGS`` in this process (libsumo's own output included: fd-level capture)."""
    from ecotraj.cli import main

    capfd.readouterr()
    code = main(["sumo", *args])
    out, err = capfd.readouterr()
    return subprocess.CompletedProcess(args, code, out, err)


def _one_line_error(done: subprocess.CompletedProcess, *words: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_cli_lists_the_bundled_scenarios():
    done = _cli("--list")
    assert done.returncode == 0
    assert "highway-hills" in done.stdout and "arterial-lights" in done.stdout


def test_bad_input_is_one_line_and_exit_2(small, tmp_path, capfd):
    # The console script once; the other cases in this process (faster, same main()).
    _one_line_error(_cli("--sumocfg", str(tmp_path / "none.sumocfg")), "no such file")
    broken = tmp_path / "broken.sumocfg"
    broken.write_text("<configuration><input>")
    _one_line_error(_run(capfd, "--sumocfg", str(broken)), "not valid XML")
    missing_net = tmp_path / "nonet.sumocfg"
    missing_net.write_text('<configuration><input><net-file value="absent.net.xml"/></input></configuration>')
    _one_line_error(_run(capfd, "--sumocfg", str(missing_net)), "SUMO refused", "absent.net.xml")
    _one_line_error(_run(capfd, "--sumocfg", small, "--ego", "nobody", "--end", "10"), "unknown ego `nobody`")
    _one_line_error(_run(capfd, "--scenario", "moon"), "unknown scenario `moon`")
    _one_line_error(_run(capfd, "--sumocfg", small, "--driver", "pid"), "unknown driver `pid`")


def test_bad_input_in_python_is_typed(small, tmp_path):
    with pytest.raises(ecotraj.InvalidParameterError):
        ecotraj.sumo.run(sumocfg=str(tmp_path / "none.sumocfg"))
    with pytest.raises(ecotraj.sumo.SumoError, match="unknown ego"):
        ecotraj.sumo.run(sumocfg=small, ego="nobody", end=10.0)
    # The coupling senses the leader's state only: a preset that plans on the leader's
    # future (v2v's preview) is refused, not run without it.
    with pytest.raises(ecotraj.InvalidParameterError, match="preview"):
        ecotraj.sumo.run(sumocfg=small, driver="sqp", preset="v2v", end=10.0)


def test_a_run_that_sumo_ends_early_keeps_what_it_recorded(tmp_path, capfd):
    # SUMO's own end time (20 s) stops the run while the ego is on its way: the error names
    # it, and the record up to there is kept and written.
    cfg = _write_small(str(tmp_path), end=20.0)
    with pytest.raises(ecotraj.sumo.SumoError, match="end time") as e:
        ecotraj.sumo.run(sumocfg=cfg, driver="qp")
    assert e.value.result is not None and e.value.result.steps > 100
    out = tmp_path / "partial.csv"
    done = _run(capfd, "--sumocfg", cfg, "--driver", "qp", "--csv", str(out))
    _one_line_error(done)
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][:3] == ["time", "s", "v"] and len(rows) > 100


def test_without_a_leader_the_ego_cruises_at_the_speed_limit(tmp_path):
    cfg = _write_small(str(tmp_path), ego="solo")
    # Only the ego: the leader `lead` is dropped from the routes.
    routes = tmp_path / "routes.rou.xml"
    routes.write_text("\n".join(line for line in routes.read_text().splitlines() if 'id="lead"' not in line))
    r = ecotraj.sumo.run(sumocfg=cfg, ego="solo", driver="sqp", end=50.0)
    t = r.trajectory
    assert r.leaders == [] and r.summary["ego"]["collisions"] == 0
    # The lane allows 25 m/s: the ego gets there and never beyond.
    assert t["v"].max() <= 25.0 + 1e-6
    assert t["v"][-50:].min() > 24.0


def test_the_ego_added_on_a_route(small, capfd):
    # --route adds the ego (here `guest`) to the user's scenario on the given edges.
    done = _run(capfd, "--sumocfg", small, "--ego", "guest", "--route", "e1,e2,e3", "--depart", "2", "--driver", "qp",
                "--end", "40", "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["ego_id"] == "guest" and out["ended"] in ("arrived", "end")
    _one_line_error(_run(capfd, "--sumocfg", small, "--ego", "guest", "--route", "e1,nowhere", "--end", "10"), "guest")


def test_sumo_missing_names_the_extra(tmp_path):
    # Without the sumo packages on the path the command fails with the extra's name.
    # A None entry in sys.modules makes the import fail as an absent package would.
    code = ("import sys\n"
            "for name in ('sumo', 'libsumo', 'traci', 'sumolib'): sys.modules[name] = None\n"
            "from ecotraj.cli import main; sys.exit(main(sys.argv[1:]))\n")
    done = subprocess.run([sys.executable, "-c", code, "sumo", "--scenario", "highway-hills"], capture_output=True,
                          text=True, check=False)
    _one_line_error(done, "ecotraj[sumo]")
