"""One SUMO run with the ego driven by SUMO's own model (``krauss``, ``idm``) or by an ecotraj
planner (``qp``, ``sqp``) at every SUMO step.

What the coupling assumes (README, "SUMO co-simulation"):

- Sensing: the leader is SUMO's leader of the ego on its lane (``vehicle.getLeader``, up to
  ``LOOKAHEAD_M``), known exactly: its speed and acceleration feed the constant-acceleration
  forecast. The band's gap SL - S is the bumper-to-bumper distance: SUMO's leader distance
  plus the ego's minGap. Positions are along the ego's route: the lane position where the
  ego departed plus its odometer (``vehicle.getDistance``).
- Lights: a red light ahead, or a yellow one the ego can still stop for under comfort braking
  as it is executed (``Planner.comfort_stopping_distance``: the jerk-limited ramp to a_min),
  is a stopped virtual leader d_min beyond the stop line, so that the ego stops at the line
  (``vehicle.getNextTLS``). A yellow too close to stop for is driven through, and so is the red
  that follows at that light.
- No leader and no light: the planner cruises at the lane's speed limit (at most the
  vehicle's v_max) behind a virtual leader at that speed, at the band's upper side
  (``eco_core::handle::Leader::None``). With a leader, each stage's forecast is the nearer of
  the leader's and the virtual one's: a leader far ahead and faster than the limit does not
  pull the ego beyond it. The speed limit is the problem's v_max.
- The grade ahead comes from the network's lane shapes with z along the ego's route
  (:mod:`ecotraj.sumo.route`), evaluated along the last plan shifted one stage.
- Execution: the planner handle's supervised command (``Planner.command``, the same code as
  ``simulate``): the plan's first acceleration under the jerk limit, the comfort range and the
  vehicle's physical limits, with the emergency-braking mode and its hysteresis (a step whose
  comfort plan cannot keep d_min is planned again with the physical brake limit) and the
  shifted last plan where no plan is usable. It is commanded as the next step's speed
  (``vehicle.setSpeed``) with every SUMO speed check off (``setSpeedMode(0)``); SUMO
  integrates positions ballistically, as ecotraj does. Lane changes stay with SUMO.
- SUMO's collision detection stays on (collisions are counted, vehicles are not removed),
  and so is its emergency-braking report.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ecotraj import _core
from ecotraj._core import EcoError, InvalidParameterError, UnknownNameError

#: The drivers of the ego: SUMO's car-following models and ecotraj's planners.
SUMO_DRIVERS = ("krauss", "idm")
PLANNER_DRIVERS = ("qp", "sqp")
DRIVERS = SUMO_DRIVERS + PLANNER_DRIVERS
#: How far ahead SUMO is asked for the ego's leader (m).
LOOKAHEAD_M = 300.0
#: SUMO step (s): ecotraj plans at every step.
STEP_S = 0.1
#: Vehicles departing up to this long after the ego, where it departed, count as its
#: followers: the traffic an eco ego may hold up (s).
FOLLOWER_WINDOW_S = 60.0
#: How long the run waits for the ego to depart (s of simulated time past its load).
EGO_WAIT_S = 3600.0
#: The IDM vehicle type added for the ``idm`` driver in a user's scenario.
IDM_TYPE = "ecotraj_idm"

TRAJECTORY_KEYS = ("time", "s", "v", "a", "u", "b", "fuel_rate", "gap", "headway_term", "leader_s", "leader_v",
                   "grade", "elevation", "solve_ms", "status", "iterations", "qp_solves", "kkt_residual",
                   "emergency", "clamped")
#: Columns of the CSV (trajectory keys, and the SUMO-only ones), with units.
CSV_COLUMNS = TRAJECTORY_KEYS + ("fuel_rate_sumo", "leader_id", "light_ahead")


class SumoError(EcoError):
    """SUMO refused the scenario or lost the ego. ``result`` holds what the run recorded
    before it stopped (a :class:`SumoRun`), or None."""

    result: Optional["SumoRun"] = None


@dataclass
class SumoRun:
    """One SUMO run: ``summary`` (the metrics of ``simulate``'s ``ego`` block and SUMO's own,
    JSON-ready), ``trajectory`` (numpy arrays, one value per step: the state before each step),
    and ``leaders`` (the SUMO ids of every vehicle that led the ego, in order)."""

    summary: dict
    trajectory: dict
    leaders: list = field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.trajectory["time"])

    def to_json(self, indent: Optional[int] = None) -> str:
        from ecotraj.simulation import _json_safe

        return json.dumps(_json_safe({**self.summary, "leaders": self.leaders}), indent=indent, allow_nan=False)

    def to_csv(self, path: Any) -> None:
        import csv

        with open(os.fspath(path), "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(CSV_COLUMNS)
            for row in zip(*(self.trajectory[c] for c in CSV_COLUMNS)):
                w.writerow([x if isinstance(x, str) else repr(float(x)) if isinstance(x, (float, np.floating)) else x
                            for x in row])


def _sumo_error(message: str, result: Optional[SumoRun] = None) -> SumoError:
    e = SumoError(message)
    e.result = result
    return e


def _check_config(sumocfg: str) -> None:
    """A sumocfg that exists and is XML; SUMO itself checks the rest."""
    import xml.etree.ElementTree as ET

    if not os.path.isfile(sumocfg):
        raise InvalidParameterError(f"invalid parameter `sumocfg`: no such file {sumocfg}")
    try:
        ET.parse(sumocfg)
    except ET.ParseError as e:
        raise InvalidParameterError(f"invalid parameter `sumocfg`: {sumocfg} is not valid XML ({e})") from None


def _config_value(sumocfg: str, key: str) -> Optional[str]:
    """The value of a sumocfg's option ``key`` (e.g. ``end``), if it sets one."""
    import xml.etree.ElementTree as ET

    for el in ET.parse(sumocfg).getroot().iter(key):
        return el.get("value")
    return None


def _config_files(sumocfg: str, key: str) -> list:
    """The files of a sumocfg's option ``key`` (e.g. ``additional-files``), as absolute paths."""
    import xml.etree.ElementTree as ET

    root = ET.parse(sumocfg).getroot()
    base = os.path.dirname(os.path.abspath(sumocfg))
    for el in root.iter(key):
        value = el.get("value", "")
        return [os.path.join(base, p.strip()) for p in value.split(",") if p.strip()]
    return []


def _start(traci: Any, cmd: list, folder: str) -> Optional[str]:
    """Starts SUMO; None, or why it refused (its first error line). SUMO's own messages on
    stderr are caught in a file meanwhile, so that a refusal is one line of ours."""
    import sys

    log = os.path.join(folder, "sumo-start.log")
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(log, "w", encoding="utf-8") as f:
            os.dup2(f.fileno(), 2)
            try:
                traci.start(cmd)
                return None
            except Exception as e:  # noqa: BLE001 (libsumo raises its own TraCIException)
                fallback = " ".join(str(e).split()) or type(e).__name__
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    with open(log, encoding="utf-8", errors="replace") as f:
        errors = [" ".join(line.split()) for line in f if line.startswith("Error")]
    return errors[0].removeprefix("Error: ") if errors else fallback


def run(
    sumocfg: str,
    *,
    ego: str = "ego",
    driver: str = "sqp",
    vehicle: Any = "truck",
    horizon: float = 5.0,
    preset: Optional[str] = None,
    end: Optional[float] = None,
    seed: int = 42,
    idm_type: Optional[str] = None,
    fcd_output: Optional[str] = None,
    emission_class: Optional[str] = None,
    add_ego: Optional[tuple] = None,
) -> SumoRun:
    """Runs ``sumocfg`` with the vehicle ``ego`` driven by ``driver`` until the ego arrives
    (or ``end``, s of simulated time), then until its followers arrive; see the module doc.

    ``idm_type``: the IDM vehicle type of the ``idm`` driver (None: the scenario's ``ego_idm``);
    ``add_ego``: (route edges, depart s) to add the ego to the scenario rather than take a
    vehicle of its route files; ``fcd_output``: SUMO's own trace of every vehicle into that file.

    Raises:
        InvalidParameterError, UnknownNameError: a bad driver, sumocfg or ego id.
        SumoError: SUMO refused the scenario, or the ego left the network before it arrived
            (``.result`` keeps what was recorded).
        MissingExtraError: SUMO is not installed (the ``sumo`` extra).
    """
    from ecotraj.simulation import load_vehicle
    from ecotraj.scoring.sumo import CLASSES
    from ecotraj.sumo.route import RouteProfile
    from ecotraj.sumo.runtime import binary, connection

    if driver not in DRIVERS:
        err = UnknownNameError(f"unknown driver `{driver}` (known: {', '.join(DRIVERS)})")
        err.kind, err.name, err.known = "driver", driver, ", ".join(DRIVERS)
        raise err
    _check_config(sumocfg)
    veh = load_vehicle(vehicle)
    if end is not None and not (math.isfinite(end) and end > 0):
        raise InvalidParameterError(f"invalid parameter `end`: must be a positive number of seconds, got {end}")
    sumo_class, density = CLASSES.get(veh.name.lower(), (emission_class, None))
    sumo_class = emission_class or sumo_class
    density = density or 0.85
    planner = None
    settings_preset = preset or _core.default_preset(driver if driver in PLANNER_DRIVERS else "sqp")
    judge = _core.preset_settings(settings_preset)
    forecast = _core.forecast_label(judge["forecast"])
    if driver in PLANNER_DRIVERS and forecast != "constant-acceleration":
        # The coupling forecasts SUMO's leader from its sensed state; a preset that relies on
        # another forecast (v2v's preview of the leader's future) would run without it.
        raise InvalidParameterError(f"invalid parameter `preset`: {settings_preset!r} forecasts the leader with "
                                    f"{forecast}; the SUMO coupling knows the leader's current state only "
                                    "(constant-acceleration forecast)")
    if driver in PLANNER_DRIVERS:
        planner = _core.Planner(driver, veh, horizon, preset, dt=STEP_S)
    traci, via = connection()
    tmp = tempfile.TemporaryDirectory(prefix="ecotraj-sumo-")
    cmd = [binary("sumo"), "-c", os.path.abspath(sumocfg), "--step-length", str(STEP_S), "--step-method.ballistic", "true",
           "--seed", str(int(seed)), "--collision.action", "warn", "--collision.check-junctions", "true",
           "--time-to-teleport", "-1", "--no-step-log", "true", "--no-warnings", "true",
           "--duration-log.disable", "true"]
    if fcd_output:
        cmd += ["--fcd-output", os.fspath(fcd_output), "--fcd-output.distance", "true", "--precision", "8"]
    if end is not None:
        cmd += ["--end", repr(float(end))]
    start_error = _start(traci, cmd, tmp.name)
    if start_error is not None:
        tmp.cleanup()
        raise _sumo_error(f"SUMO refused {sumocfg}: {start_error}")
    try:
        if add_ego is not None:
            edges, depart = add_ego
            try:
                traci.route.add(f"{ego}_route", list(edges))
                traci.vehicle.add(ego, f"{ego}_route", depart=repr(float(depart)), departSpeed="max")
            except Exception as e:  # noqa: BLE001 (libsumo's TraCIException)
                raise _sumo_error(f"cannot add the ego `{ego}` on route {' '.join(edges)}: "
                                  f"{' '.join(str(e).split())}") from None
        return _loop(traci, via, sumocfg, ego, driver, veh, planner, judge, settings_preset, end, sumo_class, density,
                     idm_type, tmp.name, RouteProfile)
    finally:
        try:
            traci.close()
        except Exception:  # noqa: BLE001 (already closed by SUMO's own end)
            pass
        tmp.cleanup()


def _loop(traci: Any, via: str, sumocfg: str, ego: str, driver: str, veh: Any, planner: Any, judge: dict,
          settings_preset: str, end: Optional[float], sumo_class: Optional[str], density: float,
          idm_type: Optional[str], tmp: str, RouteProfile: Any) -> SumoRun:
    V, S = traci.vehicle, traci.simulation
    dt = S.getDeltaT()
    # Wait for the ego to depart.
    departed_at: dict = {}
    waited = 0.0
    while ego not in departed_at:
        if S.getMinExpectedNumber() <= 0 or waited > EGO_WAIT_S or (end is not None and S.getTime() >= end):
            raise _sumo_error(f"unknown ego `{ego}`: no vehicle of that id departed in {sumocfg} "
                              f"(by {S.getTime():g} s of simulated time)")
        traci.simulationStep()
        waited += dt
        now = S.getTime()
        for vid in S.getDepartedIDList():
            departed_at[vid] = now
    nets = _config_files(sumocfg, "net-file")
    if not nets:
        raise _sumo_error(f"{sumocfg} names no net-file")
    profile = RouteProfile.of_vehicle(traci, ego, nets[0])
    ego_depart = departed_at[ego]
    first_edge = V.getRoute(ego)[0]
    followers: set = set()
    arrived_at: dict = {}

    def track(now: float) -> None:
        for vid in S.getDepartedIDList():
            departed_at[vid] = now
            if now <= ego_depart + FOLLOWER_WINDOW_S and V.getRoute(vid)[0] == first_edge:
                followers.add(vid)
        for vid in S.getArrivedIDList():
            arrived_at[vid] = now

    pos0 = V.getLanePosition(ego) - V.getDistance(ego)
    min_gap = V.getMinGap(ego)
    if driver == "idm":
        if idm_type is None:
            if "ego_idm" in traci.vehicletype.getIDList():
                idm_type = "ego_idm"
            else:
                raise _sumo_error(f"driver `idm`: the scenario has no IDM vehicle type for the ego; pass idm_type "
                                  f"(a vType with carFollowModel=\"IDM\" in {sumocfg})")
        V.setType(ego, idm_type)
    if sumo_class:
        V.setEmissionClass(ego, sumo_class)
    if planner is not None:
        V.setSpeedMode(ego, 0)
    v_max = veh.v_max
    a_min = judge["a_min"]
    th = judge["time_headway"]
    d_min = judge["d_min"]
    # Whether a yellow light can still be stopped for: under the planner's comfort braking as
    # it is executed (jerk-limited), for SUMO's own drivers at a_min at once.
    stopping_distance = planner.comfort_stopping_distance if planner is not None else (
        lambda v, a: v * v / (2.0 * -a_min))
    going_through: Optional[tuple] = None

    rec: dict = {k: [] for k in CSV_COLUMNS}
    leaders: list = []
    collisions, emergency_reports, others_emergency = 0, 0, 0
    colliding_before = False
    fuel_sumo_mg = 0.0
    a_prev = 0.0
    lost: Optional[str] = None
    reached_end = False
    end_value = _config_value(sumocfg, "end")
    config_end = float(end_value) if end_value not in (None, "", "-1") else None
    started = time.perf_counter()
    started_cpu = time.process_time()
    planner_s = 0.0
    t0 = S.getTime()
    while True:
        now = S.getTime()
        if ego not in V.getIDList():
            break
        if end is not None and now >= end - 1e-9:
            reached_end = True
            break
        if config_end is not None and now >= config_end - 1e-9:
            lost = f"SUMO's end time ({config_end:g} s) came before ego `{ego}` arrived"
            break
        s = pos0 + V.getDistance(ego)
        v = V.getSpeed(ego)
        theta = profile.grade(s)
        allowed = min(V.getAllowedSpeed(ego), v_max)
        # What the ego senses: its leader, the next light.
        lead = V.getLeader(ego, LOOKAHEAD_M)
        leader_id = ""
        leader = None
        if lead is not None and lead[0] != "":
            leader_id = lead[0]
            leader = (s + lead[1] + min_gap, V.getSpeed(leader_id), V.getAcceleration(leader_id))
            if not leaders or leaders[-1] != leader_id:
                leaders.append(leader_id)
        light = ""
        tls = V.getNextTLS(ego)
        if tls:
            tls_id, link, dist, state = tls[0]
            if going_through != (tls_id, link):
                going_through = None
            stoppable = stopping_distance(v, a_prev) <= dist
            if state in "yY" and not stoppable:
                # Too close to stop for the yellow under comfort braking: go, and keep to it
                # through the red that follows rather than brake in an emergency at the line.
                going_through = (tls_id, link)
            if state in "rRuUyY" and (stoppable or going_through is None):
                light = state
                # A stopped virtual leader d_min beyond the stop line: the ego stops at the line.
                if leader is None or s + dist + d_min < leader[0]:
                    leader = (s + dist + d_min, 0.0, 0.0)
        solve_ms, status, iterations, qp_solves, kkt, emergency, clamped = 0.0, "converged", 1, 0, math.nan, False, False
        r = veh.resistance(v, theta)
        if planner is not None:
            t_plan = time.perf_counter()
            # The forecast: the leader's (a light's), or the virtual leader that cruises at the
            # speed limit where that one is nearer (a leader far ahead and faster does not pull).
            cruise = planner.problem(s, v, a_prev, set_speed=allowed)
            if leader is not None:
                real = planner.problem(s, v, a_prev, leader=leader)
                nearer = real["leader_s"] <= cruise["leader_s"]
                problem = planner.problem(s, v, a_prev, leader_s=np.where(nearer, real["leader_s"], cruise["leader_s"]),
                                          leader_v=np.where(nearer, real["leader_v"], cruise["leader_v"]),
                                          grade=profile.road)
            else:
                problem = planner.problem(s, v, a_prev, set_speed=allowed, grade=profile.road)
            problem["v_max"] = allowed
            # The closed loop's supervision: emergency mode with hysteresis, fallback,
            # execution limits (in Rust, the same as `simulate`).
            cmd = planner.command(problem, grade=theta)
            a = float(cmd["a"])
            emergency, clamped = bool(cmd["emergency"]), bool(cmd["clamped"])
            status, iterations, qp_solves, kkt = cmd["status"], cmd["iterations"], cmd["qp_solves"], cmd["kkt_residual"]
            v_next = max(v + a * dt, 0.0)
            V.setSpeed(ego, v_next)
            solve_ms = (time.perf_counter() - t_plan) * 1e3
            planner_s += solve_ms / 1e3
        rate_sumo = V.getFuelConsumption(ego) / 1000.0 / density  # mg/s -> ml/s
        fuel_sumo_mg += V.getFuelConsumption(ego) * dt
        sl, vl = (leader[0], leader[1]) if leader is not None else (math.nan, math.nan)
        # SUMO's clock has moved on to the next step; the state is that of the step before
        # (the time SUMO's own outputs give it).
        rec["time"].append(now - dt)
        rec["s"].append(s)
        rec["v"].append(v)
        rec["leader_s"].append(sl)
        rec["leader_v"].append(vl)
        rec["gap"].append(sl - s)
        rec["headway_term"].append(sl - s - th * v)
        rec["grade"].append(theta)
        rec["elevation"].append(profile.elevation(s))
        rec["solve_ms"].append(solve_ms)
        rec["status"].append(status)
        rec["iterations"].append(int(iterations))
        rec["qp_solves"].append(int(qp_solves))
        rec["kkt_residual"].append(kkt)
        rec["emergency"].append(emergency)
        rec["clamped"].append(clamped)
        rec["fuel_rate_sumo"].append(rate_sumo)
        rec["leader_id"].append(leader_id)
        rec["light_ahead"].append(light)

        traci.simulationStep()
        now2 = S.getTime()
        track(now2)
        colliding = ego in S.getCollidingVehiclesIDList()
        if colliding and not colliding_before:
            collisions += 1
        colliding_before = colliding
        stopping = S.getEmergencyStoppingVehiclesIDList()
        emergency_reports += int(ego in stopping)
        others_emergency += sum(1 for x in stopping if x != ego)
        # The executed acceleration: from SUMO's speed after the step.
        if ego in V.getIDList():
            a_exec = (V.getSpeed(ego) - v) / dt
        else:
            arrived = ego in S.getArrivedIDList()
            a_exec = rec["a"][-1] if rec["a"] else 0.0
            if not arrived:
                lost = f"ego `{ego}` left the network at {now2:g} s before reaching the end of its route"
        u = max(0.0, a_exec + r)
        rec["a"].append(a_exec)
        rec["u"].append(u)
        rec["b"].append(max(0.0, -(a_exec + r)))
        rec["fuel_rate"].append(veh.fuel_rate(v, u))
        a_prev = a_exec
        if lost:
            break
    wall = time.perf_counter() - started
    cpu = time.process_time() - started_cpu
    sim_s = S.getTime() - t0
    s_end = pos0 + V.getDistance(ego) if ego in V.getIDList() else rec["s"][-1] + rec["v"][-1] * dt
    # Run on until the followers arrive (SUMO's traffic only: the ego has left).
    horizon_end = S.getTime() + 1800.0
    while lost is None:
        pending = [f for f in followers if f not in arrived_at]
        if S.getMinExpectedNumber() <= 0 or S.getTime() >= horizon_end or (end is not None and S.getTime() >= end):
            break
        if config_end is not None and S.getTime() >= config_end - 1e-9:
            break
        if not pending and S.getTime() >= ego_depart + FOLLOWER_WINDOW_S:
            break
        traci.simulationStep()
        track(S.getTime())
    trips = [arrived_at[f] - departed_at[f] for f in followers if f in arrived_at]
    result = _result(rec, leaders, dt, s_end, settings_preset, judge, driver, veh, sumocfg, ego, via, collisions,
                     emergency_reports, others_emergency, fuel_sumo_mg / 1000.0 / density, sumo_class, trips,
                     len(followers), wall, cpu, planner_s, sim_s, lost or ("end" if reached_end else "arrived"))
    if lost:
        raise _sumo_error(lost + " (what it recorded is kept)", result)
    return result


def _result(rec: dict, leaders: list, dt: float, s_end: float, preset: str, judge: dict, driver: str, veh: Any,
            sumocfg: str, ego: str, via: str, collisions: int, emergency_reports: int, others_emergency: int,
            fuel_sumo_ml: float, sumo_class: Optional[str], trips: list, followers: int, wall: float,
            cpu: float, planner_s: float, sim_s: float, ended: str) -> SumoRun:
    steps = len(rec["time"])
    if steps < 2:
        raise _sumo_error(f"ego `{ego}` left the network after {steps} step(s): nothing to report")
    traj: dict = {}
    for k in CSV_COLUMNS:
        if k in ("status", "leader_id", "light_ahead"):
            traj[k] = np.asarray(rec[k], dtype=str)
        elif k in ("emergency", "clamped"):
            traj[k] = np.asarray(rec[k], dtype=bool)
        elif k in ("iterations", "qp_solves"):
            traj[k] = np.asarray(rec[k], dtype=np.int64)
        else:
            traj[k] = np.asarray(rec[k], dtype=float)
    # The band's metrics are judged where the ego had a leader (real or a light); steps without
    # one count as inside the band.
    has_leader = np.isfinite(traj["gap"])
    mid = 0.5 * (judge["d_min"] + judge["d_max"])
    record = {k: traj[k].tolist() for k in TRAJECTORY_KEYS if k not in ("status",)}
    for k in ("gap", "leader_s", "leader_v"):
        record[k] = np.where(has_leader, traj[k], 1e9 if k != "leader_v" else 0.0).tolist()
    record["headway_term"] = np.where(has_leader, traj["headway_term"], mid).tolist()
    record["status"] = list(rec["status"])
    record["kkt_residual"] = [0.0 if not math.isfinite(x) else x for x in rec["kkt_residual"]]
    ego_metrics = dict(_core.run_metrics(json.dumps(record), dt, s_end, preset=preset))
    if driver in SUMO_DRIVERS:
        for k in ("solve_ms", "iterations_mean", "qp_solves_mean", "kkt_residual_max"):
            ego_metrics[k] = None
    # What only SUMO knows, and the gap metrics over real leaders and lights.
    closing = has_leader & (traj["v"] > traj["leader_v"])
    ttc = traj["gap"][closing] / (traj["v"][closing] - traj["leader_v"][closing])
    real = traj["leader_id"] != ""
    ego_metrics.update({
        "collisions": collisions,
        "min_gap_m": float(np.min(traj["gap"][real])) if real.any() else math.inf,
        "min_ttc_s": float(np.min(ttc)) if ttc.size else math.inf,
        "sumo_emergency_braking_steps": emergency_reports,
        "harsh_braking_steps": int(np.sum(traj["a"] < -3.0 - 1e-9)),
        "fuel_sumo_ml": fuel_sumo_ml,
        "l_per_100km_sumo": float(100.0 * fuel_sumo_ml / (s_end - traj["s"][0])) if s_end > traj["s"][0] else math.nan,
        "followers_travel_time_s": float(np.mean(trips)) if trips else math.nan,
        "followers_arrived": len(trips),
        "followers": followers,
        "leaders_seen": len(set(leaders)),
        "red_light_steps": int(np.sum(np.isin(traj["light_ahead"], ["r", "R", "u", "U"]))),
    })
    summary = {
        "driver": driver,
        "vehicle": veh.name,
        "scenario": os.path.abspath(sumocfg),
        "ego_id": ego,
        "sumo_interface": via,
        "sumo_emission_class": sumo_class,
        "dt_s": dt,
        "settings_preset": preset,
        "ended": ended,
        "ego": ego_metrics,
        "others_emergency_braking_steps": others_emergency,
        "sim_s": sim_s,
        "wall_s": wall,
        "planner_s": planner_s,
        "planner_ms_per_step": 1e3 * planner_s / steps,
        "real_time_factor": sim_s / wall if wall > 0 else math.nan,
        # The same over this process's CPU time: what the run costs on a machine shared with
        # other work (wall time then includes waiting for a core).
        "cpu_s": cpu,
        "real_time_factor_cpu": sim_s / cpu if cpu > 0 else math.nan,
    }
    return SumoRun(summary=summary, trajectory=traj, leaders=leaders)
