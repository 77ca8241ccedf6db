"""Solve-latency benchmark of the planners on the very same horizon problems.

:func:`bench` records a closed loop's horizon problems once (the ``sqp`` planner's loop, every
step), then solves that sequence with each planner in order with one planner object, warm as
in the closed loop, and summarises the solve times (median, p95, p99, max), the iterations,
each planner's ratio to the fastest and whether all reached the same objective (the largest
relative difference of a plan's objective against the SQP's on the same problem).

The Rust planners (``qp``, ``sqp``) are timed in Rust around each ``plan`` call, without
Python overhead (``ecotraj._core.solve_sequence``, GIL released). The CasADi NLP planners are
timed in Python around ``NlpPlanner.plan()`` (the solver call plus packing and unpacking the
problem; the solver call alone is kept as ``solver_ms``).

Planner names: ``qp``, ``sqp`` (Rust); ``nlp-paper`` (IPOPT in the paper's configuration, the
paper's NLP agent), ``nlp-tuned`` (IPOPT tuned: primal-dual warm start, small initial barrier;
also ``nlp``, the same planner as ``ecotraj simulate --planner nlp``) and ``nlp-fatrop``
(CasADi's fatrop). Timings on a shared machine are noisy: compare planners measured in one
run, quote medians and ratios.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from ecotraj import _core
from ecotraj._core import EcoError, InvalidParameterError, UnknownNameError

#: Rust planners, by their registry name.
RUST_PLANNERS = ("qp", "sqp")
#: The Rust planners through the stateful handle ``ecotraj.Planner``, timed in Python around
#: ``Planner.plan(problem)`` (dict in, dict out): what a host loop such as SUMO pays a step.
HANDLE_PLANNERS = {"qp-handle": "qp", "sqp-handle": "sqp"}
#: NLP planners: bench name -> NlpPlanner configuration.
NLP_PLANNERS = {"nlp": "tuned", "nlp-paper": "paper", "nlp-tuned": "tuned", "nlp-fatrop": "fatrop"}
#: What each planner is, for the table.
DESCRIPTIONS = {
    "qp": "Rust QP (model-agnostic: its own problem)",
    "sqp": "Rust SQP on Clarabel",
    "qp-handle": "ecotraj.Planner('qp').plan, timed in Python",
    "sqp-handle": "ecotraj.Planner('sqp').plan, timed in Python",
    "nlp": "IPOPT tuned (warm primal-dual)",
    "nlp-paper": "IPOPT, the paper's configuration",
    "nlp-tuned": "IPOPT tuned (warm primal-dual)",
    "nlp-fatrop": "fatrop (CasADi)",
}
RUST_OR_HANDLE = RUST_PLANNERS + tuple(HANDLE_PLANNERS)
DEFAULT_PLANNERS = "qp,sqp,nlp-paper,nlp-tuned,nlp-fatrop"
#: The planner whose objective the others are compared with.
REFERENCE = "sqp"
#: Relative objective difference up to which two planners "reached the same objective"
#: (the parity tolerance of tests/python/test_parity.py).
SAME_OBJECTIVE_RTOL = 1e-6


def parse_planners(text: Union[str, Sequence[str]]) -> list:
    """``"qp,sqp,nlp"`` -> ``["qp", "sqp", "nlp"]``; rejects unknown, empty and repeated names
    (``nlp`` and ``nlp-tuned`` are the same planner)."""
    names = [p.strip() for p in (text.split(",") if isinstance(text, str) else text)]
    if not names or any(not n for n in names):
        raise InvalidParameterError(f"invalid parameter `planners`: expected a comma-separated list of names, got {text!r}")
    known = list(RUST_PLANNERS) + list(HANDLE_PLANNERS) + list(NLP_PLANNERS)
    seen: dict = {}
    for n in names:
        if n not in known:
            err = UnknownNameError(f"unknown planner `{n}` (known: {', '.join(known)})")
            err.kind, err.name, err.known = "planner", n, ", ".join(known)
            raise err
        key = NLP_PLANNERS.get(n, n)
        if key in seen:
            raise InvalidParameterError(f"invalid parameter `planners`: `{n}` repeats `{seen[key]}`")
        seen[key] = n
    return names


def parse_horizons(text: Union[str, float, Sequence[float]]) -> list:
    """``"5,10"`` -> ``[5.0, 10.0]`` (seconds); each positive, none repeated."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        items: list = [text]
    elif isinstance(text, str):
        items = [t.strip() for t in text.split(",")]
    elif isinstance(text, bool):
        raise InvalidParameterError(f"invalid parameter `horizons`: expected seconds like 5,10, got {text!r}")
    else:
        items = list(text)
    out = []
    for t in items:
        try:
            h = float(t)
        except (TypeError, ValueError):
            raise InvalidParameterError(f"invalid parameter `horizons`: expected seconds like 5,10, got {text!r}") from None
        if not (math.isfinite(h) and h > 0):
            raise InvalidParameterError(f"invalid parameter `horizons`: each horizon must be a positive number of seconds, got {t!r}")
        if h in out:
            raise InvalidParameterError(f"invalid parameter `horizons`: {t} is repeated")
        out.append(h)
    if not out:
        raise InvalidParameterError("invalid parameter `horizons`: at least one horizon is needed")
    return out


def record_problems(vehicle: Any = "truck", cycle: Any = "HWFET", road: Any = "steep", *, horizon: float = 5.0,
                    steps: int = 300, start: Optional[float] = None, **settings: Any) -> list:
    """``steps`` consecutive horizon problems (protocol dicts) of the ``sqp`` closed loop from
    ``start`` (default: the cycle's default window start)."""
    from ecotraj.simulation import load_cycle, simulate

    c = load_cycle(cycle)
    dt = float(settings.get("dt", 0.1))
    if start is None:
        start = c.default_window[0]
    end = float(start) + (steps + 0.5) * dt
    r = simulate(vehicle, c, road, "sqp", horizon=horizon, start=start, end=end, record_problems_every=1, **settings)
    problems = list(r.problems)[:steps]
    if len(problems) < steps:
        raise InvalidParameterError(
            f"invalid parameter `steps`: the cycle has only {len(problems)} steps from {start:g} s, asked for {steps}"
        )
    return problems


def solve_rust(name: str, problems: Sequence[Mapping[str, Any]]) -> dict:
    """A Rust planner over the sequence, timed in Rust (see ``_core.solve_sequence``)."""
    out = dict(_core.solve_sequence(name, list(problems)))
    out["status"] = np.asarray(out["status"], dtype=str)
    out["solver_ms"] = out["solve_ms"]
    return out


def solve_handle(name: str, problems: Sequence[Mapping[str, Any]]) -> dict:
    """A Rust planner through ``ecotraj.Planner`` over the sequence, each ``plan(problem)``
    call timed in Python (the dict conversions included), warm as in the closed loop."""
    planner = _core.Planner(name, horizon=1.0)
    k = len(problems)
    res: dict = {key: np.full(k, np.nan) for key in ("solve_ms", "objective", "kkt_residual", "gap_violation")}
    for key in ("iterations", "qp_iterations", "qp_solves"):
        res[key] = np.zeros(k, dtype=np.uint32)
    status = []
    for i, p in enumerate(problems):
        t0 = time.perf_counter()
        r = planner.plan(p)
        res["solve_ms"][i] = (time.perf_counter() - t0) * 1e3
        for key in ("objective", "kkt_residual", "gap_violation", "iterations", "qp_iterations", "qp_solves"):
            res[key][i] = r[key]
        status.append(r["status"])
    res["status"] = np.asarray(status, dtype=str)
    res["solver_ms"] = res["solve_ms"]
    return res


def solve_nlp(config: str, problems: Sequence[Mapping[str, Any]], *, name: Optional[str] = None,
              progress: Optional[Callable[[int, int], Any]] = None) -> dict:
    """An NLP planner (``NlpPlanner(config)``) over the sequence, timed around ``plan()``; the
    solver builds before the first timed solve (outside the timing)."""
    from ecotraj.extras import require

    require("nlp", f"planner `{name or config}`")
    try:
        from ecotraj.nlp import NlpPlanner, fatrop_available  # noqa: PLC0415 (CasADi only when asked for)
    except ModuleNotFoundError as e:
        raise EcoError(f"planner `{name or config}` needs the Python package `{e.name}` (pip install {e.name})") from None
    if config == "fatrop" and not fatrop_available():
        raise EcoError(f"planner `{name or 'nlp-fatrop'}` is not available: this CasADi build has no fatrop solver")
    planner = NlpPlanner(config=config)
    k = len(problems)
    res = {
        "solve_ms": np.full(k, np.nan), "solver_ms": np.full(k, np.nan), "iterations": np.zeros(k, dtype=np.uint32),
        "qp_iterations": np.zeros(k, dtype=np.uint32), "qp_solves": np.zeros(k, dtype=np.uint32), "objective": np.full(k, np.nan),
        "kkt_residual": np.full(k, np.nan), "gap_violation": np.full(k, np.nan), "status": np.empty(k, dtype=object),
    }
    if k:
        planner.build(int(problems[0]["stages"]))
    planner.reset()
    for i, p in enumerate(problems):
        t0 = time.perf_counter()
        r = planner.plan(p)
        res["solve_ms"][i] = (time.perf_counter() - t0) * 1e3
        res["solver_ms"][i] = float(r.get("solve_seconds", math.nan)) * 1e3
        res["iterations"][i] = int(r.get("iterations", 0))
        res["objective"][i] = float(r.get("objective", math.nan))
        res["kkt_residual"][i] = float(r.get("kkt_residual", math.nan))
        res["gap_violation"][i] = float(r.get("gap_violation", math.nan))
        res["status"][i] = str(r["status"])
        if progress is not None and (i + 1) % 25 == 0:
            progress(i + 1, k)
    res["status"] = res["status"].astype(str)
    return res


def _rel_diff_max(objective: np.ndarray, reference: np.ndarray, usable: np.ndarray) -> float:
    """max |f - f_ref| / max(|f_ref|, 1e-12) over the problems both solved."""
    if not usable.any():
        return math.nan
    f, r = objective[usable], reference[usable]
    return float(np.max(np.abs(f - r) / np.maximum(np.abs(r), 1e-12)))


@dataclass
class PlannerBench:
    """One planner's solves of one horizon's recorded sequence and their summary."""

    planner: str
    horizon_s: float
    stages: int
    raw: dict
    #: ``"rust"`` (timed in Rust, no Python) or ``"python"`` (around ``plan()``).
    timed_in: str
    objective_rel_diff_max: float = math.nan
    ratio_to_fastest: float = math.nan

    @property
    def solve_ms(self) -> np.ndarray:
        """The solve time of each problem (ms), in the recorded order."""
        return np.asarray(self.raw["solve_ms"], dtype=float)

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100) of the solve times (ms)."""
        return float(np.percentile(self.solve_ms, q)) if self.solve_ms.size else math.nan

    @property
    def p50_ms(self) -> float:
        """The median solve time (ms)."""
        return self.percentile(50)

    def summary(self) -> dict:
        """The solve-time statistics and outcome counts as plain data."""
        st = np.asarray(self.raw["status"], dtype=str)
        statuses = {s: int(np.sum(st == s)) for s in sorted(set(st.tolist()))}
        kkt = np.asarray(self.raw["kkt_residual"], dtype=float)
        kkt = kkt[np.isfinite(kkt)]
        it = np.asarray(self.raw["iterations"], dtype=float)
        qpit = np.asarray(self.raw["qp_iterations"], dtype=float)
        qps = np.asarray(self.raw.get("qp_solves", []), dtype=float)
        return {
            "planner": self.planner,
            "description": DESCRIPTIONS[self.planner],
            "horizon_s": self.horizon_s,
            "stages": self.stages,
            "problems": int(self.solve_ms.size),
            "timed_in": self.timed_in,
            "p50_ms": self.p50_ms,
            "p95_ms": self.percentile(95),
            "p99_ms": self.percentile(99),
            "max_ms": float(np.max(self.solve_ms)) if self.solve_ms.size else math.nan,
            "mean_ms": float(np.mean(self.solve_ms)) if self.solve_ms.size else math.nan,
            "p50_us_per_stage": 1e3 * self.p50_ms / self.stages,
            "solver_p50_ms": float(np.nanmedian(self.raw["solver_ms"])) if self.solve_ms.size else math.nan,
            "iterations_mean": float(np.mean(it)) if it.size else math.nan,
            "qp_iterations_mean": float(np.mean(qpit)) if self.planner in RUST_OR_HANDLE and qpit.size else None,
            "qp_solves_mean": float(np.mean(qps)) if self.planner in RUST_OR_HANDLE and qps.size else None,
            "ratio_to_fastest": self.ratio_to_fastest,
            "objective_rel_diff_max": self.objective_rel_diff_max,
            "same_objective": (None if self.planner in ("qp", "qp-handle") or not math.isfinite(self.objective_rel_diff_max)
                               else bool(self.objective_rel_diff_max <= SAME_OBJECTIVE_RTOL)),
            "kkt_residual_max": float(np.max(kkt)) if kkt.size else None,
            "statuses": statuses,
        }


@dataclass
class Benchmark:
    """The planners' solves of the recorded sequences, by horizon (in the order given)."""

    scenario: dict
    runs: list = field(default_factory=list)
    load_before: tuple = ()
    load_after: tuple = ()

    def rows(self) -> list:
        """One row per planner: the table's numbers as plain data."""
        return [r.summary() for r in self.runs]

    def to_dict(self) -> dict:
        """The benchmark as plain data (JSON-ready)."""
        return {
            "scenario": self.scenario,
            "machine": {"cpus": os.cpu_count(), "load_avg_before": list(self.load_before),
                        "load_avg_after": list(self.load_after)},
            "results": self.rows(),
        }

    def to_json(self, indent: Optional[int] = None) -> str:
        """The benchmark as one JSON object."""
        def safe(x: Any) -> Any:
            if isinstance(x, float) and not math.isfinite(x):
                return None
            if isinstance(x, dict):
                return {k: safe(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [safe(v) for v in x]
            return x

        return json.dumps(safe(self.to_dict()), indent=indent)

    def table(self) -> str:
        """The benchmark as a readable table (text)."""
        sc = self.scenario
        lines = [
            f"{sc['vehicle']} following {sc['cycle']} ({sc['start_s']:g}..{sc['end_s']:g} s) on {sc['road']} road; "
            f"{sc['steps']} horizon problems recorded from the sqp closed loop, solved in order by each planner, "
            "warm as in the closed loop",
            "Rust planners (qp, sqp) timed in Rust without Python overhead; qp-handle, sqp-handle timed around "
            "ecotraj.Planner.plan() in Python (dict in, dict out); NLP planners timed around plan() in "
            "Python (CasADi call with packing and unpacking)",
            f"load average {' '.join(f'{x:.2f}' for x in self.load_before)} before, "
            f"{' '.join(f'{x:.2f}' for x in self.load_after)} after ({os.cpu_count()} CPUs); timings vary with load",
        ]
        head = (f"{'planner':<12}{'p50 ms':>9}{'p95 ms':>9}{'p99 ms':>9}{'max ms':>9}{'x fastest':>11}"
                f"{'iter/plan':>11}{'QPs/plan':>10}{'ipm/plan':>10}{'converged':>11}{'obj rel diff':>14}  same objective")
        for h in dict.fromkeys(r.horizon_s for r in self.runs):
            rows = [r.summary() for r in self.runs if r.horizon_s == h]
            lines += ["", f"horizon {h:g} s ({rows[0]['stages']} stages)", head]
            for s in rows:
                conv = s["statuses"].get("converged", 0)
                same = {None: "- (own problem)" if s["planner"] == "qp" else "-", True: "yes", False: "no"}[s["same_objective"]]
                if s["planner"] == REFERENCE:
                    same = "(reference)"
                ipm = f"{s['qp_iterations_mean']:.1f}" if s["qp_iterations_mean"] is not None else "-"
                qps = f"{s['qp_solves_mean']:.2f}" if s["qp_solves_mean"] is not None else "-"
                lines.append(
                    f"{s['planner']:<12}{s['p50_ms']:>9.3f}{s['p95_ms']:>9.3f}{s['p99_ms']:>9.3f}{s['max_ms']:>9.3f}"
                    f"{s['ratio_to_fastest']:>11.2f}{s['iterations_mean']:>11.2f}{qps:>10}{ipm:>10}"
                    f"{str(conv) + '/' + str(s['problems']):>11}"
                    f"{s['objective_rel_diff_max']:>14.1e}  {same}"
                )
        lines += [
            "",
            "x fastest: median over the fastest median at that horizon; iter/plan: SQP iterations (QPs and active-set "
            "Newton steps) or IPOPT/fatrop iterations; QPs/plan: interior-point QPs; ipm/plan: Clarabel iterations; obj rel diff: max |f - f_sqp| / |f_sqp| on the same problem "
            f"(same objective: <= {SAME_OBJECTIVE_RTOL:g}); the qp solves its own model-agnostic problem.",
        ]
        return "\n".join(lines) + "\n"


def bench(vehicle: Any = "truck", cycle: Any = "HWFET", road: Any = "steep", *,
          planners: Union[str, Sequence[str]] = DEFAULT_PLANNERS, horizons: Union[str, Sequence[float]] = (5.0, 10.0),
          steps: int = 300, start: Optional[float] = None,
          progress: Optional[Callable[[str, int, int], Any]] = None, **settings: Any) -> Benchmark:
    """Records the ``sqp`` closed loop's horizon problems (``steps`` of them, at each horizon)
    and solves each sequence with every planner; see the module doc. ``settings``: further
    ``ecotraj.simulate`` keywords (``dt``, ``slope_prediction``, ``preset``, ``w1`` ...)."""
    from ecotraj.simulation import load_cycle

    names = parse_planners(planners)
    hs = parse_horizons(horizons)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InvalidParameterError(f"invalid parameter `steps`: must be an int >= 1, got {steps!r}")
    c = load_cycle(cycle)
    if start is None:
        start = c.default_window[0]
    dt = float(settings.get("dt", 0.1))
    load_before = os.getloadavg()
    runs = []
    for h in hs:
        problems = record_problems(vehicle, c, road, horizon=h, steps=int(steps), start=start, **settings)
        stages = int(problems[0]["stages"])
        safety_terms = problems[0].get("jerk_max") is not None or problems[0].get("leader_decel") is not None
        if safety_terms and "nlp-fatrop" in names:
            if planners != DEFAULT_PLANNERS:
                raise InvalidParameterError(
                    "planner `nlp-fatrop` solves the paper's problems only (no jerk rows, no terminal "
                    "condition): bench it with --preset paper-nlp")
            names = [n for n in names if n != "nlp-fatrop"]
        for name in names:
            if progress is not None:
                progress(name, 0, len(problems))
            if name in RUST_PLANNERS:
                raw, where = solve_rust(name, problems), "rust"
            elif name in HANDLE_PLANNERS:
                raw, where = solve_handle(HANDLE_PLANNERS[name], problems), "python"
            else:
                cb = None if progress is None else (lambda i, k, _n=name: progress(_n, i, k))
                raw, where = solve_nlp(NLP_PLANNERS[name], problems, name=name, progress=cb), "python"
            runs.append(PlannerBench(name, h, stages, raw, where))
        ref = next((r for r in runs if r.horizon_s == h and r.planner == REFERENCE), None)
        ref_raw = ref.raw if ref is not None else solve_rust(REFERENCE, problems)
        ref_obj = np.asarray(ref_raw["objective"], dtype=float)
        ref_ok = np.asarray(ref_raw["status"], dtype=str) != "failed"
        here = [r for r in runs if r.horizon_s == h]
        fastest = min(r.p50_ms for r in here)
        for r in here:
            ok = ref_ok & (np.asarray(r.raw["status"], dtype=str) != "failed")
            r.objective_rel_diff_max = _rel_diff_max(np.asarray(r.raw["objective"], dtype=float), ref_obj, ok)
            r.ratio_to_fastest = r.p50_ms / fastest if fastest > 0 else math.nan
    scenario = {
        "vehicle": vehicle if isinstance(vehicle, str) else getattr(vehicle, "name", "custom"),
        "cycle": c.name,
        "road": road if isinstance(road, str) else getattr(road, "name", "custom"),
        "start_s": float(start),
        "end_s": float(start) + int(steps) * dt,
        "steps": int(steps),
        "horizons_s": hs,
        "planners": names,
        "recorded_from": "sqp",
        # The simulate keywords of the recording (preset, overrides): what the problems are.
        "settings": {k: v for k, v in settings.items() if isinstance(v, (str, int, float, bool)) or v is None},
        "timing": {"rust": "in Rust around Planner::plan, no Python",
                   "python": "in Python around NlpPlanner.plan() or ecotraj.Planner.plan()"},
    }
    return Benchmark(scenario, runs, tuple(load_before), tuple(os.getloadavg()))
