"""Table I's savings under every scorer: per agent, and per cycle kind (highway, stop-and-go).

Each saving is computed from sums over the agent's runs, as Table I's: the agent's fuel over
its distance against the leader's over the leader's distance on the same runs (``vs leader``),
and against the QP agent of the same vehicle, horizon and slope prediction on the runs both
scored (``vs QP``), each under the one scorer.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Optional, Sequence

#: Cycle kinds of the bundled cycles.
CYCLE_KINDS = {"HWFET": "highway", "INDIA_HWY": "highway", "INDIA_URBAN": "stop-and-go",
               "MANHATTAN": "stop-and-go", "NYCC": "stop-and-go", "NYCTRUCK": "stop-and-go"}


def cycle_kind(cycle: str) -> str:
    """``highway`` or ``stop-and-go`` for a bundled cycle's name (any case), else ``other``."""
    return CYCLE_KINDS.get(str(cycle).upper(), "other")


def _pct(reference: float, value: float) -> float:
    return 100.0 * (reference - value) / reference if reference > 0 else math.nan


def _energy(sc: Mapping[str, Any], who: str = "") -> float:
    """A score's energy: fuel (ml), or a battery-electric vehicle's kWh (``who``: "leader_")."""
    kwh = sc.get(f"{who}kwh")
    return float(kwh) if kwh is not None else float(sc[f"{who}fuel_ml"])


def _sums(items: Iterable[tuple[Mapping[str, Any], float, float]]) -> Optional[tuple[float, float, float, float]]:
    f = d = lf = ld = 0.0
    n = 0
    for sc, ego_d, led_d in items:
        f += _energy(sc)
        d += ego_d
        lf += _energy(sc, "leader_")
        ld += led_d
        n += 1
    return (f, d, lf, ld) if n else None


def score_rows(specs: Sequence[Any], records: Iterable[Mapping[str, Any]], scorers: Sequence[str],
               by_kind: bool = False) -> list[dict]:
    """One row per agent (and cycle kind with ``by_kind``): ``agent``, ``kind``, ``runs`` and for
    each scorer ``<scorer> vs leader (%)``, ``<scorer> vs QP (%)`` and ``<scorer> flagged``
    (flagged steps of the ego over the runs). A scorer that failed on a run leaves it out."""
    by_key = {r["key"]: r for r in records}
    groups: dict[tuple, list] = {}
    for s in specs:
        rec = by_key.get(s.key)
        if rec is None or rec.get("status") != "ok":
            continue
        kind = cycle_kind(s.cycle) if by_kind else "all"
        groups.setdefault((s.agent, kind), []).append((s, rec))
    qp_of = {}
    for (agent, kind), runs in groups.items():
        s = runs[0][0]
        if s.planner == "qp":
            qp_of[(s.vehicle, s.horizon_s, s.slope_prediction, kind)] = {(r[0].cycle, r[0].road): r[1] for r in runs}
    rows = []
    for (agent, kind), runs in groups.items():
        s0 = runs[0][0]
        row: dict[str, Any] = {"agent": agent, "kind": kind, "runs": len(runs)}
        qp = qp_of.get((s0.vehicle, s0.horizon_s, s0.slope_prediction, kind), {})
        for name in scorers:
            ok = [(s, r) for s, r in runs if "fuel_ml" in (r.get("scores") or {}).get(name, {})]
            tot = _sums((r["scores"][name], r["summary"]["ego"]["distance_m"], r["summary"]["leader"]["distance_m"])
                        for s, r in ok)
            row[f"{name} vs leader (%)"] = _pct(tot[2] / tot[3], tot[0] / tot[1]) if tot else math.nan
            row[f"{name} flagged"] = sum(int(r["scores"][name].get("flagged_steps", 0)) for _, r in ok)
            pairs = [(r, qp[(s.cycle, s.road)]) for s, r in ok
                     if (s.cycle, s.road) in qp and "fuel_ml" in (qp[(s.cycle, s.road)].get("scores") or {}).get(name, {})]
            if pairs and s0.planner != "qp":
                f = sum(_energy(r["scores"][name]) for r, _ in pairs)
                d = sum(r["summary"]["ego"]["distance_m"] for r, _ in pairs)
                qf = sum(_energy(q["scores"][name]) for _, q in pairs)
                qd = sum(q["summary"]["ego"]["distance_m"] for _, q in pairs)
                row[f"{name} vs QP (%)"] = _pct(qf / qd, f / d)
            else:
                row[f"{name} vs QP (%)"] = math.nan
        rows.append(row)
    rows.sort(key=lambda r: (r["kind"], r["agent"]))
    return rows


def columns(scorers: Sequence[str]) -> list[str]:
    """The score table's column names for ``scorers``: agent, kind, runs, then per scorer the saving against the leader and the QP (%) and the flagged steps."""
    cols = ["agent", "kind", "runs"]
    for name in scorers:
        cols += [f"{name} vs leader (%)", f"{name} vs QP (%)", f"{name} flagged"]
    return cols


def markdown(rows: Sequence[Mapping[str, Any]], scorers: Sequence[str], title: str) -> str:
    """The score table of ``rows`` (from :func:`score_rows`) as Markdown under ``title``."""
    cols = columns(scorers)

    def cell(x: Any) -> str:
        if isinstance(x, float):
            return "-" if not math.isfinite(x) else f"{x:.2f}"
        return str(x)

    out = [f"### {title}", "", "| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    out += ["| " + " | ".join(cell(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(out) + "\n"


def csv_text(rows: Sequence[Mapping[str, Any]], scorers: Sequence[str]) -> str:
    """The score table of ``rows`` as CSV text, with :func:`columns` as its header."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf)
    cols = columns(scorers)
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if isinstance(r.get(c), float) and not math.isfinite(r[c]) else r.get(c) for c in cols])
    return buf.getvalue()
