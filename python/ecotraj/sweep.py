"""Experiment sweeps: a grid of closed-loop runs (vehicles x cycles x roads x planners x
horizons x slope prediction), run in parallel on this machine (threads or processes) or on a
Dask cluster, each finished run recorded in the output folder's journal as it ends.

>>> from ecotraj import sweep
>>> specs = sweep.make_grid(vehicles=["truck"], cycles=["HWFET"], roads=["flat", "steep"],
...                         planners=["qp", "sqp"], horizons=[5], slope_predictions=[True],
...                         start=100, end=140)
>>> report = sweep.run_sweep(specs, "out/sweep", jobs=2)      # doctest: +SKIP
>>> records = sweep.records_for(specs, "out/sweep")           # doctest: +SKIP

A run is keyed by every input (vehicle, cycle, road, planner, horizon, slope prediction,
window, dt and every setting, the preset's values written out): a rerun on the same folder
skips the runs already recorded, failed ones included unless ``retry_failed``. A run that
raises is recorded with ``status = "failed"`` and its error, and the sweep goes on. See
:mod:`ecotraj.journal` for why no finished run is ever lost.

Executors: Rust planners (``qp``, ``sqp``) release the GIL for the whole closed loop, so
threads run them in parallel; the NLP (CasADi/IPOPT) holds the GIL while it plans, so a grid
with ``nlp`` runs in processes. ``scheduler="tcp://host:port"`` sends the runs to a Dask
distributed scheduler (``pip install ecotraj[dask]``); records come back as they complete.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import datetime as _dt
import math
import os
import signal
import socket
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

from ecotraj import _core
from ecotraj._core import EcoError, InvalidParameterError, UnknownNameError
from ecotraj.journal import RUNS_CSV, Journal, JournalLockedError, run_key, write_runs_csv

__all__ = [
    "PAPER_GRID",
    "SETTING_KEYS",
    "RunSpec",
    "SweepReport",
    "agent_name",
    "leader_name",
    "load_weights",
    "make_grid",
    "records_for",
    "run_one",
    "run_sweep",
    "BOUNDS",
    "BoundSpec",
    "BoundsReport",
    "bound_spec",
    "bounds_for",
    "run_bounds",
]

#: The preset families of a grid: ``paper`` (the paper's problems, which reproduce Table I:
#: ``paper-qp`` for the QP, ``paper-nlp`` for the SQP and the NLP) and ``default`` (the presets
#: a user drives with, ``qp``, ``sqp``, ``nlp``: plans with the jerk limit and the terminal
#: safe-stopping condition). The rule is eco-core's (``_core.default_preset``).
PRESET_FAMILIES = ("paper", "default")

#: What a weights file (or ``settings``) may set, per planner or for all.
SETTING_KEYS = ("preset", "w1", "w2", "w3", "d_min", "d_max", "d_init", "time_headway")

#: The paper's Table I grid: 2 x 6 x 3 x 3 x 2 x 2 = 432 runs.
PAPER_GRID: dict[str, tuple[Any, ...]] = dict(
    vehicles=("sedan", "truck"),
    cycles=("HWFET", "INDIA_HWY", "INDIA_URBAN", "MANHATTAN", "NYCC", "NYCTRUCK"),
    roads=("flat", "rolling", "steep"),
    planners=("qp", "sqp", "nlp"),
    horizons=(5.0, 10.0),
    slope_predictions=(True, False),
)

#: Relative cost of a stage-step by planner, to start the long runs first (and for the ETA).
_PLANNER_COST = {"qp": 1.0, "sqp": 4.0, "nlp": 10.0}

DEFAULT_D_INIT = 50.0


def _fmt_num(x: float) -> str:
    return f"{x:g}"


def _vehicle_label(vehicle: str) -> str:
    base = os.path.splitext(os.path.basename(vehicle))[0] if (os.sep in vehicle or vehicle.endswith(".json")) else vehicle
    return base[:1].upper() + base[1:]


#: The forecast of a run unless told otherwise (eco-core's default).
DEFAULT_FORECAST = "constant-acceleration"
#: In a grid's ``forecasts``: each planner's preset's own forecast (``preview`` for ``v2v``,
#: else the default).
PRESET_FORECAST = "preset"
#: The terminal cost that leaves a run's key and agent name as they were before terminal
#: costs were a setting (the paper presets' and `qp`'s).
DEFAULT_TERMINAL_COST = "none"
#: In a grid's ``terminal_costs``: each planner's preset's own terminal cost.
PRESET_TERMINAL_COST = "preset"


def agent_name(vehicle: str, planner: str, horizon_s: float, slope_prediction: bool,
               forecast: str = DEFAULT_FORECAST, terminal_cost: str = DEFAULT_TERMINAL_COST,
               tracking_fade: Optional[float] = None) -> str:
    """The paper's agent name: ``Truck-QP-5``, ``Sedan-NLP-10``, ``Truck-NLP-5F`` (F: no slope
    prediction), with a non-default forecast, terminal cost and forecast fade (``fade:5``) in
    brackets."""
    name = f"{_vehicle_label(vehicle)}-{planner.upper()}-{_fmt_num(horizon_s)}{'' if slope_prediction else 'F'}"
    tags = [t for t, default in ((forecast, DEFAULT_FORECAST), (terminal_cost, DEFAULT_TERMINAL_COST)) if t != default]
    if tracking_fade is not None:
        tags.append(f"fade:{_fmt_num(tracking_fade)}")
    return name if not tags else f"{name} [{', '.join(tags)}]"


def leader_name(vehicle: str) -> str:
    """The paper's name of the leader's row: ``Truck-L``."""
    return f"{_vehicle_label(vehicle)}-L"


@dataclass(frozen=True)
class RunSpec:
    """Every input of one closed-loop run (all explicit: no "default" left to resolve later,
    so that the key of a run says exactly what ran). ``start_s``/``end_s`` are s of cycle time;
    ``preset`` is recorded, its values are written out in ``w1 .. time_headway``."""

    vehicle: str
    cycle: str
    road: str
    planner: str
    horizon_s: float
    slope_prediction: bool
    start_s: float
    end_s: float
    dt_s: float
    preset: str
    w1: float
    w2: float
    w3: float
    d_min: float
    d_max: float
    d_init: float
    time_headway: float
    #: Scorers to score the run with (``ecotraj.scoring``); part of the key only when set.
    scorers: tuple = ()
    #: The leader's forecast (``ecotraj.simulate``'s ``forecast``); part of the key only when
    #: not the default, so that the runs recorded before forecasts were a setting keep theirs.
    forecast: str = DEFAULT_FORECAST
    #: The terminal cost (``ecotraj.simulate``'s ``terminal_cost``); part of the key only when
    #: not the default (none).
    terminal_cost: str = DEFAULT_TERMINAL_COST
    #: The forecast fade (s; ``ecotraj.simulate``'s ``tracking_fade``); part of the key only
    #: when set.
    tracking_fade: Optional[float] = None

    def inputs(self) -> dict:
        """What identifies the run, as plain data (the journal's and runs.csv's input columns)."""
        d = dataclasses.asdict(self)
        if d["forecast"] == DEFAULT_FORECAST:
            del d["forecast"]
        if d["terminal_cost"] == DEFAULT_TERMINAL_COST:
            del d["terminal_cost"]
        if d["tracking_fade"] is None:
            del d["tracking_fade"]
        if not d["scorers"]:
            del d["scorers"]
        else:
            d["scorers"] = list(d["scorers"])
        return d

    @property
    def key(self) -> str:
        """The run's journal key: a digest of :meth:`inputs` (a finished run with the same key is skipped)."""
        return run_key(self.inputs())

    @property
    def agent(self) -> str:
        """The paper's agent name of the run (:func:`agent_name`), with a non-default forecast."""
        return agent_name(self.vehicle, self.planner, self.horizon_s, self.slope_prediction, self.forecast,
                          self.terminal_cost, self.tracking_fade)

    @property
    def steps(self) -> int:
        """The run's number of steps of ``dt_s`` over its window (at least 1)."""
        return max(1, int(round((self.end_s - self.start_s) / self.dt_s)))

    @property
    def cost(self) -> float:
        """A rough relative cost (steps x stages x planner factor)."""
        stages = self.horizon_s / self.dt_s
        return self.steps * stages * _PLANNER_COST.get(self.planner, 10.0)

    def simulate_kwargs(self) -> dict:
        """The keywords of :func:`ecotraj.simulate` for this run."""
        return dict(
            vehicle=self.vehicle,
            cycle=self.cycle,
            road=self.road,
            planner=self.planner,
            horizon=self.horizon_s,
            slope_prediction=self.slope_prediction,
            start=self.start_s,
            end=self.end_s,
            dt=self.dt_s,
            preset=self.preset,
            w1=self.w1,
            w2=self.w2,
            w3=self.w3,
            d_min=self.d_min,
            d_max=self.d_max,
            d_init=self.d_init,
            time_headway=self.time_headway,
            forecast=self.forecast,
            terminal_cost=self.terminal_cost,
            tracking_fade=self.tracking_fade,
        )

    @classmethod
    def from_inputs(cls, inputs: Mapping[str, Any]) -> "RunSpec":
        """The spec of a journal record's ``inputs`` (the inverse of :meth:`inputs`)."""
        fields = {f.name: inputs[f.name] for f in dataclasses.fields(cls) if f.name in inputs}
        fields["scorers"] = tuple(fields.get("scorers", ()))
        return cls(**fields)

    def __str__(self) -> str:
        return f"{self.agent} {self.cycle} {self.road} {self.start_s:g}..{self.end_s:g} s"


# -- settings and the weights file ---------------------------------------------------------


def _check_settings(where: str, d: Mapping[str, Any]) -> dict:
    out = {}
    for k, v in d.items():
        if k not in SETTING_KEYS:
            raise InvalidParameterError(f"{where}: unknown setting `{k}` (known: {', '.join(SETTING_KEYS)})")
        if k == "preset":
            if not isinstance(v, str):
                raise InvalidParameterError(f"{where}: `preset` must be a string, got {v!r}")
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InvalidParameterError(f"{where}: `{k}` must be a number, got {v!r}")
        out[k] = v if k == "preset" else float(v)
    return out


def load_weights(path: str) -> dict[str, dict]:
    """Reads a weights file (TOML): top-level keys apply to every planner, a table per planner
    overrides them, e.g.::

        d_min = 20          # every planner: band 20..320 m, start 60 m behind
        d_max = 320
        d_init = 60

        [qp]
        w2 = 2

        [sqp]
        preset = "paper-sqp"  # the paper's SQP agent: w3 = 2, band 10..210 m
        w3 = 2

    Keys: ``preset, w1, w2, w3, d_min, d_max, d_init, time_headway``. Returns
    ``{"*": {...}, "qp": {...}, ...}``."""
    try:
        import tomllib  # Python >= 3.11
    except ModuleNotFoundError:  # pragma: no cover (Python < 3.11)
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ModuleNotFoundError:
            raise EcoError("reading a weights file needs Python >= 3.11 or the package `tomli` (pip install tomli)") from None
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise _core.DataError(f"cannot read {path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise _core.DataError(f"{path}: not valid TOML ({e})") from None
    except UnicodeDecodeError as e:
        raise _core.DataError(f"{path}: not UTF-8 text (byte {e.start}); a weights file is TOML in UTF-8") from None
    common = {k: v for k, v in data.items() if not isinstance(v, dict)}
    out = {"*": _check_settings(path, common)}
    for planner, table in data.items():
        if isinstance(table, dict):
            out[planner] = _check_settings(f"{path} [{planner}]", table)
    return out


def resolve_settings(planner: str, weights: Optional[Mapping[str, Mapping[str, Any]]] = None,
                     presets: str = "paper") -> dict:
    """The explicit settings of a planner: its preset's values (the family ``presets``'s preset
    of the planner, see ``PRESET_FAMILIES``), then the weights' common keys, then its own; and
    the preset's forecast and terminal cost (``forecast``, ``terminal_cost``, labels)."""
    if presets not in PRESET_FAMILIES:
        raise InvalidParameterError(f"invalid parameter `presets`: {presets!r} (known: {', '.join(PRESET_FAMILIES)})")
    weights = weights or {}
    over = {**dict(weights.get("*", {})), **dict(weights.get(planner, {}))}
    preset = str(over.pop("preset", _core.default_preset(planner, presets == "paper")))
    base = dict(_core.preset_settings(preset))
    out = {
        "preset": preset,
        "w1": float(base["w1"]),
        "w2": float(base["w2"]),
        "w3": float(base["w3"]),
        "d_min": float(base["d_min"]),
        "d_max": float(base["d_max"]),
        "d_init": DEFAULT_D_INIT,
        "time_headway": float(base["time_headway"]),
    }
    out.update({k: float(v) for k, v in over.items()})
    out["forecast"] = str(_core.forecast_label(base["forecast"]))
    out["terminal_cost"] = str(_core.terminal_cost_label(base["terminal_cost"]))
    return out


# -- the grid ------------------------------------------------------------------------------


def _check_names(vehicles, cycles, roads, planners) -> dict:
    from ecotraj.simulation import load_cycle, load_road, load_vehicle

    for v in vehicles:
        load_vehicle(v)
    cyc = {c: load_cycle(c) for c in cycles}
    for r in roads:
        load_road(r)
    known = list(_core.planner_names()) + ["nlp"]
    for p in planners:
        if p not in known:
            err = UnknownNameError(f"unknown planner `{p}` (known: {', '.join(known)})")
            err.kind, err.name, err.known = "planner", p, ", ".join(known)
            raise err
    return cyc


def _finite_number(name: str, x: Any) -> None:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise InvalidParameterError(f"invalid parameter `{name}`: must be a finite number, got {x!r}")


def _positive_number(name: str, x: Any) -> None:
    _finite_number(name, x)
    if x <= 0:
        raise InvalidParameterError(f"invalid parameter `{name}`: must be > 0, got {x!r}")


def _labels(choices: Sequence[Any], preset: str, label: Callable[[Any], str]) -> list[str]:
    """A grid dimension's choices as canonical labels, the sentinel ``preset`` kept as it is."""
    return [c if c == preset else label(c) for c in choices]


def _resolved(labels: Sequence[str], preset: str, own: str) -> list[str]:
    """A planner's values of a grid dimension: ``preset`` is its preset's own, each value once."""
    return list(dict.fromkeys(own if c == preset else c for c in labels))


def make_grid(
    vehicles: Sequence[str] = PAPER_GRID["vehicles"],
    cycles: Sequence[str] = PAPER_GRID["cycles"],
    roads: Sequence[str] = PAPER_GRID["roads"],
    planners: Sequence[str] = PAPER_GRID["planners"],
    horizons: Sequence[float] = PAPER_GRID["horizons"],
    slope_predictions: Sequence[bool] = PAPER_GRID["slope_predictions"],
    *,
    weights: Optional[Mapping[str, Mapping[str, Any]]] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    dt: float = 0.1,
    presets: str = "paper",
    scorers: Sequence[str] = (),
    forecasts: Sequence[str] = (PRESET_FORECAST,),
    terminal_costs: Sequence[str] = (PRESET_TERMINAL_COST,),
    tracking_fades: Sequence[Optional[float]] = (None,),
) -> list[RunSpec]:
    """The runs of a grid, in a stable order (vehicle, planner, horizon, slope prediction,
    cycle, road). Names are checked here (an unknown one raises); a window that does not fit
    a cycle is not: that run fails and is recorded as failed. ``start``/``end`` default to
    each cycle's own window (the paper's for a bundled cycle). ``presets``: the preset family
    (``PRESET_FAMILIES``; the weights file may still name a preset per planner). ``scorers``:
    score every run with these energy models too (``ecotraj.scoring``), recorded under
    ``scores``. ``forecasts``: the leader forecasts to run every agent with (a grid dimension;
    ``preset``: each planner's preset's own, the default; a non-default one is named in the
    agent, e.g. ``Truck-SQP-5 [preview]``). ``terminal_costs``:
    likewise, the terminal costs (``preset``: each planner's preset's own, the default; ``none``,
    ``energy-credit[:SCALE]``, ``end-speed:WEIGHT``). ``tracking_fades``: likewise, the forecast
    fades (s, None: none, the default; ``ecotraj.simulate``'s ``tracking_fade``)."""
    for name, seq in (("vehicles", vehicles), ("cycles", cycles), ("roads", roads), ("planners", planners),
                      ("horizons", horizons), ("slope_predictions", slope_predictions), ("forecasts", forecasts),
                      ("terminal_costs", terminal_costs), ("tracking_fades", tracking_fades)):
        if not seq:
            raise InvalidParameterError(f"invalid parameter `{name}`: empty")
    # Checked here, before any run: a grid's costs and keys are computed from them.
    _positive_number("dt", dt)
    for h in horizons:
        _positive_number("horizon", h)
    for f in tracking_fades:
        if f is not None:
            _positive_number("tracking_fade", f)
    fades = list(dict.fromkeys(None if f is None else float(f) for f in tracking_fades))
    for name, x in (("start", start), ("end", end)):
        if x is not None:
            _finite_number(name, x)
    cyc = _check_names(vehicles, cycles, roads, planners)
    settings = {p: resolve_settings(p, weights, presets) for p in planners}
    specs = []
    forecasts = _labels(forecasts, PRESET_FORECAST, _core.forecast_label)
    terminal_costs = _labels(terminal_costs, PRESET_TERMINAL_COST, _core.terminal_cost_label)
    for v in vehicles:
        for p in planners:
            own = {k: x for k, x in settings[p].items() if k not in ("forecast", "terminal_cost")}
            fcs = _resolved(forecasts, PRESET_FORECAST, settings[p]["forecast"])
            costs = _resolved(terminal_costs, PRESET_TERMINAL_COST, settings[p]["terminal_cost"])
            for fc, tc, tf in [(fc, tc, tf) for fc in fcs for tc in costs for tf in fades]:
                for h in horizons:
                    for sp in slope_predictions:
                        for c in cycles:
                            ws, we = cyc[c].default_window
                            ts = float(ws if start is None else start)
                            te = float(we if end is None else end)
                            for r in roads:
                                specs.append(RunSpec(vehicle=str(v), cycle=str(c), road=str(r), planner=str(p),
                                                     horizon_s=float(h), slope_prediction=bool(sp), start_s=ts,
                                                     end_s=te, dt_s=float(dt), scorers=tuple(scorers),
                                                     forecast=fc, terminal_cost=tc, tracking_fade=tf, **own))
    return specs


# -- one run -------------------------------------------------------------------------------


class _Cancelled(Exception):
    """Raised from a run's progress callback when the sweep is stopping."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def run_one(spec: RunSpec, keep_trajectory: bool = False, cancel: Optional[threading.Event] = None):
    """Runs one spec; returns ``(record, trajectory)``: the journal record (``status`` ``ok``
    with the run's summary, or ``failed`` with its error) and the trajectory's arrays if
    ``keep_trajectory`` (else None). Never raises for a failing run; a KeyboardInterrupt (or
    ``cancel`` being set) does propagate (nothing is recorded for that run)."""
    import ecotraj

    t0, c0 = time.perf_counter(), time.thread_time()
    rec: dict[str, Any] = {"key": spec.key, "agent": spec.agent, "inputs": spec.inputs()}
    traj = None

    progress = None
    if cancel is not None:
        def progress(step: int, steps: int) -> None:
            if cancel.is_set():
                raise _Cancelled()

    try:
        result = ecotraj.simulate(progress=progress, **spec.simulate_kwargs())
    except _Cancelled:
        raise
    except Exception as e:  # noqa: BLE001: any failure of a run is recorded, the sweep goes on
        rec.update(status="failed", error=f"{type(e).__name__}: {' '.join(str(e).split())}",
                   traceback="".join(traceback.format_exception(type(e), e, e.__traceback__)[-3:]), summary=None)
    else:
        rec.update(status="ok", error=None, summary=result.summary)
        if spec.scorers:
            rec["scores"] = _scores(result, spec.scorers)
        if keep_trajectory:
            traj = dict(result.trajectory)
    rec.update(
        wall_s=time.perf_counter() - t0,
        cpu_s=time.thread_time() - c0,  # this thread's CPU time: the run's own work on a shared machine
        finished_at=_now(),
        host=socket.gethostname(),
        worker=f"{os.getpid()}/{threading.current_thread().name}",
        ecotraj_version=ecotraj.__version__,
    )
    return rec, traj


def _scores(result: Any, scorers: Sequence[str]) -> dict:
    """Each scorer's figures of a run; a scorer that cannot score it records its error."""
    import ecotraj

    out: dict[str, Any] = {}
    for name in scorers:
        try:
            out[name] = result.score(name)
        except ecotraj.EcoError as e:
            out[name] = {"error": f"{type(e).__name__}: {' '.join(str(e).split())}"}
    return out


def _run_one_in_process(spec: RunSpec, keep_trajectory: bool):
    return run_one(spec, keep_trajectory)


def _worker_init(parent: int) -> None:
    """Process-pool initializer: the coordinator handles Ctrl-C (workers ignore SIGINT), and
    a worker whose coordinator died (kill -9) exits instead of waiting on its queue forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="ecotraj-parent-watch", daemon=True).start()


# -- the sweep -----------------------------------------------------------------------------


@dataclass
class SweepReport:
    """What a sweep did: ``total`` runs in the grid, ``skipped`` (already in the journal),
    ``ran`` now, of which ``failed``; ``failed_total``: failed runs of the grid in the
    journal; ``interrupted``; ``wall_s``; ``executor`` used."""

    total: int
    skipped: int
    ran: int = 0
    failed: int = 0
    failed_total: int = 0
    interrupted: bool = False
    wall_s: float = 0.0
    executor: str = ""
    #: Runs the Dask cluster lost (killed workers, a lost scheduler) after their retries:
    #: not recorded, so the next sweep on the folder runs them.
    lost: int = 0


def trajectory_path(out: str, spec: RunSpec) -> str:
    return os.path.join(out, "trajectories", f"{spec.agent}_{spec.cycle}_{spec.road}_{spec.key}.npz")


def save_trajectory(out: str, spec: RunSpec, summary: Mapping[str, Any], traj: Mapping[str, Any]) -> str:
    """Keeps a run's trajectory (for Fig. 3) as ``DIR/trajectories/<agent>_<cycle>_<road>_<key>.npz``."""
    import json

    import numpy as np

    from ecotraj.journal import json_safe

    path = trajectory_path(out, spec)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}.npz"
    arrays: dict[str, Any] = {k: np.asarray(v) for k, v in traj.items()}
    arrays["__summary__"] = np.asarray(json.dumps(json_safe(dict(summary))))
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def load_trajectory(path: str, vehicle: Any = None, road: Any = None):
    """A SimulationResult (summary, trajectory, vehicle and road) from a kept trajectory;
    ``vehicle``/``road`` (names, paths or objects) default to the summary's names."""
    import json

    import numpy as np

    from ecotraj.simulation import SimulationResult, load_road, load_vehicle

    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    summary = json.loads(str(arrays.pop("__summary__")))
    return SimulationResult(summary=summary, trajectory=arrays,
                            vehicle=load_vehicle(summary["vehicle"] if vehicle is None else vehicle),
                            road=load_road(summary["road"] if road is None else road))


def records_for(specs: Iterable[RunSpec], out: str) -> list[dict]:
    """The journal's latest record of each spec that has one (in the specs' order)."""
    latest = Journal(out).latest()
    return [latest[s.key] for s in specs if s.key in latest]


def _choose_executor(specs: Sequence[RunSpec], executor: str) -> str:
    if executor not in ("auto", "threads", "processes"):
        raise InvalidParameterError(f"invalid parameter `executor`: {executor!r} (expected auto, threads or processes)")
    if executor != "auto":
        return executor
    rust = set(_core.planner_names())
    return "threads" if all(s.planner in rust for s in specs) else "processes"


class _Bar:
    """A tqdm bar weighted by the runs' estimated cost (so that time left is fair when long
    runs go first), showing runs done and failures."""

    def __init__(self, pending: Sequence[RunSpec], enabled: bool, skipped: int) -> None:
        self.n_total = len(pending)
        self.n_done = 0
        self.n_failed = 0
        self.bar = None
        if enabled and pending:
            from tqdm import tqdm

            self.bar = tqdm(
                total=sum(s.cost for s in pending),
                file=sys.stderr,
                smoothing=0.0,
                dynamic_ncols=True,
                bar_format="{desc} {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]",
            )
            self._skipped = skipped
            self._postfix()

    def _postfix(self) -> None:
        if self.bar is not None:
            already = f" ({self._skipped} were done)" if self._skipped else ""
            self.bar.set_description_str(f"runs {self.n_done}/{self.n_total}{already}, {self.n_failed} failed",
                                         refresh=False)

    def update(self, spec: RunSpec, failed: bool) -> None:
        self.n_done += 1
        self.n_failed += int(failed)
        if self.bar is not None:
            self._postfix()
            self.bar.update(spec.cost)

    def write(self, msg: str) -> None:
        if self.bar is not None:
            self.bar.write(msg, file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_sweep(
    specs: Sequence[RunSpec],
    out: str,
    *,
    jobs: int = 1,
    executor: str = "auto",
    scheduler: Optional[str] = None,
    retry_failed: bool = False,
    progress: bool = False,
    keep_trajectories: Iterable[str] = (),
    on_record: Optional[Callable[[dict], Any]] = None,
    scheduler_timeout: float = 15.0,
) -> SweepReport:
    """Runs the specs not yet in ``out``'s journal and records each as it finishes; rebuilds
    ``out/runs.csv`` (every run of the journal) at the end, also when interrupted.

    ``jobs``: parallel runs on this machine (threads or processes, ``executor``: ``auto``
    picks threads for Rust planners, processes when the grid has a Python planner such as
    ``nlp``). ``scheduler``: a Dask scheduler's address (``tcp://host:port``) instead; the
    cluster's workers must have ecotraj installed. ``keep_trajectories``: keys of runs whose
    trajectory is kept in ``out/trajectories`` (for Fig. 3). ``on_record(record)`` is called
    after each record is on disk. ``scheduler_timeout`` (s): for connecting to the
    scheduler. A KeyboardInterrupt stops the
    sweep (runs in flight are not recorded) and propagates after runs.csv is written.
    """
    specs = list(specs)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InvalidParameterError(f"invalid parameter `jobs`: must be an int >= 1, got {jobs!r}")
    keep = set(keep_trajectories)
    t0 = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    try:
        journal = Journal(out).open_for_append()
    except JournalLockedError as e:
        raise EcoError(f"{out}: another sweep is writing to this folder") from e
    with journal:
        latest = journal.latest()
        seen: set[str] = set()
        pending: list[RunSpec] = []
        for s in specs:
            k = s.key
            if k in seen:
                continue
            seen.add(k)
            rec = latest.get(k)
            if rec is not None and (rec.get("status") == "ok" or not retry_failed) and not _lost_to_cluster(rec):
                continue
            pending.append(s)
        # Agent by agent in the grid's order (so that a sweep stopped part way leaves whole
        # agents for the tables), the longest runs of each agent first (balance over workers).
        agent_rank = {a: i for i, a in enumerate(dict.fromkeys(s.agent for s in pending))}
        pending.sort(key=lambda s: (agent_rank[s.agent], -s.cost))
        report = SweepReport(total=len(seen), skipped=len(seen) - len(pending))
        bar = _Bar(pending, progress, report.skipped)

        def record(spec: RunSpec, rec: dict, traj: Optional[dict]) -> None:
            journal.append(rec)
            failed = rec.get("status") != "ok"
            report.ran += 1
            report.failed += int(failed)
            if traj is not None and not failed:
                save_trajectory(out, spec, rec["summary"], traj)
            if failed:
                bar.write(f"failed: {spec}: {rec.get('error')}")
            bar.update(spec, failed)
            if on_record is not None:
                on_record(rec)

        try:
            if not pending:
                report.executor = "none"
            elif scheduler:
                report.executor = "dask"
                report.lost = _run_dask(pending, scheduler, keep, record, scheduler_timeout, bar)
            else:
                report.executor = _choose_executor(pending, executor)
                if report.executor == "threads":
                    _run_threads(pending, jobs, keep, record)
                else:
                    _run_processes(pending, jobs, keep, record)
        except KeyboardInterrupt:
            report.interrupted = True
            raise
        finally:
            bar.close()
            latest = journal.latest()
            write_runs_csv(os.path.join(out, RUNS_CSV), latest.values())
            report.failed_total = sum(1 for k in seen if latest.get(k, {}).get("status") == "failed")
            report.wall_s = time.perf_counter() - t0
    return report


def _lost_to_cluster(rec: Mapping[str, Any]) -> bool:
    """A failure journalled by an older ecotraj when a Dask worker was lost (``KilledWorker``):
    the cluster's failure, not the run's, so the run is done again."""
    return rec.get("status") == "failed" and str(rec.get("host") or "").startswith("dask:")


def _as_completed(futures) -> Iterable[cf.Future]:
    """Like ``concurrent.futures.as_completed``, but waking up twice a second: a signal
    (Ctrl-C) delivered to a worker thread only reaches Python when the main thread runs."""
    todo = set(futures)
    while todo:
        done, todo = cf.wait(todo, timeout=0.5, return_when=cf.FIRST_COMPLETED)
        yield from done


def _run_threads(pending, jobs, keep, record) -> None:
    cancel = threading.Event()
    pool = cf.ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="ecotraj-run")
    futures = {pool.submit(run_one, s, s.key in keep, cancel): s for s in pending}
    try:
        for fut in _as_completed(futures):
            spec = futures[fut]
            try:
                rec, traj = fut.result()
            except _Cancelled:
                continue
            record(spec, rec, traj)
    except BaseException:
        # Stop: queued runs are dropped, running ones abort at their next progress check.
        cancel.set()
        for f in futures:
            f.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_processes(pending, jobs, keep, record) -> None:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork of a process with threads and a Rust runtime
    pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init,
                                 initargs=(os.getpid(),))
    futures = {pool.submit(_run_one_in_process, s, s.key in keep): s for s in pending}
    try:
        for fut in _as_completed(futures):
            spec = futures[fut]
            try:
                rec, traj = fut.result()
            except cf.process.BrokenProcessPool as e:
                raise EcoError(f"a worker process died ({e}); rerun the same command to resume") from None
            record(spec, rec, traj)
    except BaseException:
        for f in futures:
            f.cancel()
        # Workers ignore SIGINT; stop the ones still busy so that the interrupt is prompt.
        for p in list(getattr(pool, "_processes", {}).values() or ()):
            try:
                p.terminate()
            except Exception:  # noqa: BLE001
                pass
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


#: How many times a run the Dask cluster lost (a killed worker) is submitted again.
DASK_RETRIES = 2
#: At most this long (s) for a scheduler's first bytes: it sends them on accepting.
PROBE_TIMEOUT = 5.0


def probe_scheduler(address: str, timeout: float) -> None:
    """Raises :class:`EcoError` unless something at ``tcp://HOST:PORT`` speaks first within
    ``timeout`` s, as a Dask scheduler does (it sends its handshake on accepting). A port that
    accepts and stays silent (the dashboard's HTTP port) made the client wait forever."""
    from urllib.parse import urlsplit

    url = urlsplit(address if "://" in address else f"tcp://{address}")
    if url.scheme != "tcp":
        return  # tls, inproc, ucx: left to the client
    try:
        host, port = url.hostname, url.port
    except ValueError:
        host, port = None, None
    if not host or port is None:
        raise EcoError(f"invalid --scheduler {address!r}: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            first = sock.recv(1)
    except socket.timeout:
        raise EcoError(f"no Dask scheduler at {address}: the port accepts connections but sent no handshake "
                       f"within {timeout:g} s (the dashboard's port?)") from None
    except OSError as e:
        raise EcoError(f"cannot reach the Dask scheduler at {address}: {e.strerror or e}") from None
    if not first:
        raise EcoError(f"no Dask scheduler at {address}: the connection was closed without a handshake")


def _run_dask(pending, scheduler, keep, record, timeout: float, bar) -> int:
    """Runs the specs on a Dask cluster; returns how many runs it lost (not recorded). A run
    that errs on the cluster never raised in ``run_one`` (which records every failure of
    its own): the cluster failed it (a killed worker, a lost connection), so it is submitted
    again up to ``DASK_RETRIES`` times and otherwise left unrecorded, never journalled as
    the run's failure."""
    from ecotraj.extras import require

    require("dask", "a Dask scheduler (--scheduler)")
    from distributed import Client, as_completed
    import logging
    import uuid

    probe_scheduler(scheduler, min(timeout, PROBE_TIMEOUT))
    # The client logs every lost connection over many lines (distributed.client has its
    # own level); the sweep says it in one.
    names = ["distributed", "tornado", "asyncio"] + [n for n in logging.root.manager.loggerDict
                                                      if n.startswith(("distributed.", "tornado."))]
    quiet = {name: logging.getLogger(name).disabled for name in names}
    for name in quiet:
        logging.getLogger(name).disabled = True
    try:
        try:
            client = Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError, ValueError) as e:
            raise EcoError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
        token = uuid.uuid4().hex[:8]
        futures: dict = {}
        attempts: dict[str, int] = {}
        lost: list = []

        def submit(s: RunSpec):
            n = attempts.get(s.key, 0)
            attempts[s.key] = n + 1
            fut = client.submit(run_one, s, s.key in keep, key=f"ecotraj-run-{s.key}-{token}-{n}", pure=False,
                                priority=int(s.cost))
            futures[fut] = s
            return fut

        try:
            done = as_completed([submit(s) for s in pending])
            for fut in done:
                spec = futures.pop(fut)
                if fut.status == "finished":
                    rec, traj = fut.result()
                    record(spec, rec, traj)
                elif fut.status == "error" and attempts[spec.key] <= DASK_RETRIES:
                    done.add(submit(spec))
                else:
                    cause = fut.exception() if fut.status == "error" else f"the scheduler lost it ({fut.status})"
                    lost.append((spec, cause))
                fut.release()
        except (OSError, TimeoutError) as e:  # the scheduler went away (CommClosedError is an OSError)
            lost.extend((s, e) for s in futures.values())
        except BaseException:
            try:
                client.cancel(list(futures))
            except Exception:  # noqa: BLE001 (stopping anyway)
                pass
            raise
        finally:
            try:
                client.close(timeout=2)
            except Exception:  # noqa: BLE001 (a lost scheduler cannot be told goodbye)
                pass
        if lost:
            spec, cause = lost[0]
            bar.write(f"ecotraj: the Dask cluster lost {len(lost)} runs (first: {spec}: "
                      f"{type(cause).__name__ if isinstance(cause, BaseException) else ''} "
                      f"{' '.join(str(cause).split())[:200]}); they are not recorded")
        return len(lost)
    finally:
        for name, disabled in quiet.items():
            logging.getLogger(name).disabled = disabled


# -- the clairvoyant bound per scenario ----------------------------------------------------

#: The bounds' journal in a sweep's folder (same loss-free format as ``runs.jsonl``).
BOUNDS = "bounds.jsonl"


@dataclass(frozen=True)
class BoundSpec:
    """The inputs of one scenario's bound (``ecotraj.optimum.optimum``): the least fuel any
    controller can use on (vehicle, cycle, road, window) under the closed loop's limits of
    ``preset`` (the ``sqp`` band 10..110 m for every agent of the scenario)."""

    vehicle: str
    cycle: str
    road: str
    start_s: float
    end_s: float
    dt_s: float
    d_init: float
    preset: str = "sqp"
    objective: str = "fuel"
    regularisation: float = 1e-2

    def inputs(self) -> dict:
        """What identifies the bound, as plain data (its record in bounds.jsonl)."""
        return dataclasses.asdict(self)

    @property
    def key(self) -> str:
        """The bound's journal key: a digest of its inputs, never equal to a run's key."""
        return run_key({"kind": "bound", **self.inputs()})


def bound_spec(spec: RunSpec) -> BoundSpec:
    """The bound a run is measured against (one per scenario, whatever the planner)."""
    return BoundSpec(spec.vehicle, spec.cycle, spec.road, spec.start_s, spec.end_s, spec.dt_s, spec.d_init)


@dataclass
class BoundsReport:
    """What :func:`run_bounds` did: ``total`` scenarios, ``skipped`` (already journalled),
    ``ran`` now, of those ``failed`` (an error, or the SQP not converged)."""

    total: int = 0
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    wall_s: float = 0.0


def _bound_record(b: BoundSpec) -> dict:
    from ecotraj.optimum import optimum

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"key": b.key, "kind": "bound", "inputs": b.inputs()}
    try:
        r = optimum(b.vehicle, b.cycle, b.road, objective=b.objective, dt=b.dt_s, start=b.start_s, end=b.end_s,
                    preset=b.preset, d_init=b.d_init, regularisation=b.regularisation)
    except Exception as e:  # noqa: BLE001 (recorded, never fatal to the sweep)
        rec.update(status="failed", summary=None, error=f"{type(e).__name__}: {' '.join(str(e).split())}")
        rec["wall_s"] = time.perf_counter() - t0
        rec["finished_at"] = _now()
        return rec
    return _bound_from(b, r, time.perf_counter() - t0)


def _bound_from(b: BoundSpec, r: Any, wall_s: float) -> dict:
    """The bound record of an optimum's result."""
    sm = r.summary
    rec: dict[str, Any] = {"key": b.key, "kind": "bound", "inputs": b.inputs()}
    rec["summary"] = {k: sm.get(k) for k in ("l_per_100km", "fuel_ml", "distance_m", "status", "iterations",
                                              "qp_solves", "kkt_residual", "solve_s")}
    # Only a converged optimum is a bound; the last iterate of a stalled one is not.
    rec["status"] = "ok" if sm.get("status") == "converged" else "failed"
    rec["error"] = None if rec["status"] == "ok" else f"optimum {sm.get('status')} (KKT {sm.get('kkt_residual')!r})"
    rec["wall_s"] = wall_s
    rec["finished_at"] = _now()
    return rec


def run_bounds(specs: Iterable[RunSpec], out: str, retry_failed: bool = False,
               on_record: Optional[Callable[[dict], Any]] = None) -> BoundsReport:
    """Computes the bound of each distinct scenario of ``specs`` not yet in ``out``'s bounds
    journal (``bounds.jsonl``), one after the other (each is one large sparse solve), and
    journals each as it ends; a failed bound is recorded (``--retry-failed`` redoes it)."""
    t0 = time.perf_counter()
    todo = list(dict.fromkeys(bound_spec(s) for s in specs))
    os.makedirs(out, exist_ok=True)
    try:
        journal = Journal(out, BOUNDS).open_for_append()
    except JournalLockedError as e:
        raise EcoError(f"{out}: another sweep is writing to this folder") from e
    report = BoundsReport(total=len(todo))
    with journal:
        latest = journal.latest()
        for b in todo:
            rec = latest.get(b.key)
            if rec is not None and (rec.get("status") == "ok" or not retry_failed):
                report.skipped += 1
                continue
            try:
                rec = _bound_record(b)
            except KeyboardInterrupt as e:
                # A bound that had just converged as Ctrl-C came is kept; an interrupted one
                # (no bound) is computed again by the next sweep.
                kept = getattr(e, "result", None)
                if kept is not None and kept.summary.get("status") == "converged":
                    journal.append(_bound_from(b, kept, 0.0))
                raise
            journal.append(rec)
            report.ran += 1
            report.failed += int(rec["status"] != "ok")
            if on_record is not None:
                on_record(rec)
    report.wall_s = time.perf_counter() - t0
    return report


def bounds_for(specs: Iterable[RunSpec], out: str) -> dict[str, dict]:
    """Run key -> the latest bound record of its scenario (runs without one are left out)."""
    latest = Journal(out, BOUNDS).latest()
    out_map = {}
    for s in specs:
        rec = latest.get(bound_spec(s).key)
        if rec is not None:
            out_map[s.key] = rec
    return out_map
