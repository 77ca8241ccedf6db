"""Scoring runs with energy models the planner did not optimise.

A trace (``time``, ``v``, ``a``, ``grade`` arrays, optionally ``distance_m``) is scored by one
of :data:`SCORERS`:

- ``polynomial``: the planners' fitted polynomial floored at idle (the simulator's accounting);
- ``engine-map``: the truck's BSFC map, full-load curve and gearbox (Rust, ``eco_core::score``):
  the most efficient gear (or ``upshift_rad_s=``: a shift schedule on engine speed), fuel cut
  on overrun (``cut_off=``), idle at standstill, a slipping clutch at launch; demand above full
  load is flagged. ecotraj ships no engine map for the sedan, so it refuses the sedan;
- ``fastsim``, ``fastsim-shipped``: FASTSim 3 (``pip install 'ecotraj[fastsim]'``), see
  :mod:`ecotraj.scoring.fastsim`;
- ``sumo-emissions``: SUMO's emission models through its ``emissionsDrivingCycle`` tool
  (``pip install 'ecotraj[sumo]'``), see :mod:`ecotraj.scoring.sumo`.

Each gives the fuel of every step (ml/s), the totals and the flagged steps (operating points
outside what the model describes); :func:`score_run` scores the ego and its leader and gives
the run's figures under that scorer.
"""

from __future__ import annotations

import csv
import math
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from ecotraj import _core
from ecotraj._core import DataError, InvalidParameterError, UnknownNameError

#: Every scorer, by name.
SCORERS = ("polynomial", "engine-map", "fastsim", "fastsim-shipped", "sumo-emissions")

#: The run figures of a scorer, in order (see :func:`score_run`).
RUN_KEYS = ("fuel_ml", "l_per_100km", "leader_fuel_ml", "leader_l_per_100km", "saving_vs_leader_pct",
            "flagged_steps", "leader_flagged_steps")
#: A battery-electric vehicle's further run figures (``fastsim``); its ``saving_vs_leader_pct``
#: is in kWh/100km and its fuel figures are NaN.
EV_RUN_KEYS = ("kwh", "kwh_per_100km", "leader_kwh", "leader_kwh_per_100km")


def parse_scorers(spec: Union[str, Sequence[str]]) -> list[str]:
    """Scorer names from ``"engine-map,fastsim"`` or a list; unknown names raise UnknownNameError."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else [str(s).strip() for s in spec]
    names = [n for n in names if n]
    if not names:
        raise InvalidParameterError("invalid parameter `score`: no scorer named (known: " + ", ".join(SCORERS) + ")")
    for n in names:
        if n not in SCORERS:
            err = UnknownNameError(f"unknown scorer `{n}` (known: {', '.join(SCORERS)})")
            err.kind, err.name, err.known = "scorer", n, ", ".join(SCORERS)
            raise err
    return list(dict.fromkeys(names))


def _columns(trace: Mapping[str, Any]) -> tuple:
    try:
        return tuple(np.asarray(trace[k], dtype=float) for k in ("time", "v", "a", "grade"))
    except KeyError as e:
        raise InvalidParameterError(f"invalid parameter `trace`: no column {e.args[0]!r} (needs time, v, a, grade)") from None
    except (TypeError, ValueError) as e:
        raise InvalidParameterError(f"invalid parameter `trace`: {e}") from None


def score_trace(scorer: str, vehicle: Any, trace: Mapping[str, Any], **options: Any) -> dict:
    """Scores one trace: a dict with ``scorer``, ``rate_ml_s`` (numpy), ``fuel_ml``,
    ``distance_m``, ``l_per_100km``, ``flagged_steps`` and the scorer's own details
    (``mode`` and ``gear`` per step and ``modes`` counts for the Rust scorers; ``trace_misses``
    for FASTSim; ``emission_class`` for SUMO)."""
    from ecotraj.simulation import load_vehicle

    veh = load_vehicle(vehicle)
    (name,) = parse_scorers([scorer])
    time, v, a, grade = _columns(trace)
    distance = trace.get("distance_m")
    if name in _core.rust_scorer_names():
        unknown = set(options) - {"upshift_rad_s", "cut_off"}
        if unknown:
            raise InvalidParameterError(f"invalid parameter `{sorted(unknown)[0]}`: not an option of scorer `{name}`")
        out = _core.score_trace(veh, name, time.tolist(), v.tolist(), a.tolist(), grade.tolist(),
                                distance_m=None if distance is None else float(distance), **options)
        if out["l_per_100km"] is None:  # no distance (a vehicle standing): no L/100km
            out["l_per_100km"] = math.nan
        out["rate_ml_s"] = np.asarray(out["rate_ml_s"], dtype=float)
        out["gear"] = np.asarray(out["gear"], dtype=np.int64)
        return out
    _core.check_trace(time.tolist(), v.tolist(), a.tolist(), grade.tolist())
    if name in ("fastsim", "fastsim-shipped"):
        from ecotraj.scoring import fastsim

        out = fastsim.score_trace(veh, time, v, grade, body="shipped" if name == "fastsim-shipped" else "project", **options)
    else:
        from ecotraj.scoring import sumo

        out = sumo.score_trace(veh, time, v, a, grade, **options)
    out["scorer"] = name
    if distance is None:
        dt = np.diff(time, append=time[-1] + (time[-1] - time[-2]))
        distance = float(np.sum(v * dt + 0.5 * a * dt * dt))
    out["distance_m"] = float(distance)
    out["l_per_100km"] = 100.0 * out["fuel_ml"] / out["distance_m"] if out["distance_m"] > 0 else math.nan
    if "kwh" in out:
        out["kwh_per_100km"] = 1e5 * out["kwh"] / out["distance_m"] if out["distance_m"] > 0 else math.nan
    return out


def saving_pct(reference: float, value: float) -> float:
    """How much less ``value`` is than ``reference`` (%), as the summary's improvement_pct."""
    return 100.0 * (reference - value) / reference if reference else math.nan


def score_run(scorer: str, vehicle: Any, ego: Mapping[str, Any], leader: Optional[Mapping[str, Any]],
              **options: Any) -> dict:
    """The run's figures under ``scorer`` (:data:`RUN_KEYS`, and ``parameters``): the ego's trace
    and its leader's (None: the leader's keys are absent)."""
    e = score_trace(scorer, vehicle, ego, **options)
    out: dict = {"fuel_ml": e["fuel_ml"], "l_per_100km": e["l_per_100km"]}
    # A battery-electric vehicle's scorer gives kWh; its saving is in kWh/100km.
    per_km = "kwh_per_100km" if "kwh" in e else "l_per_100km"
    if "kwh" in e:
        out.update(kwh=e["kwh"], kwh_per_100km=e["kwh_per_100km"])
    if leader is not None:
        lead = score_trace(scorer, vehicle, leader, **options)
        out.update(leader_fuel_ml=lead["fuel_ml"], leader_l_per_100km=lead["l_per_100km"],
                   saving_vs_leader_pct=saving_pct(lead[per_km], e[per_km]))
        if "kwh" in e:
            out.update(leader_kwh=lead["kwh"], leader_kwh_per_100km=lead["kwh_per_100km"])
    out["flagged_steps"] = e["flagged_steps"]
    if leader is not None:
        out["leader_flagged_steps"] = lead["flagged_steps"]
    # The scorer's details: per trace (ego, and the leader's as leader_*) and its model.
    for k in ("modes", "trace_misses", "grade_frozen_from_step"):
        if k in e:
            out[k] = e[k]
            if leader is not None:
                out[f"leader_{k}"] = lead[k]
    for k in ("emission_class", "fastsim_vehicle"):
        if k in e:
            out[k] = e[k]
    if options:
        out["options"] = dict(options)
    return out


def ego_trace(result: Any) -> dict:
    """The ego's trace of a :class:`~ecotraj.SimulationResult`, with the run's distance."""
    t = result.trajectory
    return {"time": t["time"], "v": t["v"], "a": t["a"], "grade": t["grade"],
            "distance_m": result.summary["ego"]["distance_m"]}


def leader_trace(result: Any) -> dict:
    """The leader's trace of a run, as the simulator accounts for the leader's fuel."""
    if result.cycle is None or result.road is None:
        raise InvalidParameterError("invalid parameter `result`: it has no cycle and road to rebuild the leader from")
    w = result.summary["window_s"]
    return _core.leader_trace(result.cycle, result.road, float(result.summary["dt_s"]), float(w[0]), float(w[1]))


def score_result(result: Any, scorer: str, **options: Any) -> dict:
    """:func:`score_run` of a :class:`~ecotraj.SimulationResult` (its vehicle, ego and leader)."""
    return score_run(scorer, result.vehicle, ego_trace(result), leader_trace(result), **options)


def read_trajectory_csv(path: str) -> dict:
    """The columns a scorer needs from a trajectory CSV written by ``ecotraj simulate --csv``:
    ``time_s``, ``v_m_s``, ``a_m_s2``, ``grade_rad``, and ``leader_s_m``, ``leader_v_m_s`` when
    there. Errors name the file, the line and the column."""
    need = {"time": "time_s", "v": "v_m_s", "a": "a_m_s2", "grade": "grade_rad"}
    optional = {"s": "s_m", "leader_s": "leader_s_m", "leader_v": "leader_v_m_s"}
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise DataError(f"cannot read {path}: {e.strerror or e}") from None
    if not rows:
        raise DataError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in need.values() if c not in header]
    if missing:
        raise DataError(f"{path}, line 1: no column {missing[0]!r} (a trajectory needs {', '.join(need.values())})")
    out: dict = {}
    for key, col in {**need, **optional}.items():
        if col not in header:
            continue
        j = header.index(col)
        vals = []
        for line, row in enumerate(rows[1:], start=2):
            try:
                vals.append(float(row[j]))
            except (IndexError, ValueError):
                raise DataError(f"{path}, line {line}: column {col!r} is not a number: {row[j] if j < len(row) else ''!r}") from None
        out[key] = np.asarray(vals, dtype=float)
    return out


def leader_of_csv(traj: Mapping[str, Any], road: Any) -> Optional[dict]:
    """The leader's trace from a trajectory CSV's ``leader_v_m_s`` and ``leader_s_m`` (None
    without them): its speed per step, the backward-difference acceleration (the first step
    takes the second's) and the grade of ``road`` at its position."""
    if "leader_v" not in traj or "leader_s" not in traj:
        return None
    from ecotraj.simulation import load_road

    r = load_road(road)
    t, v = np.asarray(traj["time"]), np.asarray(traj["leader_v"])
    a = np.diff(v) / np.diff(t)
    a = np.concatenate([a[:1], a])
    grade = np.array([r.grade(float(s)) for s in traj["leader_s"]])
    return {"time": t, "v": v, "a": a, "grade": grade}


def check_road(traj: Mapping[str, Any], road: Any, path: str) -> None:
    """The trajectory's grade column must be ``road``'s at its positions (so that the leader is
    scored on the road the run was driven on)."""
    if "s" not in traj:
        return
    from ecotraj.simulation import load_road

    r = load_road(road)
    expected = np.array([r.grade(float(s)) for s in traj["s"]])
    k = int(np.argmax(np.abs(expected - traj["grade"])))
    if abs(expected[k] - traj["grade"][k]) > 1e-9:
        raise InvalidParameterError(
            f"invalid parameter `road`: {path} was not driven on road `{r.name}` (line {k + 2}: grade "
            f"{traj['grade'][k]:.6g} rad, the road has {expected[k]:.6g}); pass --road with the run's road"
        )
