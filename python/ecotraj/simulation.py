"""The front end of a closed-loop run: resolve names and files into Vehicle, Cycle, Road and a
planner, run the Rust closed loop, and wrap what comes back.

A planner is either the name of a Rust planner (``ecotraj.planner_names()``: ``"qp"``, ...),
``"nlp"`` (the CasADi/IPOPT reference in :mod:`ecotraj.nlp`), or any object with a
``plan(problem: dict) -> dict`` method (the planner protocol, see :class:`PlannerProtocol`).
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Protocol, Sequence, TypeVar, Union

import numpy as np

from ecotraj import _core
from ecotraj._core import Cycle, EcoError, InvalidParameterError, Road, UnknownNameError, Vehicle

PathLike = Union[str, "os.PathLike[str]"]

#: The order of the trajectory's columns (as in ``--csv`` output).
TRAJECTORY_COLUMNS = (
    "time",
    "s",
    "v",
    "a",
    "u",
    "b",
    "fuel_rate",
    "battery_power_kw",
    "soc",
    "gap",
    "headway_term",
    "leader_s",
    "leader_v",
    "grade",
    "elevation",
    "solve_ms",
    "status",
    "iterations",
    "kkt_residual",
    "emergency",
)

#: The CSV header of each trajectory column (name and unit).
CSV_HEADER = {
    "time": "time_s",
    "s": "s_m",
    "v": "v_m_s",
    "a": "a_m_s2",
    "u": "u_m_s2",
    "b": "b_m_s2",
    "fuel_rate": "fuel_rate_ml_s",
    "battery_power_kw": "battery_power_kw",
    "soc": "soc",
    "gap": "gap_m",
    "headway_term": "headway_term_m",
    "leader_s": "leader_s_m",
    "leader_v": "leader_v_m_s",
    "grade": "grade_rad",
    "elevation": "elevation_m",
    "solve_ms": "solve_ms",
    "status": "status",
    "iterations": "iterations",
    "kkt_residual": "kkt_residual",
    "emergency": "emergency",
}

#: The summary's keys in the documented order (extra keys follow).
SUMMARY_KEYS = ("vehicle", "cycle", "road", "planner", "horizon_s", "slope_prediction", "ego", "leader")
EGO_KEYS = (
    "travel_time_s",
    "distance_m",
    "fuel_ml",
    "fuel_rate_ml_s",
    "l_per_100km",
    "mean_speed_m_s",
    "improvement_pct",
    "min_gap_m",
    "acc_violations",
    "max_acc_violation_m",
    "max_jerk_m_s3",
    "rms_accel_m_s2",
    "planner_failures",
    "solve_ms",
    "iterations_mean",
)
LEADER_KEYS = ("travel_time_s", "distance_m", "fuel_ml", "fuel_rate_ml_s", "l_per_100km", "mean_speed_m_s")
SOLVE_MS_KEYS = ("mean", "p50", "p95", "max")


def _ordered(d: dict, keys: Sequence[str]) -> dict:
    out = {k: d[k] for k in keys if k in d}
    out.update((k, v) for k, v in d.items() if k not in out)
    return out


def _ordered_summary(summary: dict) -> dict:
    s = _ordered(summary, SUMMARY_KEYS)
    s["ego"] = _ordered(s["ego"], EGO_KEYS)
    s["ego"]["solve_ms"] = _ordered(s["ego"]["solve_ms"], SOLVE_MS_KEYS)
    s["leader"] = _ordered(s["leader"], LEADER_KEYS)
    return s


class PlannerProtocol(Protocol):
    """What a Python planner provides. ``plan`` gets the horizon problem as a dict: ints
    ``stages`` (N); floats ``dt, s0, v0, a_prev, w1, w2, w3, d_min, d_max, time_headway, a_min,
    a_max, k1, k2, k3, v_max, u_max, b_max, idle_rate``; lists ``fuel_o`` (5) and ``fuel_c``
    (3); float64 arrays of length N ``leader_s, leader_v, grade``; and the safety terms,
    each a float or None (the paper's problem): ``jerk_max`` (m/s^3, the plan's jerk limit)
    and ``leader_decel`` (m/s^2, the terminal safe-stopping condition's assumed leader
    deceleration). It returns a dict with
    arrays of length N ``s, v, a, u, b`` (``s[0] = s0``, ``v[0] = v0``), ``status`` (one of
    ``converged``, ``max_iterations``, ``infeasible_softened``, ``failed``) and optionally
    ``iterations`` (int) and ``kkt_residual`` (float). Optional: ``reset()``, called at the
    start of each run, and ``name`` (str)."""

    def plan(self, problem: dict) -> dict:
        """Solves one horizon problem (the protocol dict); returns the plan dict."""
        ...


def _is_path(x: Any) -> bool:
    if isinstance(x, os.PathLike):
        return True
    return isinstance(x, str) and (x.lower().endswith((".csv", ".json")) or os.sep in x or os.path.isfile(x))


_Loaded = TypeVar("_Loaded", Cycle, Road)


def _load(kind: str, x: Any, cls: type[_Loaded], by_name: Callable[[str], _Loaded]) -> _Loaded:
    """`x` itself if it is a `cls`, else read from a CSV path or found by name."""
    if isinstance(x, cls):
        return x
    if _is_path(x):
        return cls.from_csv(os.fspath(x))
    if isinstance(x, str):
        return by_name(x)
    raise InvalidParameterError(f"invalid parameter `{kind}`: expected a name, a CSV path or a {cls.__name__}, got {type(x).__name__}")


def load_cycle(cycle: Union[str, PathLike, Cycle]) -> Cycle:
    """A Cycle from a Cycle, a bundled cycle's name (``Cycle.standard_names()``) or a CSV path
    (``time_s`` in s with ``speed_mph`` or ``speed_m_s``).

    Raises:
        UnknownNameError: not a bundled cycle's name.
        DataError: the CSV cannot be read or has bad content (the message names file and line).
        InvalidParameterError: ``cycle`` is of another type.
    """
    return _load("cycle", cycle, Cycle, Cycle.standard)


def load_road(road: Union[str, PathLike, Road]) -> Road:
    """A Road from a Road, a preset name (``flat``, ``rolling``, ``steep``) or a CSV path
    (``distance_m`` with ``grade_rad`` or ``elevation_m``).

    Raises:
        UnknownNameError: not a preset's name.
        DataError: the CSV cannot be read or has bad content (the message names file and line).
        InvalidParameterError: ``road`` is of another type.
    """
    return _load("road", road, Road, Road.preset)


def vehicle_from_dict(params: Mapping[str, Any]) -> Vehicle:
    """A Vehicle from a dict ``params``: ``{"base": "truck", "mass": 5000, ...}`` starts from a
    preset; without ``base`` every parameter of ``Vehicle(...)`` is needed (SI units, see
    :class:`Vehicle`).

    Raises:
        InvalidParameterError: a parameter is missing, unexpected or out of range.
        UnknownNameError: ``base`` is not a preset.
    """
    params = dict(params)
    base = params.pop("base", None)
    try:
        if base is not None:
            return Vehicle.preset(str(base)).replace(**params)
        return Vehicle(**params)
    except TypeError as e:  # a missing or unexpected keyword
        raise InvalidParameterError(f"invalid parameter `vehicle`: {e}") from None


def load_vehicle(vehicle: Union[str, PathLike, Vehicle, Mapping[str, Any]]) -> Vehicle:
    """A Vehicle from a Vehicle, a preset name (``sedan``, ``truck``), a dict of parameters or
    a JSON file holding one (see :func:`vehicle_from_dict`).

    Raises:
        UnknownNameError: not a preset's name.
        DataError: the JSON file cannot be read, is not valid JSON or not an object.
        InvalidParameterError: a parameter is missing or out of range, or ``vehicle`` is of
            another type.
    """
    if isinstance(vehicle, Vehicle):
        return vehicle
    if isinstance(vehicle, Mapping):
        return vehicle_from_dict(vehicle)
    if _is_path(vehicle):
        path = os.fspath(vehicle)
        try:
            with open(path, encoding="utf-8") as f:
                params = json.load(f)
        except OSError as e:
            raise _core.DataError(f"cannot read {path}: {e.strerror or e}") from None
        except json.JSONDecodeError as e:
            raise _core.DataError(f"{path}, line {e.lineno}: not valid JSON ({e.msg})") from None
        if not isinstance(params, dict):
            raise _core.DataError(f"{path}: expected a JSON object of vehicle parameters")
        params.setdefault("name", os.path.splitext(os.path.basename(path))[0])
        return vehicle_from_dict(params)
    if isinstance(vehicle, str):
        return Vehicle.preset(vehicle)
    raise InvalidParameterError(f"invalid parameter `vehicle`: expected a name, a dict or a Vehicle, got {type(vehicle).__name__}")


def _nlp_planner() -> Any:
    """The CasADi/IPOPT reference planner, imported only when asked for."""
    from ecotraj.extras import require

    require("nlp", "planner `nlp`")
    try:
        from ecotraj.nlp import NlpPlanner  # noqa: PLC0415 (lazy on purpose)
    except ModuleNotFoundError as e:
        if e.name in ("ecotraj.nlp", "ecotraj"):
            raise EcoError("planner `nlp` is not available: the module ecotraj.nlp is not installed") from None
        raise EcoError(f"planner `nlp` needs the Python package `{e.name}` (pip install {e.name})") from None
    except ImportError as e:
        raise EcoError(f"planner `nlp` cannot be imported: {e}") from None
    return NlpPlanner()


def resolve_planner(planner: Any) -> Any:
    """A Rust planner name (passed through), ``"nlp"`` (an NlpPlanner) or a planner object."""
    if isinstance(planner, str):
        if planner == "nlp":
            return _nlp_planner()
        known = list(_core.planner_names())
        if planner not in known:
            err = UnknownNameError(f"unknown planner `{planner}` (known: {', '.join(known + ['nlp'])})")
            err.kind, err.name, err.known = "planner", planner, ", ".join(known + ["nlp"])
            raise err
        return planner
    if callable(getattr(planner, "plan", None)):
        return planner
    raise InvalidParameterError(
        "invalid parameter `planner`: expected a planner name or an object with a plan(problem) method, "
        f"got {type(planner).__name__}"
    )


@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop run.

    ``summary``: the run's metrics as plain data (see the README for the keys; JSON-ready);
    ``trajectory``: per-step numpy arrays (the state before each step and what was done in it);
    ``problems``: recorded horizon problems (planner-protocol dicts) when
    ``record_problems_every`` was set; ``vehicle``, ``cycle``, ``road``: the inputs.
    """

    summary: dict
    trajectory: dict
    problems: list = field(default_factory=list, repr=False)
    vehicle: Optional[Vehicle] = field(default=None, repr=False, compare=False)
    cycle: Optional[Cycle] = field(default=None, repr=False, compare=False)
    road: Optional[Road] = field(default=None, repr=False, compare=False)

    @property
    def steps(self) -> int:
        """The number of simulated steps (of ``dt``)."""
        return len(self.trajectory["time"])

    @property
    def label(self) -> str:
        """A short name for tables and legends, e.g. ``truck-qp-5``."""
        s = self.summary
        h = s["horizon_s"]
        h = int(h) if float(h).is_integer() else h
        return f"{s['vehicle']}-{s['planner']}-{h}{'' if s['slope_prediction'] else 'F'}"

    def to_json(self, indent: Optional[int] = None) -> str:
        """The summary as one JSON object (non-finite numbers become null)."""
        return json.dumps(_json_safe(self.summary), indent=indent, allow_nan=False)

    def to_csv(self, path: PathLike) -> None:
        """Writes the trajectory, one row per step, to the CSV file ``path`` (header with units).

        Raises:
            OSError: the file cannot be written.
        """
        cols = TRAJECTORY_COLUMNS
        header = [CSV_HEADER[c] for c in cols]
        data = [self.trajectory[c] for c in cols]
        with open(os.fspath(path), "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(header)
            for row in zip(*data):
                w.writerow([_csv_cell(x) for x in row])

    def score(self, scorer: str, **options: Any) -> dict:
        """The run under an energy model the planner did not optimise (``polynomial``,
        ``engine-map``, ``fastsim``, ``fastsim-shipped``, ``sumo-emissions``): ``fuel_ml``,
        ``l_per_100km``, ``leader_fuel_ml``, ``leader_l_per_100km``, ``saving_vs_leader_pct``,
        ``flagged_steps`` and the scorer's details; see :mod:`ecotraj.scoring`. ``options``
        go to the scorer.

        Raises:
            UnknownNameError: an unknown scorer.
            MissingExtraError: the scorer's extra (``fastsim``, ``sumo``) is not installed.
            InvalidParameterError: the scorer cannot score this vehicle (``engine-map`` ships
                the truck's engine only).
        """
        from ecotraj.scoring import score_result  # noqa: PLC0415 (only when asked for)

        return score_result(self, scorer, **options)

    def to_dataframe(self) -> Any:
        """The trajectory as a pandas DataFrame, one row per step, a column per trajectory
        array (the keys of ``trajectory``, SI units as in the CSV header). ``trajectory``
        stays the dict of numpy arrays.

        Raises:
            MissingExtraError: pandas (the extra ``pandas``) is not installed.
        """
        from ecotraj.extras import require

        pd = require("pandas", "to_dataframe()")
        return pd.DataFrame({c: self.trajectory[c] for c in TRAJECTORY_COLUMNS})

    def __repr__(self) -> str:
        e = self.summary["ego"]
        return (
            f"SimulationResult({self.label}, {self.summary['cycle']}, {self.summary['road']}: "
            f"{e['l_per_100km']:.4f} L/100km, {e['improvement_pct']:+.2f} % vs leader, {self.steps} steps)"
        )


def _csv_cell(x: Any) -> Any:
    if isinstance(x, (bool, np.bool_)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return repr(float(x)) if math.isfinite(x) else ""
    return x


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _check_number(name: str, x: Any) -> None:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise InvalidParameterError(f"invalid parameter `{name}`: must be a number, got {x!r}")


#: The largest count the core takes (a 64-bit size).
_MAX_INT = 2**63 - 1


def _opt_float(x: Any) -> Optional[float]:
    return None if x is None else float(x)


def simulate(
    vehicle: Union[str, PathLike, Vehicle, Mapping[str, Any]],
    cycle: Union[str, PathLike, Cycle],
    road: Union[str, PathLike, Road] = "flat",
    planner: Any = "qp",
    horizon: float = 5.0,
    slope_prediction: bool = True,
    start: Optional[float] = None,
    end: Optional[float] = None,
    *,
    preset: Optional[str] = None,
    dt: float = 0.1,
    d_init: float = 50.0,
    leader_stops: bool = True,
    emergency_braking: bool = True,
    record_problems_every: int = 0,
    progress: Optional[Callable[[int, int], Any]] = None,
    fuel_model: Any = None,
    **settings: Any,
) -> SimulationResult:
    """Runs one closed loop: the ego follows the leader driving ``cycle`` on ``road``.

    - ``vehicle``: ``"sedan"``, ``"truck"``, a :class:`Vehicle`, a dict or a JSON path;
    - ``cycle``: a bundled cycle's name, a CSV path or a :class:`Cycle`;
    - ``road``: ``"flat"``, ``"rolling"``, ``"steep"``, a CSV path or a :class:`Road`;
    - ``planner``: a Rust planner's name (``planner_names()``), ``"nlp"``, or an object with
      ``plan(problem) -> dict``;
    - ``horizon`` (s), ``dt`` (s): N = horizon / dt stages;
    - ``slope_prediction``: grade along the planned positions (True) or the current grade
      over the whole horizon (False, the paper's "F" agents);
    - ``start``, ``end`` (s of cycle time): default the paper's window for a bundled cycle and
      the whole cycle otherwise;
    - ``preset``: one of ``preset_names()``: the default presets ``qp``, ``sqp``, ``nlp`` (plans
      with the jerk limit and the terminal safe-stopping condition), ``ev`` and ``v2v`` (the
      ``sqp`` problem for an EV, and with the ``preview`` forecast and w1 = 0.001: non-causal)
      or the paper's problems ``paper-qp``, ``paper-nlp``, ``paper-sqp`` (default: the
      planner's own, else ``sqp``);
    - ``d_init`` (m): initial distance to the leader, the ego at the leader's speed;
    - ``leader_stops``: a braking leader is predicted to stop rather than reverse (default
      True; False is the paper's prediction);
    - ``emergency_braking``: brake beyond the comfort limits when the gap's lower side needs
      it (default True);
    - ``**settings``: any key of ``preset_settings`` overrides the preset's (None: not given):
      the weights ``w1``, ``w2``, ``w3``, the band ``d_min``, ``d_max`` (m), ``time_headway``
      (s), ``leader_decel`` (m/s^2, the deceleration the terminal condition assumes the leader
      brakes at, default 3; it turns the condition on for a paper preset), ... (each is
      documented on its field of eco-core's ``ControllerSettings``), and by name:
      ``forecast``, how the leader is predicted over the horizon: ``constant-speed``,
      ``constant-acceleration`` (the default), ``decaying-acceleration[:T]`` (time constant T
      s, default 2), ``preview`` (the recorded leader's future: non-causal, so labelled in the
      result's ``settings``) or ``learned`` (a linear model fitted on the tuning cycles other
      than this one; README "Leader forecasts");
    - ``terminal_cost``: what the plan's end state costs beyond the horizon: default the
      preset's (``energy-credit:0.5`` for ``sqp`` and ``nlp``, ``none`` for the others); ``none``,
      ``energy-credit[:SCALE]`` (the fuel value of the kinetic and potential energy the plan
      ends with, credited; scale default 1) or ``end-speed:WEIGHT`` (a quadratic
      around the forecast's end speed); in the ``sqp`` and ``nlp`` planners' objectives
      (``qp`` refuses ``end-speed``); README "Terminal cost";
    - ``record_problems_every``: keep every k-th horizon problem in ``result.problems``;
    - ``progress(step, steps)``: called about every 0.2 s and after the last step;
    - ``fuel_model``: replaces the vehicle's fuel model: a MODEL.json path (``ecotraj fit
      --out``), a :class:`ecotraj.fit.FitResult` or a dict with ``o``, ``c``, ``idle_rate``.

    Returns a :class:`SimulationResult`: the summary, the per-step trajectory and any
    recorded problems.

    Bad input raises an :class:`EcoError` subclass; Ctrl-C stops the run within about 0.1 s,
    also inside a long solve (KeyboardInterrupt).
    """
    v = load_vehicle(vehicle)
    if fuel_model is not None:
        from ecotraj.fit import with_fuel_model  # noqa: PLC0415 (only when asked for)

        v = with_fuel_model(v, fuel_model)
    c = load_cycle(cycle)
    r = load_road(road)
    if preset is None and planner == "nlp":
        preset = "nlp"
    p = resolve_planner(planner)
    for name, x in (("horizon", horizon), ("dt", dt), ("d_init", d_init)):
        _check_number(name, x)
    for name, opt in (("start", start), ("end", end)):
        if opt is not None:
            _check_number(name, opt)
    if (isinstance(record_problems_every, bool) or not isinstance(record_problems_every, (int, np.integer))
            or not 0 <= record_problems_every <= _MAX_INT):
        raise InvalidParameterError(
            f"invalid parameter `record_problems_every`: must be an int in [0, 2**63), got {record_problems_every!r}")
    if progress is not None and not callable(progress):
        raise InvalidParameterError(f"invalid parameter `progress`: must be a callable progress(step, steps), got {progress!r}")
    out = _core.simulate(
        v,
        c,
        r,
        p,
        horizon=float(horizon),
        dt=float(dt),
        slope_prediction=bool(slope_prediction),
        start=_opt_float(start),
        end=_opt_float(end),
        preset=preset,
        d_init=float(d_init),
        leader_stops=bool(leader_stops),
        emergency_braking=bool(emergency_braking),
        record_problems_every=int(record_problems_every),
        progress=progress,
        **settings,
    )
    traj = out["trajectory"]
    traj["status"] = np.asarray(traj["status"], dtype=str)
    return SimulationResult(summary=_ordered_summary(out["summary"]), trajectory=traj, problems=out["problems"], vehicle=v, cycle=c, road=r)

