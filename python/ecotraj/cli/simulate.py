"""``ecotraj simulate``: one closed-loop run; a readable summary, or one JSON object with
``--json``; optionally the trajectory as CSV and the paper's Fig. 3 as PNG."""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_scenario_arguments, progress_bar, scenario_kwargs


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run one closed loop and print its summary",
        description="Run one closed loop: the ego follows the leader driving a cycle on a road.",
    )
    add_scenario_arguments(p)
    p.add_argument("--planner", default="qp", metavar="NAME", help="planner: qp, sqp, nlp, ... (default: qp)")
    p.add_argument("--fuel-model", dest="fuel_model", metavar="MODEL.json",
                   help="the vehicle's fuel model from a file written by `ecotraj fit --out` (default: the vehicle's own)")
    out = p.add_argument_group("output")
    out.add_argument("--json", action="store_true", help="print exactly one JSON object (the summary) on stdout")
    out.add_argument("--csv", metavar="TRAJ.csv", help="write the per-step trajectory to a CSV file")
    out.add_argument("--plot", metavar="FIG.png", help="draw the run as the paper's Fig. 3 to a PNG file")
    out.add_argument("--progress", action="store_true", help="show a progress bar on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import ecotraj
    from ecotraj.cli.report import format_summary

    progress, close = progress_bar(args.progress, "simulate")
    try:
        result = ecotraj.simulate(
            planner=args.planner, progress=progress, fuel_model=args.fuel_model, **scenario_kwargs(args)
        )
    finally:
        close()
    if args.csv:
        result.to_csv(args.csv)
    if args.plot:
        from ecotraj.plots import plot_runs

        plot_runs([result], args.plot)
    if args.json:
        sys.stdout.write(result.to_json() + "\n")
    else:
        sys.stdout.write(format_summary(result))
        for what, path in (("trajectory", args.csv), ("figure", args.plot)):
            if path:
                sys.stdout.write(f"{what} written to {path}\n")
    return 0
