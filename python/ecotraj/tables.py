"""The paper's tables and figures from a sweep's records.

Table I: per agent (vehicle x planner x horizon x slope prediction), the sums over the
agent's runs (cycles x roads) as the paper sums them: travel time, distance, fuel; from the
sums: mean fuel rate (fuel / time), L/100km (fuel / distance), mean speed (distance / time),
improvement in L/100km vs the leader over the same runs; solve time per step (the mean over
all steps of all runs, and the worst run's p95). A leader row per vehicle (``Truck-L``)
sums the leader over the distinct (cycle, road, window) scenarios of the grid.

Table II: SQP and NLP agents against the QP agent of the same vehicle, horizon and slope
prediction, on the runs both completed: speed loss and fuel saving in % of the QP's, and
the solve-time multiple.

The gap to the bound (``above bound (%)``): with each scenario's clairvoyant optimum
(``bounds.jsonl``, :func:`ecotraj.sweep.run_bounds`), a run's L/100km above its bound in
runs.csv (``bound_gap_pct``), and per agent computed from the sums over the agent's runs whose
bound converged: (fuel / distance of those runs) against (the bounds' fuel / distance on the
same scenarios), not a mean of per-run gaps (so a short run weighs by its distance, as in
the L/100km column).

Only runs recorded ``ok`` count; an agent with failed runs says so (``runs`` column) and is
compared with its leader on its completed runs only.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Iterable, Mapping, Optional, Sequence

from ecotraj.journal import atomic_write_text
from ecotraj.sweep import RunSpec, agent_name, leader_name, load_trajectory, records_for, save_trajectory, trajectory_path

__all__ = ["PAPER_TABLE1", "AgentRow", "run_gap_pct", "table1", "table2", "write_reports", "markdown", "plot_saving_vs_solve_time"]


def _read_paper_table1() -> dict[str, tuple[Optional[float], ...]]:
    """The paper's Table I as shipped in ``ecotraj/data/paper_table1.csv`` (an empty solve
    time: a leader row, which plans nothing)."""
    text = resources.files("ecotraj").joinpath("data/paper_table1.csv").read_text(encoding="utf-8")
    return {row.pop("agent"): tuple(float(x) if x else None for x in row.values())
            for row in csv.DictReader(io.StringIO(text))}


#: The paper's Table I (data/README.md): agent -> (time s, distance m, fuel ml, L/100km,
#: mean speed m/s, improvement %, solve ms on an i7).
PAPER_TABLE1 = _read_paper_table1()

_PLANNER_ORDER = {"qp": 0, "sqp": 1, "nlp": 2}


def _scenario(inputs: Mapping[str, Any]) -> tuple:
    return (inputs["vehicle"], inputs["cycle"], inputs["road"], inputs["start_s"], inputs["end_s"], inputs["dt_s"])


def _ratio(num: float, den: float, scale: float = 1.0) -> float:
    """num * scale / den, NaN where den is not positive (no distance, no time, no steps)."""
    return num * scale / den if den > 0 else float("nan")


def _ratio_of(num: str, den: str, scale: float = 1.0, *, doc: str) -> Any:
    """A read-only property: the ratio (``_ratio``) of two of a row's sums."""
    return property(lambda row: _ratio(getattr(row, num), getattr(row, den), scale), doc=doc)


@dataclass
class AgentRow:
    """One row of Table I (sums over ``runs_ok`` runs; ``runs`` in the grid)."""

    agent: str
    vehicle: str
    planner: Optional[str]  # None for the leader
    horizon_s: Optional[float]
    slope_prediction: Optional[bool]
    runs: int = 0
    runs_ok: int = 0
    time_s: float = 0.0
    distance_m: float = 0.0
    fuel_ml: float = 0.0
    leader_distance_m: float = 0.0
    leader_fuel_ml: float = 0.0
    solve_ms_sum: float = 0.0  # sum over runs of mean solve ms x steps
    steps: float = 0.0
    solve_ms_p95_worst: float = float("nan")
    solve_ms_max: float = float("nan")
    planner_failures: int = 0
    acc_violations: int = 0
    emergency_steps: int = 0
    min_gap_m: float = float("inf")
    cpu_s: float = 0.0  # CPU time of the runs (s; runs recorded without it count 0)
    wall_s: float = 0.0
    settings: str = ""
    scenarios: set = field(default_factory=set, repr=False)
    # Over the runs whose scenario has a converged bound: the agent's and the bounds' sums.
    bound_runs: int = 0
    bounded_fuel_ml: float = 0.0
    bounded_distance_m: float = 0.0
    bound_fuel_ml: float = 0.0
    bound_distance_m: float = 0.0
    # A battery-electric vehicle's sums (its fuel sums stay 0): battery energy (net of regen),
    # the leaders', regen recovered and friction braking lost (kWh).
    electric: bool = False
    kwh: float = 0.0
    leader_kwh: float = 0.0
    regen_kwh: float = 0.0
    friction_brake_kwh: float = 0.0

    # The sums' ratios (``_ratio``: NaN where the denominator is not positive).
    kwh_per_100km = _ratio_of("kwh", "distance_m", 1e5,
        doc="Battery energy from the sums over the runs (kWh/100km).")
    leader_kwh_per_100km = _ratio_of("leader_kwh", "leader_distance_m", 1e5,
        doc="The leaders' battery energy from the sums over the same runs (kWh/100km).")
    fuel_rate_ml_s = _ratio_of("fuel_ml", "time_s",
        doc="Mean fuel rate over the agent's runs (ml/s).")
    l_per_100km = _ratio_of("fuel_ml", "distance_m", 100.0,
        doc="Consumption from the sums over the runs (L/100km).")
    leader_l_per_100km = _ratio_of("leader_fuel_ml", "leader_distance_m", 100.0,
        doc="The leaders' consumption from the sums over the same runs (L/100km).")
    mean_speed_m_s = _ratio_of("distance_m", "time_s",
        doc="Mean speed over the agent's runs (m/s).")
    solve_ms_mean = _ratio_of("solve_ms_sum", "steps",
        doc="Mean solve time a step over the agent's runs (ms).")

    @property
    def gap_to_bound_pct(self) -> float:
        """L/100km above the clairvoyant bound (%), from the sums over the bounded runs."""
        if self.bound_runs == 0 or self.bounded_distance_m <= 0 or self.bound_distance_m <= 0:
            return float("nan")
        lb = self.bound_fuel_ml / self.bound_distance_m
        return (self.bounded_fuel_ml / self.bounded_distance_m - lb) / lb * 100.0

    @property
    def improvement_pct(self) -> float:
        """Improvement in L/100km (kWh/100km for an EV) vs the leader over the same runs (%)."""
        if self.planner is None:
            return 0.0
        if self.electric:
            ll, x = self.leader_kwh_per_100km, self.kwh_per_100km
        else:
            ll, x = self.leader_l_per_100km, self.l_per_100km
        return (ll - x) / ll * 100.0 if ll > 0 else float("nan")



def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _settings_text(inputs: Mapping[str, Any]) -> str:
    return (f"{inputs['preset']}: w {inputs['w1']:g}/{inputs['w2']:g}/{inputs['w3']:g}, "
            f"band {inputs['d_min']:g}..{inputs['d_max']:g} m, d_init {inputs['d_init']:g} m")


def _bound_summary(bound: Optional[Mapping[str, Any]]) -> Optional[Mapping[str, Any]]:
    if not bound or bound.get("status") != "ok":
        return None
    sm = bound.get("summary") or {}
    return sm if _finite(sm.get("fuel_ml")) and _finite(sm.get("distance_m")) and sm["distance_m"] > 0 else None


def run_gap_pct(record: Mapping[str, Any], bound: Optional[Mapping[str, Any]]) -> float:
    """A run's L/100km above its scenario's bound (%), NaN without a converged bound."""
    b = _bound_summary(bound)
    if b is None or record.get("status") != "ok":
        return float("nan")
    lb = b["fuel_ml"] / b["distance_m"]
    ego = record["summary"]["ego"]
    return (ego["fuel_ml"] / ego["distance_m"] - lb) / lb * 100.0


def _add_energy(row: AgentRow, ego: Mapping[str, Any], led: Mapping[str, Any]) -> None:
    """Adds a run's energy to ``row``: fuel (ml), or for a battery-electric vehicle kWh."""
    if ego.get("kwh") is not None:
        row.electric = True
        row.kwh += ego["kwh"]
        row.leader_kwh += led["kwh"]
        row.regen_kwh += ego["regen_kwh"]
        row.friction_brake_kwh += ego["friction_brake_kwh"]
    else:
        row.fuel_ml += ego["fuel_ml"]
        row.leader_fuel_ml += led["fuel_ml"]


def table1(specs: Sequence[RunSpec], records: Iterable[Mapping[str, Any]],
           bounds: Optional[Mapping[str, Mapping[str, Any]]] = None) -> list[AgentRow]:
    """Table I rows for the grid ``specs`` from journal ``records`` (latest per key);
    ``bounds``: run key -> its scenario's bound record (see :func:`ecotraj.sweep.bounds_for`)."""
    by_key = {r["key"]: r for r in records}
    bounds = bounds or {}
    agents: dict[str, AgentRow] = {}
    leaders: dict[str, AgentRow] = {}
    leader_seen: set = set()
    order: list[tuple] = []
    for s in specs:
        a = agents.get(s.agent)
        if a is None:
            a = agents[s.agent] = AgentRow(s.agent, s.vehicle, s.planner, s.horizon_s, s.slope_prediction)
            order.append((s.vehicle, 0, s.horizon_s, _PLANNER_ORDER.get(s.planner, 9), s.planner, s.agent))
            a.settings = _settings_text(s.inputs())
        if s.vehicle not in leaders:
            leaders[s.vehicle] = AgentRow(leader_name(s.vehicle), s.vehicle, None, None, None)
        leaders[s.vehicle].scenarios.add(_scenario(s.inputs()))
        leaders[s.vehicle].runs = len(leaders[s.vehicle].scenarios)
        a.runs += 1
        rec = by_key.get(s.key)
        if rec is None or rec.get("status") != "ok":
            continue
        ego, led = rec["summary"]["ego"], rec["summary"]["leader"]
        a.runs_ok += 1
        a.time_s += ego["travel_time_s"]
        a.distance_m += ego["distance_m"]
        a.leader_distance_m += led["distance_m"]
        _add_energy(a, ego, led)
        steps = ego["travel_time_s"] / s.dt_s
        sm = ego.get("solve_ms") or {}
        if _finite(sm.get("mean")):
            a.solve_ms_sum += sm["mean"] * steps
            a.steps += steps
        if _finite(sm.get("p95")):
            a.solve_ms_p95_worst = sm["p95"] if not math.isfinite(a.solve_ms_p95_worst) else max(a.solve_ms_p95_worst, sm["p95"])
        if _finite(sm.get("max")):
            a.solve_ms_max = sm["max"] if not math.isfinite(a.solve_ms_max) else max(a.solve_ms_max, sm["max"])
        a.cpu_s += float(rec.get("cpu_s") or 0.0)
        a.wall_s += float(rec.get("wall_s") or 0.0)
        a.planner_failures += int(ego.get("planner_failures") or 0)
        a.acc_violations += int(ego.get("acc_violations") or 0)
        a.emergency_steps += int(ego.get("emergency_steps") or 0)
        if _finite(ego.get("min_gap_m")):
            a.min_gap_m = min(a.min_gap_m, ego["min_gap_m"])
        a.scenarios.add(_scenario(s.inputs()))
        b = _bound_summary(bounds.get(s.key))
        if b is not None:
            a.bound_runs += 1
            a.bounded_fuel_ml += ego["fuel_ml"]
            a.bounded_distance_m += ego["distance_m"]
            a.bound_fuel_ml += b["fuel_ml"]
            a.bound_distance_m += b["distance_m"]
        sc = _scenario(s.inputs())
        if sc not in leader_seen:
            leader_seen.add(sc)
            L = leaders[s.vehicle]
            L.runs_ok += 1
            L.time_s += led["travel_time_s"]
            L.distance_m += led["distance_m"]
            L.leader_distance_m += led["distance_m"]
            _add_energy(L, led, led)
    rows: list[AgentRow] = []
    vehicles = list(dict.fromkeys(s.vehicle for s in specs))
    # Paper's order: per vehicle, the leader, then slope prediction on by horizon and planner, then the F agents.
    order.sort(key=lambda o: (vehicles.index(o[0]), not agents[o[5]].slope_prediction, o[2], o[3], o[4]))
    for v in vehicles:
        rows.append(leaders[v])
        rows.extend(agents[o[5]] for o in order if o[0] == v)
    return rows


@dataclass
class Comparison:
    """One row of Table II: ``agent`` vs ``baseline`` on ``runs`` common completed runs."""

    agent: str
    baseline: str
    runs: int
    speed_loss_pct: float
    fuel_saving_pct: float
    solve_time_multiple: float
    l_per_100km: float
    baseline_l_per_100km: float
    mean_speed_m_s: float
    baseline_mean_speed_m_s: float
    #: A battery-electric vehicle's: the L/100km fields hold kWh/100km, the saving is in it.
    electric: bool = False


def table2(specs: Sequence[RunSpec], records: Iterable[Mapping[str, Any]], baseline: str = "qp") -> list[Comparison]:
    """Table II: each non-``baseline`` planner against the baseline agent with the same
    vehicle, horizon and slope prediction, summed over the (cycle, road) runs both completed."""
    by_key = {r["key"]: r for r in records}
    ok: dict[tuple, Mapping[str, Any]] = {}
    groups: dict[tuple, set] = {}
    for s in specs:
        rec = by_key.get(s.key)
        g = (s.vehicle, s.horizon_s, s.slope_prediction, s.forecast)
        groups.setdefault(g, set()).add(s.planner)
        if rec is not None and rec.get("status") == "ok":
            ok[(g, s.planner, _scenario(s.inputs()))] = rec
    vehicles = list(dict.fromkeys(s.vehicle for s in specs))
    out = []
    for g in sorted(groups, key=lambda g: (vehicles.index(g[0]), not g[2], g[1])):
        if baseline not in groups[g]:
            continue
        for p in sorted(groups[g] - {baseline}, key=lambda p: (_PLANNER_ORDER.get(p, 9), p)):
            common = [sc for (gg, pp, sc) in ok if gg == g and pp == p and (g, baseline, sc) in ok]
            sums = {}
            electric = False
            for who in (p, baseline):
                t = d = f = sms = steps = 0.0
                for sc in common:
                    ego = ok[(g, who, sc)]["summary"]["ego"]
                    t += ego["travel_time_s"]
                    d += ego["distance_m"]
                    # A battery-electric vehicle's energy is its kWh: its L/100km columns then
                    # hold kWh/100km, and the saving is in kWh/100km.
                    electric = ego.get("kwh") is not None
                    f += ego["kwh"] * 1e3 if electric else ego["fuel_ml"]
                    m = (ego.get("solve_ms") or {}).get("mean")
                    if _finite(m):
                        n = ego["travel_time_s"] / sc[5]
                        sms += m * n
                        steps += n
                sums[who] = (t, d, f, sms / steps if steps else float("nan"))
            (t1, d1, f1, s1), (t0, d0, f0, s0) = sums[p], sums[baseline]
            nan = float("nan")
            l1 = f1 * 100 / d1 if d1 else nan
            l0 = f0 * 100 / d0 if d0 else nan
            v1 = d1 / t1 if t1 else nan
            v0 = d0 / t0 if t0 else nan
            out.append(Comparison(
                agent=agent_name(g[0], p, g[1], g[2], g[3]),
                baseline=agent_name(g[0], baseline, g[1], g[2], g[3]),
                runs=len(common),
                speed_loss_pct=(v0 - v1) / v0 * 100 if v0 == v0 and v0 else nan,
                fuel_saving_pct=(l0 - l1) / l0 * 100 if l0 == l0 and l0 else nan,
                solve_time_multiple=s1 / s0 if s0 == s0 and s0 else nan,
                l_per_100km=l1, baseline_l_per_100km=l0, mean_speed_m_s=v1, baseline_mean_speed_m_s=v0,
                electric=electric,
            ))
    return out


# -- formatting ----------------------------------------------------------------------------

TABLE1_COLUMNS = (
    ("agent", "agent", None),
    ("runs", "runs", None),
    ("time_s", "time (s)", 2),
    ("distance_m", "distance (m)", 2),
    ("fuel_ml", "fuel (ml)", 2),
    ("fuel_rate_ml_s", "fuel rate (ml/s)", 4),
    ("l_per_100km", "L/100km", 4),
    ("mean_speed_m_s", "avg speed (m/s)", 4),
    ("improvement_pct", "vs leader (%)", 2),
    ("gap_to_bound_pct", "above bound (%)", 2),
    ("solve_ms_mean", "solve ms (mean)", 3),
    ("solve_ms_p95_worst", "solve ms (worst p95)", 3),
    ("planner_failures", "planner failures", None),
    ("acc_violations", "ACC violations", None),
    ("emergency_steps", "emergency steps", None),
    ("min_gap_m", "min gap (m)", 2),
    ("cpu_s", "run CPU (s)", 1),
    ("wall_s", "run wall (s)", 1),
    ("settings", "settings", None),
)
#: Table I's columns for battery-electric vehicles: battery energy in place of fuel.
TABLE1_EV_COLUMNS = tuple(
    c for k in TABLE1_COLUMNS for c in (
        [("kwh", "battery (kWh)", 3), ("kwh_per_100km", "kWh/100km", 4), ("regen_kwh", "regen (kWh)", 3),
         ("friction_brake_kwh", "friction brakes (kWh)", 3)] if k[0] == "fuel_ml"
        else [] if k[0] in ("fuel_rate_ml_s", "l_per_100km", "gap_to_bound_pct") else [k]
    )
)


def table1_columns(rows: Sequence[AgentRow]) -> tuple:
    """Table I's columns for ``rows``: the EV columns when every row is battery-electric."""
    return TABLE1_EV_COLUMNS if rows and all(r.electric for r in rows) else TABLE1_COLUMNS


TABLE2_COLUMNS = (
    ("agent", "agent", None),
    ("baseline", "vs", None),
    ("runs", "runs", None),
    ("speed_loss_pct", "speed loss (%)", 2),
    ("fuel_saving_pct", "fuel saving (%)", 2),
    ("solve_time_multiple", "solve-time multiple (x)", 2),
    ("l_per_100km", "L/100km", 4),
    ("baseline_l_per_100km", "vs L/100km", 4),
)

#: Table II's columns for battery-electric vehicles: the saving and the figures in kWh/100km.
TABLE2_EV_COLUMNS = tuple(
    {"fuel_saving_pct": ("fuel_saving_pct", "energy saving (%, kWh/100km)", 2),
     "l_per_100km": ("l_per_100km", "kWh/100km", 4),
     "baseline_l_per_100km": ("baseline_l_per_100km", "vs kWh/100km", 4)}.get(k[0], k)
    for k in TABLE2_COLUMNS
)

#: Table II's columns for a grid of combustion and battery-electric vehicles.
TABLE2_MIXED_COLUMNS = tuple(
    {"fuel_saving_pct": ("fuel_saving_pct", "energy saving (%)", 2),
     "l_per_100km": ("l_per_100km", "L or kWh /100km", 4),
     "baseline_l_per_100km": ("baseline_l_per_100km", "vs L or kWh /100km", 4)}.get(k[0], k)
    for k in TABLE2_COLUMNS
)


def table2_columns(rows: Sequence[Comparison]) -> tuple:
    """Table II's columns for ``rows``: in kWh when every row is battery-electric, in L when
    none is, both named when the grid has both."""
    kinds = {r.electric for r in rows if r.runs}
    if kinds == {True}:
        return TABLE2_EV_COLUMNS
    return TABLE2_MIXED_COLUMNS if kinds == {True, False} else TABLE2_COLUMNS


def _value(row: Any, attr: str) -> Any:
    if attr == "runs" and isinstance(row, AgentRow):
        return f"{row.runs_ok}/{row.runs}" if row.runs_ok != row.runs else str(row.runs)
    v = getattr(row, attr)
    if isinstance(row, AgentRow) and row.runs_ok == 0 and attr not in ("agent", "settings"):
        return None
    if isinstance(row, AgentRow) and row.planner is None and attr in (
            "solve_ms_mean", "solve_ms_p95_worst", "planner_failures", "acc_violations", "emergency_steps",
            "min_gap_m", "cpu_s", "wall_s", "settings", "gap_to_bound_pct"):
        return None
    return v


def _fmt(v: Any, digits: Optional[int]) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        return f"{v:.{digits if digits is not None else 4}f}"
    return str(v)


def markdown(rows: Sequence[Any], columns=TABLE1_COLUMNS, title: str = "") -> str:
    """A Markdown table of ``rows``: one line per row, a column per entry of ``columns`` (under ``title``)."""
    head = [c[1] for c in columns]
    lines = [f"{title}\n" if title else ""]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("| " + " | ".join("---" if i == 0 or c[0] == "settings" else "---:" for i, c in enumerate(columns)) + " |")
    for r in rows:
        lines.append("| " + " | ".join(_fmt(_value(r, c[0]), c[2]) for c in columns) + " |")
    return "\n".join(line for line in lines if line is not None) + "\n"


def _csv(rows: Sequence[Any], columns) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c[0] for c in columns])
    for r in rows:
        cells = []
        for c in columns:
            v = _value(r, c[0])
            if isinstance(v, float):
                v = repr(v) if math.isfinite(v) else ""
            cells.append("" if v is None else v)
        w.writerow(cells)
    return buf.getvalue()


# -- figures -------------------------------------------------------------------------------


def plot_saving_vs_solve_time(rows: Sequence[AgentRow], path: str) -> None:
    """Fuel saving vs the leader (%) against the mean solve time per step (ms, log scale),
    one point per agent, marker by vehicle, colour by planner."""
    from ecotraj.extras import require

    require("plot", "the table's figures")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    colors = {"qp": "#1f77b4", "sqp": "#d62728", "nlp": "#2ca02c"}
    markers = ["o", "s", "^", "D", "v"]
    vehicles = list(dict.fromkeys(r.vehicle for r in rows))
    fig = Figure(figsize=(7.5, 5), dpi=130, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for r in rows:
        if r.planner is None or not math.isfinite(r.solve_ms_mean) or not math.isfinite(r.improvement_pct):
            continue
        ax.scatter(r.solve_ms_mean, r.improvement_pct, color=colors.get(r.planner, "#555555"),
                   marker=markers[vehicles.index(r.vehicle) % len(markers)],
                   facecolors="none" if r.slope_prediction is False else None, s=55)
        ax.annotate(r.agent, (r.solve_ms_mean, r.improvement_pct), textcoords="offset points", xytext=(5, 3), fontsize=8)
    ax.set_xscale("log")
    ax.margins(x=0.25, y=0.15)
    from matplotlib.ticker import ScalarFormatter

    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.set_xlabel("mean solve time per step (ms, log)")
    ax.set_ylabel("fuel saving vs leader (%, L/100km)")
    ax.set_title("Fuel saving vs solve time per agent (hollow: no slope prediction)")
    ax.grid(True, which="both", alpha=0.3)
    ax.axhline(0.0, color="#888888", lw=0.8)
    fig.savefig(path)


def paper_comparison(rows: Sequence[AgentRow]) -> str:
    """Markdown: our Table I rows beside the paper's (``PAPER_TABLE1``), for the agents the
    paper has; differences in % of the paper's value (percentage points for "vs leader")."""
    head = ("agent", "runs", "distance (m) ours / paper", "fuel (ml) ours / paper", "L/100km ours / paper (diff %)",
            "avg speed (m/s) ours / paper", "vs leader (%) ours / paper", "solve ms ours / paper (i7)")
    lines = ["| " + " | ".join(head) + " |", "| --- | " + " | ".join("---:" for _ in head[1:]) + " |"]
    for r in rows:
        p = PAPER_TABLE1.get(r.agent)
        if p is None or not r.runs_ok:
            continue
        _, dist, fuel, lkm, spd, imp, ms = p
        d = (r.l_per_100km - lkm) / lkm * 100
        runs = f"{r.runs_ok}/{r.runs}" if r.runs_ok != r.runs else str(r.runs)
        solve = "-" if r.planner is None else f"{r.solve_ms_mean:.2f} / {ms:.2f}"
        lines.append(f"| {r.agent} | {runs} | {r.distance_m:,.1f} / {dist:,.1f} | {r.fuel_ml:,.1f} / {fuel:,.1f} | "
                     f"{r.l_per_100km:.4f} / {lkm:.4f} ({d:+.2f}) | {r.mean_speed_m_s:.4f} / {spd:.4f} | "
                     f"{r.improvement_pct:.2f} / {imp:.2f} | {solve} |")
    return "\n".join(lines) + "\n"


def _paper_windows(specs: Sequence[RunSpec]) -> bool:
    from ecotraj.simulation import load_cycle

    windows: dict[str, Optional[tuple[float, ...]]] = {}
    for s in specs:
        if s.cycle not in windows:
            try:
                windows[s.cycle] = tuple(load_cycle(s.cycle).default_window)
            except Exception:  # noqa: BLE001 (a user cycle: not the paper's)
                windows[s.cycle] = None
        if windows[s.cycle] != (s.start_s, s.end_s) or s.dt_s != 0.1:
            return False
    return True


@dataclass
class Written:
    files: list
    table1_md: str
    table2_md: str
    failed: int
    missing: int


def _fig3(out: str, fig_specs: Sequence[RunSpec], records: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Fig. 3 per scenario (vehicle, cycle, road) with every planner of ``fig_specs``: from
    the kept trajectories, re-simulating a run whose trajectory was not kept."""
    import ecotraj
    from ecotraj.plots import plot_runs

    groups: dict[tuple, list] = {}
    for s in fig_specs:
        groups.setdefault((s.vehicle, s.cycle, s.road), []).append(s)
    files = []
    for (v, c, r), specs in groups.items():
        results = []
        for s in specs:
            rec = records.get(s.key)
            if rec is not None and rec.get("status") != "ok":
                continue
            path = trajectory_path(out, s)
            if not os.path.exists(path):
                res = ecotraj.simulate(**s.simulate_kwargs())
                save_trajectory(out, s, res.summary, res.trajectory)
            results.append(load_trajectory(path, vehicle=s.vehicle, road=s.road))
        if not results:
            continue
        name = f"fig3_{os.path.splitext(os.path.basename(v))[0]}_{c}_{r}.png"
        plot_runs(results, os.path.join(out, name), title=f"{v} following {c} on {r} road")
        files.append(name)
    return files


def write_reports(specs: Sequence[RunSpec], out: str, fig3: Sequence[RunSpec] = (), figures: bool = True,
                  bound: bool = True) -> Written:
    """Writes table1.md/.csv, table2.md/.csv, saving_vs_solve_time.png and Fig. 3 for
    ``fig3`` specs into ``out``, from the journal's records of the grid ``specs``; with
    ``bound``, each run's gap to its scenario's bound from ``bounds.jsonl`` (what is there)."""
    from ecotraj.journal import RUNS_CSV, Journal, write_runs_csv
    from ecotraj.sweep import BOUNDS, bound_spec, bounds_for

    bounds = bounds_for(specs, out) if bound else {}
    latest = list(Journal(out).latest().values())
    if bound:
        by_scenario = Journal(out, BOUNDS).latest()
        for i, rec in enumerate(latest):
            try:
                spec = RunSpec(**rec["inputs"])
            except (KeyError, TypeError):
                continue
            b = by_scenario.get(bound_spec(spec).key)
            if b is not None:
                sm = b.get("summary") or {}
                latest[i] = {**rec, "bound": {"status": b.get("status"), "l_per_100km": sm.get("l_per_100km"),
                                              "gap_pct": run_gap_pct(rec, b)}}
    write_runs_csv(os.path.join(out, RUNS_CSV), latest)
    recs = records_for(specs, out)
    by_key = {r["key"]: r for r in recs}
    rows = table1(specs, recs, bounds)
    comps = table2(specs, recs)
    n = len({s.key for s in specs})
    failed = sum(1 for r in recs if r.get("status") != "ok")
    missing = n - len(recs)
    note = f"{len(recs) - failed} of {n} runs completed" + (f", {failed} failed" if failed else "") + (
        f", {missing} not run yet" if missing else "")
    cols1 = table1_columns(rows)
    t1 = markdown(rows, cols1, title=f"Table I: sums over cycles and roads per agent ({note})")
    t2 = markdown(comps, table2_columns(comps), title="Table II: SQP and NLP vs QP (same vehicle, horizon, slope prediction; common completed runs)")
    atomic_write_text(os.path.join(out, "table1.md"), t1)
    atomic_write_text(os.path.join(out, "table1.csv"), _csv(rows, cols1))
    atomic_write_text(os.path.join(out, "table2.md"), t2)
    atomic_write_text(os.path.join(out, "table2.csv"), _csv(comps, table2_columns(comps)))
    files = ["runs.jsonl", "runs.csv", "table1.md", "table1.csv", "table2.md", "table2.csv"]
    if _paper_windows(specs) and any(r.agent in PAPER_TABLE1 and r.runs_ok for r in rows):
        atomic_write_text(os.path.join(out, "table1_vs_paper.md"),
                          "Table I beside the paper's (data/README.md); the paper's runs used its own conventions\n\n"
                          + paper_comparison(rows))
        files.append("table1_vs_paper.md")
    if figures and any(r.planner is not None and r.runs_ok for r in rows):
        plot_saving_vs_solve_time(rows, os.path.join(out, "saving_vs_solve_time.png"))
        files.append("saving_vs_solve_time.png")
    if figures:
        files += _fig3(out, fig3, by_key)
    return Written(files=files, table1_md=t1, table2_md=t2, failed=failed, missing=missing)
