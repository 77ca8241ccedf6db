"""ecotraj.Planner (the stateful planner handle) and ecotraj.horizon_problem."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import ecotraj
from ecotraj import _core


@pytest.fixture(scope="module")
def recorded():
    """40 consecutive problems of the sqp closed loop (truck, HWFET, steep road)."""
    from ecotraj.bench import record_problems

    return record_problems("truck", "HWFET", "steep", horizon=5.0, steps=40)


def test_planner_keeps_the_closed_loops_warm_start(recorded):
    # The handle solves the recorded sequence as the closed loop's own planner does: the same
    # objectives as solve_sequence (one Rust planner, warm from step to step).
    loop = _core.solve_sequence("sqp", recorded)
    planner = ecotraj.Planner("sqp", "truck", 5.0)
    got = np.array([planner.plan(p)["objective"] for p in recorded])
    np.testing.assert_allclose(got, loop["objective"], rtol=1e-9)
    # After reset, the first plan equals a fresh planner's.
    planner.reset()
    first = planner.plan(recorded[7])
    fresh = ecotraj.solve_horizon("sqp", recorded[7])
    np.testing.assert_allclose(first["a"], fresh["a"], rtol=0, atol=1e-12)


def test_settings_are_the_preset_with_the_overrides():
    p = ecotraj.Planner("qp", vehicle=ecotraj.Vehicle.sedan(), horizon=3.0, d_max=80.0, w1=0.5)
    s = p.settings
    base = ecotraj.preset_settings("qp")
    assert s["preset"] == "qp" and s["d_max"] == 80.0 and s["w1"] == 0.5
    assert s["w2"] == base["w2"] and s["d_min"] == base["d_min"]
    assert (p.name, p.stages, p.dt) == ("qp", 30, 0.1)
    prob = p.problem(0.0, 10.0, leader=(50.0, 10.0, 0.0))
    assert (prob["d_max"], prob["w1"], prob["stages"]) == (80.0, 0.5, 30)
    assert prob["v_max"] == ecotraj.Vehicle.sedan().v_max


def test_horizon_problem_predicts_the_leader_and_evaluates_the_grade():
    # Leader at 12 m/s braking at 2 m/s^2: v_i = max(12 - 0.2 i, 0), s_i = s_0 + sum_{j<=i} v_j dt.
    prob = ecotraj.horizon_problem(100.0, 15.0, 0.3, leader=(160.0, 12.0, -2.0), grade=lambda s: 1e-4 * (s - 100.0),
                                   horizon=8.0)
    i = np.arange(80)
    v = np.maximum(12.0 - 0.2 * i, 0.0)
    s = 160.0 + np.concatenate([[0.0], np.cumsum(v[1:] * 0.1)])
    np.testing.assert_allclose(prob["leader_v"], v, atol=1e-12)
    np.testing.assert_allclose(prob["leader_s"], s, atol=1e-9)
    # Before any plan the grade is taken at s + v t.
    np.testing.assert_allclose(prob["grade"], 1e-4 * 15.0 * 0.1 * i, atol=1e-15)
    assert (prob["s0"], prob["v0"], prob["a_prev"]) == (100.0, 15.0, 0.3)
    # A Road is a function of s too, evaluated in Rust.
    road = ecotraj.Road.steep()
    by_road = ecotraj.horizon_problem(100.0, 15.0, leader=(160.0, 12.0, -2.0), grade=road, horizon=8.0)
    np.testing.assert_allclose(by_road["grade"], road.grade(100.0 + 15.0 * 0.1 * i), rtol=0, atol=1e-15)
    # The same problem solved: a usable plan starting at the state.
    plan = ecotraj.solve_horizon("sqp", prob)
    assert plan["status"] != "failed" and plan["s"][0] == 100.0


def test_without_a_leader_the_planner_cruises_at_the_set_speed():
    # A virtual leader at the set speed at the band's upper side: from 15 m/s the ego speeds
    # up to 20 m/s and holds it, never beyond.
    planner = ecotraj.Planner("sqp", "truck", 5.0)
    s, v, a = 0.0, 15.0, 0.0
    for _ in range(400):
        prob = planner.problem(s, v, a, set_speed=20.0, grade=0.0)
        d = prob["leader_s"][0] - (s + prob["time_headway"] * v)
        assert math.isclose(d, prob["d_max"]) and prob["v_max"] == 20.0
        plan = planner.plan(prob)
        assert plan["status"] != "failed"
        a = float(plan["a"][0])
        s, v = s + v * 0.1 + 0.5 * a * 0.01, v + a * 0.1
    assert abs(v - 20.0) < 0.1 and v <= 20.0 + 1e-6


def test_bad_input_is_a_typed_error():
    with pytest.raises(ecotraj.UnknownNameError):
        ecotraj.Planner("mpc")
    with pytest.raises(ecotraj.UnknownNameError):
        ecotraj.Planner("sqp", vehicle="bus")
    with pytest.raises(ecotraj.InvalidParameterError, match="horizon"):
        ecotraj.Planner("sqp", horizon=0.1)
    with pytest.raises(ecotraj.UnknownNameError, match="forecast"):
        ecotraj.horizon_problem(0.0, 10.0, leader=(50.0, 10.0, 0.0), forecast="oracle")
    with pytest.raises(ecotraj.InvalidParameterError, match="leader"):
        ecotraj.horizon_problem(0.0, 10.0, leader=(50.0, 10.0))
    with pytest.raises(ecotraj.InvalidParameterError, match="grade"):
        ecotraj.horizon_problem(0.0, 10.0, grade=[0.0, 0.1])
    with pytest.raises(ecotraj.InvalidParameterError, match="grade"):
        ecotraj.horizon_problem(0.0, 10.0, grade=lambda s: float("nan"))
    with pytest.raises(ecotraj.InvalidParameterError, match="leader"):
        ecotraj.horizon_problem(0.0, 10.0, leader=(float("nan"), 10.0, 0.0))
    with pytest.raises(ecotraj.InvalidParameterError):
        ecotraj.Planner().plan({"dt": 0.1})


def test_the_gil_is_released_during_the_solve():
    # Long cold solves (800 stages, a planner set-up each): another Python thread keeps
    # running in the middle of a solve, which it could not with the GIL held (it would only
    # get in between two solves). No threshold on the solve time: the solves repeat until
    # one has been long enough to sample its middle half.
    import threading
    import time

    prob = ecotraj.horizon_problem(0.0, 20.0, leader=(60.0, 20.0, -0.5), grade=0.01, horizon=80.0)
    spans = []

    def solve():
        while len(spans) < 30 and sum(b - a for a, b in spans) < 0.5:
            planner = ecotraj.Planner("sqp", horizon=80.0)
            a = time.perf_counter()
            planner.plan(prob)
            spans.append((a, time.perf_counter()))

    worker = threading.Thread(target=solve)
    samples = []
    worker.start()
    while worker.is_alive():
        samples.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    inside = [x for a, b in spans for x in samples if a + 0.25 * (b - a) < x < b - 0.25 * (b - a)]
    assert inside, f"no other thread ran during any of {len(spans)} solves: {[round(b - a, 4) for a, b in spans]}"


def test_a_sequence_that_once_broke_the_stagewise_factorisation_is_planned():
    """65 warm plans in a row (truck NYCC, preview forecast) whose last correction pass once
    reused a KKT front that no longer matched the active rows; every plan must now be usable
    and reach the KKT tolerance."""
    entries = json.loads((Path(__file__).resolve().parents[1] / "fixtures" / "stage_kkt_stale_front.json").read_text())
    planner = ecotraj.Planner("sqp", vehicle="truck", horizon=5.0)
    for k, p in enumerate(entries["problems"]):
        r = planner.plan(p)
        assert r["status"] in ("converged", "infeasible_softened"), (k, r["status"])
        assert r["kkt_residual"] <= 1e-6, (k, r["kkt_residual"])


def _host_loop(leader_decel: float, seconds: float = 14.0, gap: float = 50.0, leader_v: float = 20.0,
               v_end: float = 0.0):
    """A host loop of its own: a leader `gap` m ahead at `leader_v` that brakes at
    `leader_decel` after 2 s down to `v_end`, the truck at 20 m/s, executing `Planner.command`
    each step. Rows: (distance, a, a_prev, emergency, status)."""
    planner = ecotraj.Planner("sqp", "truck", 5.0)
    dt = planner.dt
    sl, vl, s, v, a_prev = gap, leader_v, 0.0, 20.0, 0.0
    rows = []
    for k in range(int(seconds / dt)):
        al = -leader_decel if k * dt >= 2.0 and vl > v_end else 0.0
        problem = planner.problem(s, v, a_prev, leader=(sl, vl, al))
        cmd = planner.command(problem, grade=0.0)
        a = cmd["a"]
        rows.append((sl - s, a, a_prev, cmd["emergency"], cmd["status"]))
        s, v, a_prev = s + v * dt + 0.5 * a * dt * dt, max(v + a * dt, 0.0), a
        vl_next = max(vl + al * dt, v_end if al < 0.0 else 0.0)
        sl += 0.5 * (vl + vl_next) * dt
        vl = vl_next
    return planner, rows


def test_command_brakes_in_one_emergency_episode_only_when_the_leader_brakes_hard():
    planner, gentle = _host_loop(1.5)
    settings = planner.settings
    dt = planner.dt
    assert not any(r[3] for r in gentle), "a gentle stop needs no emergency braking"
    # Comfort: every executed step within the comfort jerk limit and never below a_min.
    assert all(abs(a - a_prev) <= settings["jerk_max"] * dt + 1e-9 for _, a, a_prev, _, _ in gentle if a <= a_prev)
    assert min(r[1] for r in gentle) >= settings["a_min"] - 1e-9

    _, hard = _host_loop(8.5)
    flags = [r[3] for r in hard]
    assert any(flags), "a stop at 8.5 m/s^2 from 20 m/s is beyond comfort braking"
    # One episode (the mode's hysteresis), braking beyond the comfort floor, at the emergency
    # jerk limit at most, and the truck stops behind the leader.
    assert sum(1 for x, y in zip(flags, flags[1:]) if x != y) <= 2
    assert min(r[1] for r in hard) < settings["a_min"]
    assert all(abs(a - a_prev) <= settings["emergency_jerk_max"] * dt + 1e-9 for _, a, a_prev, e, _ in hard if e)
    assert min(r[0] for r in hard) > 0.0


def test_command_keeps_the_plan_and_validates_its_input():
    planner = ecotraj.Planner("qp", "sedan", 3.0)
    problem = planner.problem(0.0, 10.0, leader=(40.0, 10.0, 0.0))
    cmd = planner.command(problem)
    assert cmd["plan"]["a"][0] == pytest.approx(cmd["a"], abs=planner.settings["jerk_max"] * planner.dt)
    with pytest.raises(ecotraj.EcoError, match="theta"):
        planner.command(problem, grade=math.nan)


def test_a_cut_in_closer_than_d_min_that_pulls_away_is_left_to_comfort_braking():
    # A car cuts in 8 m ahead (d_min is 10 m) at 28 m/s, the truck at 20 m/s: the distance only
    # grows, so braking beyond the comfort floor would buy nothing.
    planner, rows = _host_loop(0.0, seconds=8.0, gap=8.0, leader_v=28.0)
    assert not any(r[3] for r in rows)
    assert min(r[1] for r in rows) >= planner.settings["a_min"] - 1e-9


def test_braking_below_the_comfort_floor_is_released_at_the_emergency_jerk_limit():
    # The leader brakes at 8.5 m/s^2 from 20 to 8 m/s and drives on: once the emergency mode
    # ends, the truck is back at the comfort floor within a few steps (at the comfort jerk
    # limit the release from about -5 m/s^2 would take 2 s more of hard braking).
    planner, rows = _host_loop(8.5, seconds=10.0, gap=40.0, v_end=8.0)
    s, dt = planner.settings, planner.dt
    flags = [r[3] for r in rows]
    last = max(i for i, e in enumerate(flags) if e)
    a_last = rows[last][1]
    assert a_last < s["a_min"] - 1.0, "the episode braked well beyond the comfort floor"
    steps = math.ceil((s["a_min"] - a_last) / (s["emergency_jerk_max"] * dt)) + 1
    assert rows[last + steps][1] >= s["a_min"] - 1e-9


def _ramp_stop_distance(v: float, a: float, a_min: float, jerk: float, h: float = 1e-4) -> float:
    """Stopping distance by integration: the acceleration ramps to a_min at `jerk`, then holds."""
    x = 0.0
    while v > 0.0:
        a = max(a - jerk * h, a_min)
        v_next = max(v + a * h, 0.0)
        x += 0.5 * (v + v_next) * h
        v = v_next
    return x


@pytest.mark.parametrize("v, a", [(15.0, 0.0), (8.0, 1.0), (12.0, -2.0), (0.5, 0.0)])
def test_the_comfort_stopping_distance_is_the_jerk_limited_ramp_to_a_min(v, a):
    planner = ecotraj.Planner("sqp", "truck", 5.0)
    s = planner.settings
    expected = _ramp_stop_distance(v, a, s["a_min"], s["jerk_max"])
    assert planner.comfort_stopping_distance(v, a) == pytest.approx(expected, rel=1e-3, abs=1e-3)
    with pytest.raises(ecotraj.EcoError, match="v"):
        planner.comfort_stopping_distance(math.nan, 0.0)


def _stop_at_a_line(line: float, v0: float = 15.0, seconds: float = 20.0):
    """The host loop of a stop line (a red light) `line` m ahead of a truck at v0: a stopped
    virtual leader d_min beyond it, as the SUMO coupling places it. Returns the planner, the
    distance left to the line at standstill and whether a step braked in an emergency."""
    planner = ecotraj.Planner("sqp", "truck", 5.0)
    d_min, dt = planner.settings["d_min"], planner.dt
    s, v, a_prev, emergency = 0.0, v0, 0.0, False
    for _ in range(int(seconds / dt)):
        cmd = planner.command(planner.problem(s, v, a_prev, leader=(line + d_min, 0.0, 0.0)), grade=0.0)
        emergency |= cmd["emergency"]
        a = cmd["a"]
        s, v, a_prev = s + v * dt + 0.5 * a * dt * dt, max(v + a * dt, 0.0), a
    return planner, line - s, emergency


def test_a_stop_line_beyond_the_comfort_stopping_distance_is_kept_without_emergency_braking():
    planner = ecotraj.Planner("sqp", "truck", 5.0)
    d = planner.comfort_stopping_distance(15.0, 0.0)
    _, left, emergency = _stop_at_a_line(1.05 * d)
    assert not emergency
    assert -0.05 <= left
    # Well inside it, comfort braking cannot stop at the line: the emergency mode must act.
    _, left, emergency = _stop_at_a_line(0.7 * d)
    assert emergency
