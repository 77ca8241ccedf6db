"""The gap to the clairvoyant optimum, decomposed: what a receding-horizon planner loses, and
to what.

For one scenario (vehicle, cycle window, road) and one planner, from the bound upwards:

1. ``bound``: the fuel optimum of the whole window with the leader known (``ecotraj optimum``);
2. ``objective``: the whole-window optimum of the planner's own objective (its weights, the
   leader known): what the objective costs against pure fuel;
3. ``preview H``: the planner in the closed loop with a perfect preview of the leader over its
   horizon (``forecast="preview"``, non-causal, as V2V would give it), at each horizon H: what
   the horizon costs (the information beyond it);
4. ``as run``: the planner with its forecast at its horizon: what the forecast costs.

Each row gives its L/100km and how far above the bound's it lies (%, as ``ecotraj table``'s
``above bound`` column), its fuel and distance, with the ACC violations,
emergency steps and RMS acceleration of the run, so that no saving is bought with safety or
comfort. The optimum rows are solved under the planners' softened band (the violations they
report are those of the optimum itself). The bound is on fuel (ml): no run that keeps the band
uses less. Its L/100km is not a bound: a row that ends the window further ahead (more
distance) may lie below it on a short window.

:func:`decompose_grid` runs the decomposition over a grid of scenarios into a folder (one
JSON file a scenario, kept as it finishes, so that a stopped grid resumes), and
:func:`summed` sums its rows per vehicle: the fuel and distances summed, each row's
``above bound`` from the summed fuel over the summed distance against the bounds' (as
``ecotraj table`` sums an agent), the steps summed and the RMS acceleration weighted by each
window's duration.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, fields
from typing import Any, Optional, Sequence

from ecotraj import _core
from ecotraj._core import InvalidParameterError
from ecotraj.simulation import _json_safe, load_cycle

__all__ = ["GapRow", "PREVIEW_HORIZONS", "as_dicts", "decompose", "decompose_grid", "markdown", "summed"]

#: The horizons of the perfect-preview rows (s).
PREVIEW_HORIZONS = (5.0, 10.0, 20.0, 50.0)


@dataclass
class GapRow:
    """One row of the decomposition."""

    #: ``bound``, ``objective``, ``preview`` or ``as run``.
    kind: str
    label: str
    l_per_100km: float
    above_bound_pct: float
    fuel_ml: float
    #: Distance driven (m): a run that ends further behind the leader drove less of it.
    distance_m: float
    horizon_s: Optional[float]
    forecast: Optional[str]
    causal: bool
    acc_violations: int
    emergency_steps: int
    rms_accel_m_s2: float
    status: str
    #: The window's duration (s).
    duration_s: float = float("nan")


def _pct(x: float, bound: float) -> float:
    return 100.0 * (x - bound) / bound


def decompose(vehicle: Any = "truck", cycle: Any = "HWFET", road: Any = "flat", planner: str = "sqp", *,
              horizon: float = 5.0, forecast: Optional[str] = None, terminal_cost: Optional[str] = None,
              preset: Optional[str] = None,
              start: Optional[float] = None, end: Optional[float] = None, dt: float = 0.1,
              preview_horizons: Sequence[float] = PREVIEW_HORIZONS, progress: Any = None) -> list[GapRow]:
    """The decomposition's rows for one planner on one scenario (see the module docs).

    ``forecast`` (default the preset's, constant acceleration) and ``horizon`` are those of
    the ``as run`` row; ``terminal_cost`` (default none) that of the preview and ``as run`` rows;
    ``preset`` is the planner's (default its own). ``progress(label)`` is
    told before each solve."""
    import ecotraj
    from ecotraj.optimum import optimum

    preset = preset or _core.default_preset(planner, False)
    c = load_cycle(cycle)
    if start is None or end is None:
        ws, we = c.default_window
        start = ws if start is None else start
        end = we if end is None else end
    ts, te = float(start), float(end)

    def say(label: str) -> None:
        if progress is not None:
            progress(label)

    rows: list[GapRow] = []

    def optimum_row(kind: str, label: str, objective: str) -> GapRow:
        say(label)
        r = optimum(vehicle, c, road, objective=objective, preset=preset, start=ts, end=te, dt=dt)
        s = r.summary
        e = s["ego"]
        return GapRow(kind, label, s["l_per_100km"], float("nan"), s["fuel_ml"], s["distance_m"], None, None, False,
                      int(e["acc_violations"]), 0, float(e["rms_accel_m_s2"]), s["status"])

    bound = optimum_row("bound", "fuel bound (leader known)", "fuel")
    rows.append(bound)
    rows.append(optimum_row("objective", f"optimum of {planner}'s objective (leader known)", "mpc"))

    def run_row(kind: str, label: str, h: float, fc: Optional[str]) -> GapRow:
        say(label)
        r = ecotraj.simulate(vehicle, c, road, planner=planner, horizon=h, preset=preset, forecast=fc, start=ts,
                             end=te, dt=dt, terminal_cost=terminal_cost)
        s, e = r.summary, r.summary["ego"]
        failures = int(e.get("planner_failures") or 0)
        return GapRow(kind, label, e["l_per_100km"], float("nan"), e["fuel_ml"], e["distance_m"], h,
                      s["settings"]["forecast"],
                      bool(s["settings"]["forecast_causal"]), int(e["acc_violations"]), int(e["emergency_steps"]),
                      float(e["rms_accel_m_s2"]), "ok" if failures == 0 else f"{failures} planner failures")

    for h in preview_horizons:
        rows.append(run_row("preview", f"{planner} with perfect preview, H = {h:g} s", float(h), "preview"))
    as_run = run_row("as run", "", float(horizon), forecast)
    tc = "" if terminal_cost in (None, "none") else f", terminal cost {terminal_cost}"
    as_run.label = f"{planner} as run ({as_run.forecast}{tc}), H = {horizon:g} s"
    rows.append(as_run)
    for r in rows:
        r.above_bound_pct = _pct(r.l_per_100km, bound.l_per_100km)
        r.duration_s = te - ts
    return rows


def _name(x: Any) -> str:
    """A scenario part's name in a file name: a bundled name, or a path's stem."""
    text = str(getattr(x, "name", x))
    return os.path.splitext(os.path.basename(text))[0]


#: The fields JSON writes as null when NaN.
_FLOATS = ("l_per_100km", "above_bound_pct", "fuel_ml", "distance_m", "rms_accel_m_s2", "duration_s")


def _row_from_json(d: dict) -> GapRow:
    known = {f.name for f in fields(GapRow)}
    row: dict[str, Any] = {k: x for k, x in d.items() if k in known}
    for k in _FLOATS:
        if row.get(k) is None:
            row[k] = float("nan")
    return GapRow(**row)


def decompose_grid(vehicles: Sequence[Any], cycles: Sequence[Any], roads: Sequence[Any], planner: str = "sqp", *,
                   out: str, jobs: int = 1, progress: Any = None,
                   **settings: Any) -> dict[tuple[str, str, str], list[GapRow]]:
    """:func:`decompose` on every (vehicle, cycle, road) of the grid, ``settings`` its keyword
    arguments (``horizon``, ``forecast``, ...), ``jobs`` scenarios at a time. Each scenario's
    rows are written to ``out/VEHICLE_CYCLE_ROAD.json`` as it finishes, and a scenario whose
    file is there is read instead of solved. A file made with other settings is an
    InvalidParameterError naming it. ``progress(scenario)`` is told as each one starts."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InvalidParameterError(f"invalid parameter `jobs`: must be an int >= 1, got {jobs!r}")
    os.makedirs(out, exist_ok=True)
    # As JSON reads it back, so that a resumed grid compares like with like.
    inputs = json.loads(json.dumps(_json_safe({"planner": planner, **{k: settings[k] for k in sorted(settings)}})))
    scenarios = [(v, c, r) for v in vehicles for c in cycles for r in roads]

    def one(scenario: tuple[Any, Any, Any], name: tuple[str, str, str]) -> list[GapRow]:
        path = os.path.join(out, "_".join(name) + ".json")
        if os.path.exists(path):
            with open(path) as f:
                kept = json.load(f)
            if kept.get("inputs") != inputs:
                raise InvalidParameterError(f"invalid parameter `out`: {path} holds a decomposition with other "
                                            f"settings ({kept.get('inputs')}, not {inputs})")
            return [_row_from_json(r) for r in kept["rows"]]
        if progress is not None:
            progress(scenario)
        rows = decompose(*scenario, planner, **settings)
        record = {"vehicle": name[0], "cycle": name[1], "road": name[2], "inputs": inputs, "rows": as_dicts(rows)}
        with open(path + ".tmp", "w") as f:
            f.write(json.dumps(_json_safe(record), allow_nan=False) + "\n")
        os.replace(path + ".tmp", path)
        return rows

    names = [(_name(v), _name(c), _name(r)) for v, c, r in scenarios]
    if len(set(names)) < len(names):
        raise InvalidParameterError(f"invalid parameter `out`: two scenarios of the grid share a file name ({names})")
    if jobs == 1:  # in this thread, so that Ctrl-C stops the solve at once
        return dict(zip(names, map(one, scenarios, names)))
    with ThreadPoolExecutor(jobs) as pool:
        return dict(zip(names, pool.map(one, scenarios, names)))


def summed(grid: dict[tuple[str, str, str], list[GapRow]]) -> dict[str, list[GapRow]]:
    """The rows of :func:`decompose_grid` summed per vehicle (see the module docs)."""
    out: dict[str, list[GapRow]] = {}
    for vehicle in dict.fromkeys(k[0] for k in grid):
        parts = [rows for k, rows in grid.items() if k[0] == vehicle]
        total = []
        for same in zip(*parts):
            fuel, dist = sum(r.fuel_ml for r in same), sum(r.distance_m for r in same)
            time = sum(r.duration_s for r in same)
            rms = (sum(r.rms_accel_m_s2 ** 2 * r.duration_s for r in same) / time) ** 0.5
            status = "ok" if all(r.status in ("ok", "converged") for r in same) else "; ".join(
                sorted({r.status for r in same if r.status not in ("ok", "converged")}))
            first = same[0]
            total.append(GapRow(first.kind, first.label, 100.0 * fuel / dist, float("nan"), fuel, dist,
                                first.horizon_s, first.forecast, first.causal, sum(r.acc_violations for r in same),
                                sum(r.emergency_steps for r in same), rms, status, time))
        for r in total:
            r.above_bound_pct = _pct(r.l_per_100km, total[0].l_per_100km)
        out[vehicle] = total
    return out


def as_dicts(rows: Sequence[GapRow]) -> list[dict]:
    """The rows as plain data (JSON)."""
    return [asdict(r) for r in rows]


def markdown(rows: Sequence[GapRow]) -> str:
    """The rows as a markdown table."""
    out = ["| row | L/100km | above bound (%) | distance (m) | ACC violations | emergency steps | RMS accel (m/s^2) "
           "| status |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        tag = "" if r.causal or r.kind in ("bound", "objective") else " (non-causal)"
        out.append(f"| {r.label}{tag} | {r.l_per_100km:.4f} | {r.above_bound_pct:+.2f} | {r.distance_m:.1f} | "
                   f"{r.acc_violations} | "
                   f"{r.emergency_steps} | {r.rms_accel_m_s2:.3f} | {r.status} |")
    return "\n".join(out) + "\n"
