"""``ecotraj simulate``: one closed-loop run; a readable summary, or one JSON object with
``--json``; optionally the trajectory as CSV and the paper's Fig. 3 as PNG."""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_json_flag, add_scenario_arguments, prepare_outputs, progress_bar, scenario_kwargs


HELP = "run one closed loop and print its summary"
DESCRIPTION = "Run one closed loop: the ego follows the leader driving a cycle on a road."


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scenario_arguments(p)
    p.add_argument("--planner", default="qp", metavar="NAME", help="planner: qp, sqp, nlp, ... (default: qp)")
    p.add_argument("--fuel-model", dest="fuel_model", metavar="MODEL.json",
                   help="the vehicle's fuel model from a file written by `ecotraj fit --out` (default: the vehicle's own)")
    p.add_argument("--score", metavar="S,..",
                   help="also score the run with these energy models (polynomial, engine-map, fastsim, fastsim-shipped, "
                   "sumo-emissions); JSON: a `scores` object keyed by scorer")
    out = p.add_argument_group("output")
    add_json_flag(out, " (the summary)")
    out.add_argument("--csv", metavar="TRAJ.csv", help="write the per-step trajectory to a CSV file")
    out.add_argument("--plot", metavar="FIG.png", help="draw the run as the paper's Fig. 3 to a PNG file")
    out.add_argument("--progress", action="store_true", help="show a progress bar on stderr")
    out.add_argument("--optimum", action="store_true",
                     help="also solve the window's clairvoyant optimum and report the run's gap to it "
                     "(JSON: optimum_l_per_100km, gap_to_optimum_pct)")


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj simulate`` with the parsed ``args``: checks every output path first, runs the
    closed loop, prints the summary (text or ``--json``) and writes ``--csv``, ``--plot`` and the
    optional optimum and scores. Returns the exit code, 0. Bad input raises an
    :class:`ecotraj.EcoError` subclass, which :func:`ecotraj.cli.main` turns into one line on stderr
    and exit code 2.
    """
    import ecotraj
    from ecotraj.cli.report import format_summary

    prepare_outputs({"--csv": args.csv, "--plot": args.plot}, plot=bool(args.plot))
    scorers = []
    if args.score:
        from ecotraj.scoring import parse_scorers

        scorers = parse_scorers(args.score)
    progress, close = progress_bar(args.progress, "simulate")
    try:
        result = ecotraj.simulate(
            planner=args.planner, progress=progress, fuel_model=args.fuel_model, **scenario_kwargs(args)
        )
    finally:
        close()
    if args.optimum:
        from ecotraj.optimum import optimum

        w = result.summary["window_s"]
        # The bound under the run's own limits: its preset (band, acceleration range) with the
        # same overrides.
        bound = optimum(args.vehicle, args.cycle, args.road, start=w[0], end=w[1], dt=args.dt,
                        preset=result.summary["settings"]["preset"], d_min=args.d_min, d_max=args.d_max)
        result.summary["optimum_l_per_100km"] = bound.summary["l_per_100km"]
        result.summary["optimum_fuel_ml"] = bound.summary["fuel_ml"]
        result.summary["optimum_status"] = bound.summary["status"]
        result.summary["gap_to_optimum_pct"] = bound.gap_pct(result.summary["ego"]["l_per_100km"])
    if scorers:
        result.summary["scores"] = {name: result.score(name) for name in scorers}
    if args.csv:
        result.to_csv(args.csv)
    if args.plot:
        from ecotraj.plots import plot_runs

        plot_runs([result], args.plot)
    if args.json:
        sys.stdout.write(result.to_json() + "\n")
    else:
        sys.stdout.write(format_summary(result))
        if args.optimum:
            s = result.summary
            sys.stdout.write(f"optimum                {s['optimum_l_per_100km']:.4f} L/100km ({s['optimum_status']}); "
                             f"this run {s['gap_to_optimum_pct']:.2f} % above it\n")
        for name, sc in result.summary.get("scores", {}).items():
            unit = "kWh/100km" if "kwh" in sc else "L/100km"
            key = "kwh_per_100km" if "kwh" in sc else "l_per_100km"
            sys.stdout.write(f"{name:<22} {sc[key]:.4f} {unit}, leader {sc['leader_' + key]:.4f}: "
                             f"{sc['saving_vs_leader_pct']:+.2f} % vs leader ({sc['flagged_steps']} steps flagged)\n")
        for what, path in (("trajectory", args.csv), ("figure", args.plot)):
            if path:
                sys.stdout.write(f"{what} written to {path}\n")
    return 0
