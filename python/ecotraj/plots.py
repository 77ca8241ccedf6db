"""Figures of closed-loop runs, as the paper's Fig. 3 draws them: the speeds of the leader and
the ego over time with the road's elevation shaded behind, the gap with its ACC band, and the
cumulative fuel. Several runs of one scenario (e.g. several planners) overlay in one figure.

Uses matplotlib's object API with the Agg canvas: no pyplot state, no GUI, safe in threads and
on headless machines. Import this module only when you draw (matplotlib loads with it).
"""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence, Union

import numpy as np

from ecotraj.extras import require

require("plot", "plotting")
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402 (after the extra's check)
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["plot_run", "plot_runs"]

LEADER_COLOR = "#222222"
ELEVATION_COLOR = "#b9a27a"
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b")


def _label(result: Any, labels: Optional[Sequence[str]] = None, k: int = 0) -> str:
    if labels is not None:
        return str(labels[k])
    label = getattr(result, "label", None)
    return label if label else str(result.summary.get("planner", "ego"))


def _leader_fuel(result: Any):
    """The leader's cumulative fuel over the run (ml), by the closed loop's convention: the
    floored rate at each grid speed with its backward-difference acceleration. Needs the run's
    vehicle and road (kept by ``ecotraj.simulate``); (None, None) without them."""
    vehicle, road = getattr(result, "vehicle", None), getattr(result, "road", None)
    if vehicle is None or road is None:
        return None, None
    tr = result.trajectory
    t, v, sl = tr["time"], tr["leader_v"], tr["leader_s"]
    if len(t) < 2:
        return None, None
    dt = float(t[1] - t[0])
    a = np.diff(v) / dt
    theta = road.grade(np.ascontiguousarray(sl[1:], dtype=float))
    rate = np.array([vehicle.fuel_rate(vk, max(0.0, ak + vehicle.resistance(vk, th)))
                     for vk, ak, th in zip(v[1:], a, theta)])
    return t[1:], np.cumsum(rate) * dt


def plot_runs(
    results: Sequence[Any],
    path: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    title: Optional[str] = None,
    dpi: int = 130,
    labels: Optional[Sequence[str]] = None,
) -> Figure:
    """Draws one or more runs of the same scenario in one figure (Fig. 3 of the paper) and
    writes it to ``path`` (PNG, by extension) if given. Returns the figure.

    The leader and the elevation come from the first run (the runs are meant to share vehicle,
    cycle, road and window; a mismatch is noted in the title). ``labels`` names the runs in
    the legends (default: each run's label, e.g. ``truck-qp-5``).
    """
    results = list(results)
    if not results:
        raise ValueError("plot_runs needs at least one result")
    names = None if labels is None else [str(x) for x in labels]
    # Overlaid runs get thinner one after another, so that identical curves stay visible.
    widths = [1.3] if len(results) == 1 else [2.6 - 1.6 * k / (len(results) - 1) for k in range(len(results))]
    if names is not None and len(names) != len(results):
        raise ValueError(f"plot_runs got {len(names)} labels for {len(results)} runs")
    first = results[0]
    s0 = first.summary
    t0 = first.trajectory

    fig = Figure(figsize=(10, 8.2), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax_v, ax_g, ax_f = fig.subplots(3, 1, sharex=True, height_ratios=(1.25, 1, 1))

    # Speeds, with the elevation shaded behind on a twin axis.
    time = t0["time"]
    ax_h = ax_v.twinx()
    h = t0["elevation"]
    lo = float(np.min(h))
    span = max(float(np.max(h)) - lo, 1.0)
    ax_h.fill_between(time, lo - 0.05 * span, h, color=ELEVATION_COLOR, alpha=0.35, lw=0, label="elevation")
    ax_h.set_ylim(lo - 0.05 * span, lo + 2.2 * span)  # keep the terrain in the lower half
    ax_h.set_ylabel("elevation (m)", color="#8a7550")
    ax_h.tick_params(axis="y", colors="#8a7550")
    ax_v.set_zorder(ax_h.get_zorder() + 1)
    ax_v.patch.set_visible(False)
    ax_v.plot(time, t0["leader_v"], color=LEADER_COLOR, lw=1.4, ls="--", label="leader")
    for k, r in enumerate(results):
        ax_v.plot(r.trajectory["time"], r.trajectory["v"], color=COLORS[k % len(COLORS)], lw=widths[k], label=_label(r, names, k))
    ax_v.set_ylabel("speed (m/s)")
    vmax = max(float(np.max(t0["leader_v"])), *(float(np.max(r.trajectory["v"])) for r in results))
    ax_v.set_ylim(0, 1.22 * max(vmax, 1.0))  # room for the legend above the curves
    handles, labels = ax_v.get_legend_handles_labels()
    hh, hl = ax_h.get_legend_handles_labels()
    ax_v.legend(handles + hh, labels + hl, loc="upper right", ncol=min(4, len(labels) + 1), fontsize=8, framealpha=0.9)

    # Gap SL - S with its ACC band: d_min + t_h V <= SL - S <= d_max + t_h V.
    for k, r in enumerate(results):
        tr, st = r.trajectory, r.summary.get("settings", {})
        color = COLORS[k % len(COLORS)]
        if "d_min" in st:
            th = st.get("time_headway", 0.0)
            lower = st["d_min"] + th * tr["v"]
            upper = st["d_max"] + th * tr["v"]
            ax_g.fill_between(tr["time"], lower, upper, color=color, alpha=0.10 if len(results) > 1 else 0.15, lw=0)
            ax_g.plot(tr["time"], lower, color=color, lw=0.7, ls=":")
            ax_g.plot(tr["time"], upper, color=color, lw=0.7, ls=":")
        ax_g.plot(tr["time"], tr["gap"], color=color, lw=widths[k], label=f"{_label(r, names, k)} gap")
    ax_g.plot([], [], color="grey", lw=0.7, ls=":", label="ACC band d + t_h v")
    ax_g.set_ylabel("gap to leader (m)")
    ax_g.set_ylim(bottom=0)
    ax_g.legend(loc="upper right", fontsize=8, framealpha=0.9)

    # Cumulative fuel (ml) of the leader and of each ego.
    leader = s0["leader"]
    lt, lf = _leader_fuel(first)
    if lf is not None:
        ax_f.plot(lt, lf, color=LEADER_COLOR, lw=1.4, ls="--",
                  label=f"leader: {leader['fuel_ml']:.0f} ml, {leader['l_per_100km']:.2f} L/100km")
    else:
        ax_f.axhline(leader["fuel_ml"], color=LEADER_COLOR, lw=1.0, ls="--",
                     label=f"leader total: {leader['fuel_ml']:.0f} ml, {leader['l_per_100km']:.2f} L/100km")
    for k, r in enumerate(results):
        tr = r.trajectory
        dt = float(tr["time"][1] - tr["time"][0]) if len(tr["time"]) > 1 else 0.1
        e = r.summary["ego"]
        ax_f.plot(tr["time"], np.cumsum(tr["fuel_rate"]) * dt, color=COLORS[k % len(COLORS)], lw=widths[k],
                  label=f"{_label(r, names, k)}: {e['fuel_ml']:.0f} ml, {e['l_per_100km']:.2f} L/100km ({e['improvement_pct']:+.1f} %)")
    ax_f.set_ylabel("cumulative fuel (ml)")
    ax_f.set_xlabel("time (s)")
    ax_f.set_ylim(bottom=0)
    ax_f.legend(loc="upper left", fontsize=8, framealpha=0.9)

    for ax in (ax_v, ax_g, ax_f):
        ax.grid(True, alpha=0.3)
    ax_f.set_xlim(float(time[0]), float(time[-1]))

    if title is None:
        ts, te = s0.get("window_s", (time[0], time[-1]))
        title = f"{s0['vehicle']} on {s0['cycle']} ({ts:g}..{te:g} s), {s0['road']} road, horizon {s0['horizon_s']:g} s"
        scen = {(r.summary["vehicle"], r.summary["cycle"], r.summary["road"]) for r in results}
        if len(scen) > 1:
            title += " (runs of different scenarios)"
    fig.suptitle(title)
    if path is not None:
        fig.savefig(os.fspath(path))
    return fig


def plot_run(result: Any, path: Optional[Union[str, "os.PathLike[str]"]] = None, **kwargs: Any) -> Figure:
    """Draws one run (see :func:`plot_runs`)."""
    return plot_runs([result], path, **kwargs)
