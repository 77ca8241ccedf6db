"""Several planners on one scenario: the same vehicle, cycle window, road and horizon, run one
after another in the Rust closed loop, side by side in one table, one JSON object and one
figure (the paper's Fig. 3 with every planner overlaid).

>>> from ecotraj.compare import compare
>>> c = compare("truck", "HWFET", "steep", planners=("qp", "sqp", "nlp"), start=100, end=160)
>>> print(c.table())                                      # doctest: +SKIP
>>> c.plot("fig.png"); c.to_json()                        # doctest: +SKIP

Savings are in L/100km (fuel per distance, as the leader comparison of every run): against
the leader, and against the baseline planner (``qp`` when it is among the planners).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Sequence, Union

from ecotraj._core import Cycle, InvalidParameterError
from ecotraj.simulation import SimulationResult, _json_safe, load_cycle, resolve_planner, simulate

__all__ = ["Comparison", "compare", "parse_planners"]

#: The planner the others are measured against when it is among them.
BASELINE = "qp"

#: Progress callback: ``progress(done_steps, total_steps, planner)`` over all the runs.
Progress = Callable[[int, int, str], Any]


def _planner_name(planner: Any) -> str:
    if isinstance(planner, str):
        return planner
    name = getattr(planner, "name", None)
    return name if isinstance(name, str) and name else type(planner).__name__


def parse_planners(text: str) -> list[str]:
    """``"qp,sqp,nlp"`` -> ``["qp", "sqp", "nlp"]``; rejects empty and repeated names."""
    names = [p.strip() for p in str(text).split(",")]
    if not names or any(not n for n in names):
        raise InvalidParameterError(f"invalid parameter `planners`: expected a comma-separated list of names, got {text!r}")
    return names


def _saving(reference: float, value: float) -> float:
    if not (math.isfinite(reference) and math.isfinite(value)) or reference == 0:
        return math.nan
    return 100.0 * (reference - value) / reference


@dataclass(frozen=True)
class Comparison:
    """The runs of several planners on one scenario (in the order they were given).

    ``results``: planner name -> :class:`~ecotraj.simulation.SimulationResult`;
    ``wall_s``: planner name -> wall-clock seconds of its run (Python included);
    ``baseline``: the planner of the "vs" column (``qp``), or None if it did not run.
    """

    results: dict
    wall_s: dict = field(default_factory=dict)
    baseline: Optional[str] = BASELINE

    @property
    def planners(self) -> list[str]:
        """The planners' labels, in the order they ran."""
        return list(self.results)

    @property
    def first(self) -> SimulationResult:
        """The first planner's run (the baseline of the savings)."""
        return next(iter(self.results.values()))

    def savings(self, planner: str) -> dict:
        """``vs_leader_pct`` and ``vs_baseline_pct`` (NaN without a baseline): fuel saved in
        L/100km, in per cent of the leader's / the baseline planner's."""
        ego = self.results[planner].summary["ego"]
        leader = self.first.summary["leader"]
        out = {"vs_leader_pct": _saving(leader["l_per_100km"], ego["l_per_100km"]), "vs_baseline_pct": math.nan}
        if self.baseline in self.results:
            out["vs_baseline_pct"] = _saving(self.results[self.baseline].summary["ego"]["l_per_100km"], ego["l_per_100km"])
        return out

    def to_dict(self) -> dict:
        """One JSON-ready object: the scenario, the leader, and per planner its metrics
        (the ``ego`` block of a run's summary), savings, settings and wall time."""
        s = self.first.summary
        runs = {}
        for name, r in self.results.items():
            sv = self.savings(name)
            runs[name] = {
                "ego": r.summary["ego"],
                "saving_vs_leader_pct": sv["vs_leader_pct"],
                f"saving_vs_{self.baseline}_pct" if self.baseline else "saving_vs_baseline_pct": sv["vs_baseline_pct"],
                "settings": r.summary.get("settings", {}),
                "wall_s": self.wall_s.get(name, math.nan),
            }
        out = {
            "vehicle": s["vehicle"],
            "cycle": s["cycle"],
            "road": s["road"],
            "horizon_s": s["horizon_s"],
            "slope_prediction": s["slope_prediction"],
            "window_s": s.get("window_s"),
            "default_window_s": _default_window(self.first),
            "stages": s.get("stages"),
            "dt_s": s.get("dt_s"),
            "planners": self.planners,
            "baseline": self.baseline if self.baseline in self.results else None,
            "leader": s["leader"],
            "runs": runs,
        }
        return _json_safe(out)

    def to_json(self, indent: Optional[int] = None) -> str:
        """Every run's summary as one JSON object (non-finite numbers become null)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def table(self) -> str:
        """The readable report: scenario, settings, then one column per planner."""
        return format_comparison(self)

    def plot(self, path: Optional[Union[str, "os.PathLike[str]"]] = None, **kwargs: Any):
        """The paper's Fig. 3 with every planner overlaid (see :func:`ecotraj.plots.plot_runs`)."""
        from ecotraj.plots import plot_runs

        return plot_runs(list(self.results.values()), path, labels=self.planners, **kwargs)


def _default_window(result: SimulationResult) -> Optional[list]:
    c = result.cycle
    if isinstance(c, Cycle) and c.is_standard:
        return [float(x) for x in c.default_window]
    return None


def compare(
    vehicle: Any = "truck",
    cycle: Any = "HWFET",
    road: Any = "steep",
    planners: Union[str, Sequence[Any]] = ("qp", "sqp", "nlp"),
    horizon: float = 5.0,
    slope_prediction: bool = True,
    start: Optional[float] = None,
    end: Optional[float] = None,
    *,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Comparison:
    """Runs each planner on the same scenario (see :func:`ecotraj.simulate` for the
    arguments) and returns a :class:`Comparison`.

    ``planners``: names (``"qp,sqp,nlp"`` or a sequence) or planner objects; each runs with
    its own settings preset unless ``preset`` or ``w1 ... d_max`` are given, which then apply
    to every planner. Every name is checked before the first run. ``progress(done, total,
    planner)`` reports the steps over all runs.
    """
    if isinstance(planners, str):
        planners = parse_planners(planners)
    planners = list(planners)
    if not planners:
        raise InvalidParameterError("invalid parameter `planners`: needs at least one planner")
    names = [_planner_name(p) for p in planners]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidParameterError(f"invalid parameter `planners`: {', '.join(dup)} given twice")
    for p in planners:  # unknown names and bad objects fail before any run
        resolve_planner(p)
    cyc = load_cycle(cycle)

    results: dict = {}
    wall: dict = {}
    total = [0]
    for k, (name, planner) in enumerate(zip(names, planners)):
        callback = None
        if progress is not None:
            def callback(step: int, steps: int, _k: int = k, _name: str = name) -> None:
                if total[0] == 0:
                    total[0] = steps * len(names)
                progress(min(_k * steps + step, total[0]), total[0], _name)

        t0 = time.perf_counter()
        r = simulate(vehicle, cyc, road, planner=planner, horizon=horizon, slope_prediction=slope_prediction,
                     start=start, end=end, progress=callback, **settings)
        wall[name] = time.perf_counter() - t0
        results[name] = r
    return Comparison(results=results, wall_s=wall, baseline=BASELINE if BASELINE in results else None)


# ---------------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------------


def _fmt(x: Any, digits: int) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, int) and not isinstance(x, bool):
        return f"{x:,}"
    return f"{x:,.{digits}f}"


def _settings_line(name: str, st: Mapping[str, Any]) -> str:
    if not st:
        return name
    cost = st.get("terminal_cost", "none")
    return (f"{name}: w1 {st['w1']:g}, w2 {st['w2']:g}, w3 {st['w3']:g}, "
            f"band {st['d_min']:g}..{st['d_max']:g} m" + (f", terminal cost {cost}" if cost != "none" else ""))


def window_note(c: Comparison) -> str:
    """``HWFET (100..400 s, a window of the paper's 12..750 s)`` or ``HWFET (12..750 s)``."""
    s = c.first.summary
    ts, te = s["window_s"]
    default = _default_window(c.first)
    if default is not None and (abs(default[0] - ts) > 1e-9 or abs(default[1] - te) > 1e-9):
        return f"{s['cycle']} ({ts:g}..{te:g} s, a window of the paper's {default[0]:g}..{default[1]:g} s)"
    return f"{s['cycle']} ({ts:g}..{te:g} s)"


def format_comparison(c: Comparison) -> str:
    s = c.first.summary
    names = c.planners
    width = max(14, *(len(n) + 2 for n in names))
    lines = [
        f"{s['vehicle']} following {window_note(c)} on {s['road']} road; horizon {s['horizon_s']:g} s "
        f"({s.get('stages', '?')} stages), slope prediction {'on' if s['slope_prediction'] else 'off'}",
    ]
    # Settings, grouped by equal settings.
    groups: dict = {}
    for n in names:
        st = c.results[n].summary.get("settings", {})
        key = json.dumps({k: st.get(k) for k in ("w1", "w2", "w3", "d_min", "d_max")}, sort_keys=True)
        groups.setdefault(key, []).append(n)
    parts = [_settings_line(", ".join(ns), c.results[ns[0]].summary.get("settings", {})) for ns in groups.values()]
    lines.append("settings " + "; ".join(parts))
    lines.append("")
    lines.append(f"{'':22}{'leader':>{width}}" + "".join(f"{n:>{width}}" for n in names))
    leader = s["leader"]
    ego = {n: c.results[n].summary["ego"] for n in names}
    sav = {n: c.savings(n) for n in names}

    def row(label: str, lead: Any, values: Sequence[Any]) -> None:
        lines.append(f"{label:22}{lead:>{width}}" + "".join(f"{v:>{width}}" for v in values))

    for label, key, d in (("distance (m)", "distance_m", 1), ("fuel (ml)", "fuel_ml", 1),
                          ("L/100km", "l_per_100km", 4), ("mean speed (m/s)", "mean_speed_m_s", 3)):
        row(label, _fmt(leader[key], d), [_fmt(ego[n][key], d) for n in names])
    row("saved vs leader (%)", "", [_fmt(sav[n]["vs_leader_pct"], 2) for n in names])
    if c.baseline:
        row(f"saved vs {c.baseline} (%)", "", [_fmt(sav[n]["vs_baseline_pct"], 2) for n in names])
    row("min gap (m)", "", [_fmt(ego[n]["min_gap_m"], 2) for n in names])
    row("ACC violations", "", [f"{ego[n]['acc_violations']} ({_fmt(ego[n]['max_acc_violation_m'], 3)} m)" for n in names])
    row("max jerk (m/s^3)", "", [_fmt(ego[n]["max_jerk_m_s3"], 3) for n in names])
    row("RMS accel (m/s^2)", "", [_fmt(ego[n]["rms_accel_m_s2"], 3) for n in names])
    row("failures / softened", "", [f"{ego[n]['planner_failures']} / {ego[n].get('softened_plans', 0)}" for n in names])
    row("iterations/step", "", [_fmt(ego[n]["iterations_mean"], 2) for n in names])
    row("solve p50 (ms)", "", [_fmt(ego[n]["solve_ms"]["p50"], 3) for n in names])
    row("solve p95 (ms)", "", [_fmt(ego[n]["solve_ms"]["p95"], 3) for n in names])
    row("run wall time (s)", "", [_fmt(c.wall_s.get(n), 1) for n in names])
    return "\n".join(lines) + "\n"
