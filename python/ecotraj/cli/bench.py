"""``ecotraj bench``: the planners' solve times on the same recorded horizon problems (one table,
or one JSON object with ``--json``)."""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_json_flag


HELP = "time the planners on the same recorded horizon problems"
DESCRIPTION = (
    "Record the sqp closed loop's horizon problems once (every step, at each horizon), then "
    "solve that sequence with each planner in order, warm as in the closed loop, and print the median, "
    "p95, p99 and max solve time, the iterations, each planner's ratio to the fastest and whether all "
    "reached the SQP's objective. Rust planners (qp, sqp) are timed in Rust; NLP planners around plan() "
    "in Python. Planners: qp, sqp, qp-handle and sqp-handle (the same through ecotraj.Planner.plan, timed in Python: a host loop's cost), nlp-paper (IPOPT in the paper's configuration), nlp-tuned (IPOPT "
    "tuned; also nlp, as in simulate and compare), nlp-fatrop."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ecotraj.bench import DEFAULT_PLANNERS

    g = p.add_argument_group("scenario")
    g.add_argument("--vehicle", default="truck", metavar="{sedan,truck}|PATH.json", help="vehicle (default: truck)")
    g.add_argument("--cycle", default="HWFET", metavar="NAME|PATH.csv", help="leader's cycle (default: HWFET)")
    g.add_argument("--road", default="steep", metavar="{flat,rolling,steep}|PATH.csv", help="road (default: steep)")
    g.add_argument("--start", type=float, metavar="S",
                   help="cycle time of the first problem (default: the start of the cycle's default window)")
    g.add_argument("--preset", metavar="NAME", help="settings preset of the recorded problems (default: sqp)")
    p.add_argument("--planners", default=DEFAULT_PLANNERS, metavar="LIST",
                   help=f"comma-separated planners (default: {DEFAULT_PLANNERS})")
    p.add_argument("--horizons", default="5,10", metavar="LIST", help="horizons in seconds (default: 5,10: N = 50, 100)")
    p.add_argument("--steps", type=int, default=300, metavar="K", help="problems recorded at each horizon (default: 300)")
    add_json_flag(p)
    p.add_argument("--progress", action="store_true", help="report each planner as it starts on stderr")


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj bench`` with the parsed ``args``: records the problems, times every planner on
    them, prints the table (or one JSON object with ``--json``). Returns the exit code, 0. Bad input raises an
    :class:`ecotraj.EcoError` subclass, which :func:`ecotraj.cli.main` turns into one line on stderr
    and exit code 2.
    """
    from ecotraj.bench import bench

    def progress(name: str, done: int, total: int) -> None:
        if done == 0:
            print(f"bench: {name} on {total} problems", file=sys.stderr, flush=True)

    extra = {} if args.preset is None else {"preset": args.preset}
    result = bench(args.vehicle, args.cycle, args.road, planners=args.planners, horizons=args.horizons,
                   steps=args.steps, start=args.start, progress=progress if args.progress else None, **extra)
    sys.stdout.write(result.to_json() + "\n" if args.json else result.table())
    return 0
