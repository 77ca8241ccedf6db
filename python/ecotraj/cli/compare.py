"""``ecotraj compare``: several planners on one scenario; one table (or one JSON object with
``--json``) and optionally the paper's Fig. 3 with every planner overlaid."""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_json_flag, add_scenario_arguments, prepare_outputs, scenario_kwargs

#: A run shorter than this (s) shows no progress bar.
PROGRESS_DELAY_S = 3.0


HELP = "run several planners on one scenario and compare them"
DESCRIPTION = (
    "Run several planners on the same scenario (vehicle, cycle window, road, horizon) in the "
    "Rust closed loop; print each planner's metrics, its saving against the leader and against the "
    "QP, and its solve time. Each planner uses its own settings preset unless --preset or "
    "--w1 ... --d-max are given (they then apply to every planner)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scenario_arguments(p)
    p.add_argument("--planners", default="qp,sqp,nlp", metavar="LIST",
                   help="comma-separated planners: qp, sqp, nlp, ... (default: qp,sqp,nlp)")
    out = p.add_argument_group("output")
    add_json_flag(out)
    out.add_argument("--plot", metavar="FIG.png", help="draw every planner's run as the paper's Fig. 3 to a PNG file")
    bar = out.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show a progress bar on stderr")
    bar.add_argument("--no-progress", dest="progress", action="store_false",
                     help="never show one (default: on a terminal, for runs longer than a few seconds)")


def _progress_bar(enabled: bool):
    """A progress callback over all the runs (tqdm on stderr, shown after a few seconds), and a
    closer."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=0, unit="step", file=sys.stderr, leave=False, delay=PROGRESS_DELAY_S, dynamic_ncols=True)

    def update(done: int, total: int, planner: str) -> None:
        if bar.total != total:
            bar.total = total
        bar.set_description(planner, refresh=False)
        bar.n = done
        bar.refresh()

    return update, bar.close


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj compare`` with the parsed ``args``: one closed loop per planner, the comparison
    table, and the ``--json``/``--plot`` outputs. Returns the exit code, 0. Bad input raises an
    :class:`ecotraj.EcoError` subclass, which :func:`ecotraj.cli.main` turns into one line on stderr
    and exit code 2.
    """
    from ecotraj.compare import compare, parse_planners

    planners = parse_planners(args.planners)
    prepare_outputs({"--plot": args.plot}, plot=bool(args.plot))
    enabled = sys.stderr.isatty() if args.progress is None else args.progress
    progress, close = _progress_bar(enabled)
    kwargs = scenario_kwargs(args)
    try:
        result = compare(
            kwargs.pop("vehicle"), kwargs.pop("cycle"), kwargs.pop("road"), planners=planners,
            horizon=kwargs.pop("horizon"), slope_prediction=kwargs.pop("slope_prediction"),
            start=kwargs.pop("start"), end=kwargs.pop("end"), progress=progress, **kwargs,
        )
    finally:
        close()
    if args.plot:
        result.plot(args.plot)
    if args.json:
        sys.stdout.write(result.to_json() + "\n")
    else:
        sys.stdout.write(result.table())
        if args.plot:
            sys.stdout.write(f"figure written to {args.plot}\n")
    return 0
