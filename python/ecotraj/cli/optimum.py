"""``ecotraj optimum``: the clairvoyant whole-window optimum (the least fuel any controller can
use on the window under the closed loop's limits); a readable summary, or one JSON object
with ``--json``; optionally a figure overlaying it on the leader and on planners' closed loops."""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_json_flag, add_window_arguments, fail, prepare_outputs


HELP = "the least fuel any controller can use on a window (the clairvoyant bound)"
DESCRIPTION = (
    "Solve one problem over the whole window with the leader's exact trajectory: the bound "
    "on any controller's fuel under the closed loop's limits (eco-core's SQP)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = add_window_arguments(p)
    g.add_argument("--objective", choices=("fuel", "mpc"), default="fuel",
                   help="fuel: the floored fuel of the closed loop's accounting; mpc: the planners' objective")
    g.add_argument("--preset", default="sqp", metavar="NAME", help="limits and band (and mpc weights) (default: sqp)")
    g.add_argument("--d-min", dest="d_min", type=float, metavar="M", help="lower side of the gap band (m)")
    g.add_argument("--d-max", dest="d_max", type=float, metavar="M", help="upper side of the gap band (m)")
    g.add_argument("--regularisation", type=float, default=1e-2, metavar="W",
                   help="weight of sum(A^2 + B^2) added to the fuel objective (default: 1e-2; see README)")
    out = p.add_argument_group("output")
    add_json_flag(out)
    out.add_argument("--plot", metavar="FIG.png", help="overlay the optimum on the leader and the planners' runs")
    out.add_argument("--planners", default="qp,sqp", metavar="LIST",
                     help="planners whose closed loops the plot shows (default: qp,sqp)")


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj optimum`` with the parsed ``args`` and prints its report. Returns the exit code:
    0 when the solve converged or reached its iteration limit, 1 when it was infeasible or failed, 2
    for a ``--dt`` that is not > 0. Bad input raises an :class:`ecotraj.EcoError` subclass, which
    :func:`ecotraj.cli.main` turns into one line on stderr and exit code 2.
    """
    import ecotraj
    from ecotraj.optimum import optimum

    if args.dt <= 0:
        return fail("--dt must be > 0")
    prepare_outputs({"--plot": args.plot}, plot=bool(args.plot))
    kw = dict(start=args.start, end=args.end, dt=args.dt)
    try:
        r = optimum(args.vehicle, args.cycle, args.road, objective=args.objective, preset=args.preset,
                    d_min=args.d_min, d_max=args.d_max, regularisation=args.regularisation, **kw)
    except KeyboardInterrupt as e:
        kept = getattr(e, "result", None)
        if kept is not None:  # what the solve reached, then exit 130
            args.plot = None
            _report(args, kept)
        raise
    if args.plot:
        from ecotraj.plots import plot_runs

        runs = [ecotraj.simulate(args.vehicle, args.cycle, args.road, planner=name.strip(), d_min=args.d_min,
                                 d_max=args.d_max, **kw) for name in args.planners.split(",") if name.strip()]
        plot_runs([*runs, r], args.plot, labels=[*[x.summary["planner"] for x in runs], "optimum"])
    _report(args, r)
    return 0 if r.summary["status"] in ("converged", "max_iterations") else 1


def _report(args: argparse.Namespace, r) -> None:
    s = r.summary
    if args.json:
        sys.stdout.write(r.to_json() + "\n")
    else:
        w = s["window_s"]
        sys.stdout.write(
            f"optimum ({s['objective']}) of {s['vehicle']} following {s['cycle']} ({w[0]:g}..{w[1]:g} s, "
            f"{s['steps']} steps) on {s['road']} road\n"
            f"fuel (ml)          {s['fuel_ml']:.3f}\n"
            f"distance (m)       {s['distance_m']:.1f}\n"
            f"L/100km            {s['l_per_100km']:.4f}   (leader {s['leader']['l_per_100km']:.4f})\n"
            f"mean speed (m/s)   {s['mean_speed_m_s']:.3f}\n"
            f"status             {s['status']} after {s['iterations']} iterations ({s['qp_solves']} QPs), "
            f"KKT {s['kkt_residual']:.1e}, worst violation {s['max_violation']:.1e}\n"
            f"gap band           {_band(s)}\n"
            f"solve (s)          {s['solve_s']:.2f} (warm start, the QP closed loop: {s['warm_start_s']:.2f})\n"
        )
        if args.plot:
            sys.stdout.write(f"figure written to {args.plot}\n")


def _band(s: dict) -> str:
    """The softened band's violation, in words."""
    if s["band_violations"] == 0:
        return "kept at every state"
    return (f"left at {s['band_violations']} states (no trajectory keeps it): worst {s['band_below_m']:.3f} m "
            f"below d_min, {s['band_above_m']:.3f} m above d_max")
