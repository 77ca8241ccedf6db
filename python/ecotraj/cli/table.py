"""``ecotraj table``: run a grid of closed loops (by default the paper's full grid with its
weights) in parallel, resumably, and write the paper's Table I and Table II, runs.csv and
the figures into one folder."""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Optional

from ecotraj.cli._common import comma_list, fail

DESCRIPTION = """\
Run a grid of closed loops and write the paper's tables. Defaults: the paper's full grid
(2 vehicles x 6 cycles x 3 roads x 3 planners x 2 horizons x slope prediction on/off = 432
runs) with its weights (planner qp: preset qp; sqp and nlp: preset sqp).

Every finished run is appended to DIR/runs.jsonl as it ends (one JSON line, on disk before
the next); a rerun with the same --out skips the runs already there (keyed by every input),
so an interrupted sweep (Ctrl-C, kill) resumes where it stopped. A run that raises is
recorded as failed with its error and the sweep goes on.

Writes in DIR: runs.jsonl (the journal), runs.csv (one row per run, its inputs, settings and
every metric of the run and of its leader), table1.md/.csv (per agent, summed over cycles and
roads), table2.md/.csv (SQP and NLP vs QP), fig3_*.png (chosen runs) and
saving_vs_solve_time.png. Exit code 0; 1 if some runs of the grid failed; 2 bad input; 3 if
the sweep ended with runs of the grid not recorded (a Dask cluster lost them, its scheduler
went away): the same command runs them; 130 interrupted.

On a Dask cluster (--scheduler), a run lost with its worker is submitted again (twice at
most); a run the cluster could not finish is left unrecorded, never journalled as failed."""

WEIGHTS_HELP = """TOML file of settings: top-level keys for every planner, a [planner] table for one
(keys preset, w1, w2, w3, d_min, d_max, d_init, time_headway), e.g. d_min = 20 / d_max = 320 /
d_init = 60 / [sqp] w3 = 2"""


#: The exit code of a sweep that ended with runs of its grid not recorded.
EXIT_UNFINISHED = 3


def _resume_command(args: argparse.Namespace) -> str:
    import shlex

    argv = getattr(args, "argv", None)
    argv = list(sys.argv[1:] if argv is None else argv)
    return " ".join(shlex.quote(a) for a in ["ecotraj", *argv])


def _on_off(text: str) -> bool:
    t = text.lower()
    if t in ("on", "true", "yes", "1"):
        return True
    if t in ("off", "false", "no", "0"):
        return False
    raise ValueError(text)


def _fade(text: str) -> Optional[float]:
    return None if text.lower() == "none" else float(text)


HELP = "run a grid of closed loops and write the paper's Table I and II"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ecotraj.sweep import PAPER_GRID

    p.formatter_class = argparse.RawDescriptionHelpFormatter
    g = p.add_argument_group("grid (comma-separated lists; default: the paper's)")
    g.add_argument("--vehicles", type=comma_list("vehicles"), default=list(PAPER_GRID["vehicles"]), metavar="V,..",
                   help="vehicle presets or JSON files (default: sedan,truck)")
    g.add_argument("--cycles", type=comma_list("cycles"), default=list(PAPER_GRID["cycles"]), metavar="C,..",
                   help="bundled cycles or CSV files (default: all six bundled cycles)")
    g.add_argument("--roads", type=comma_list("roads"), default=list(PAPER_GRID["roads"]), metavar="R,..",
                   help="road profiles or CSV files (default: flat,rolling,steep)")
    g.add_argument("--planners", type=comma_list("planners"), default=list(PAPER_GRID["planners"]), metavar="P,..",
                   help="planners (default: qp,sqp,nlp)")
    g.add_argument("--horizons", type=comma_list("horizons", float), default=list(PAPER_GRID["horizons"]), metavar="H,..",
                   help="horizons in s (default: 5,10)")
    g.add_argument("--slope-prediction", dest="slope_predictions", type=comma_list("slope-prediction values", _on_off),
                   default=list(PAPER_GRID["slope_predictions"]), metavar="on,off",
                   help="slope prediction on and/or off ('off' are the paper's F agents) (default: on,off)")
    g.add_argument("--presets", choices=("paper", "default"), default="paper",
                   help="settings presets: 'paper' (the paper's problems, Table I: paper-qp, paper-nlp) or "
                   "'default' (qp, sqp, nlp: plans with the jerk limit and the terminal safe-stopping "
                   "condition) (default: paper)")
    g.add_argument("--forecast", dest="forecasts", type=comma_list("forecasts"), default=["preset"],
                   metavar="F,..", help="leader forecasts to run every agent with: preset (each planner's preset's "
                   "own: preview for v2v, constant-acceleration for the others), constant-speed, "
                   "constant-acceleration, decaying-acceleration[:T], preview (non-causal), learned; a forecast "
                   "other than constant-acceleration is named in the agent, e.g. 'Truck-SQP-5 [preview]' "
                   "(default: preset)")
    g.add_argument("--terminal-cost", dest="terminal_costs", type=comma_list("terminal costs"), default=["preset"],
                   metavar="T,..", help="terminal costs to run every agent with: preset (each planner's preset's "
                   "own: energy-credit:0.5 for the default family's sqp and nlp, none for the others), none, "
                   "energy-credit[:SCALE], end-speed:WEIGHT; one other than none is named in the agent "
                   "(default: preset)")
    g.add_argument("--tracking-fade", dest="tracking_fades", type=comma_list("forecast fades", _fade), default=[None],
                   metavar="S,..", help="forecast fades to run every agent with: none (the default) or a time "
                   "constant S (s): the speed-tracking weight of the stage t s ahead is w1 exp(-t / S); one "
                   "other than none is named in the agent, e.g. 'Truck-SQP-20 [fade:5]'")
    g.add_argument("--weights-file", metavar="W.toml", help=WEIGHTS_HELP)
    g.add_argument("--start", type=float, metavar="S", help="window start for every cycle, s of cycle time (default: each cycle's)")
    g.add_argument("--end", type=float, metavar="S", help="window end for every cycle (default: each cycle's)")
    g.add_argument("--dt", type=float, default=0.1, metavar="S", help="step (s) (default: 0.1)")
    g.add_argument("--score", metavar="S,..",
                   help="also score every run with these energy models (polynomial, engine-map, fastsim, "
                   "fastsim-shipped, sumo-emissions) and write their savings in table1_scores.md/.csv")
    r = p.add_argument_group("running")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (also the resume point)")
    r.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="parallel runs on this machine (default: the number of CPUs)")
    r.add_argument("--executor", choices=("auto", "threads", "processes"), default="auto",
                   help="auto: threads for Rust planners (they release the GIL), processes when the grid has nlp")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler (tcp://HOST:PORT) to run on instead of this machine (pip install 'ecotraj[dask]')")
    r.add_argument("--retry-failed", action="store_true", help="run again the runs recorded as failed")
    r.add_argument("--report-only", action="store_true", help="run nothing: write the tables from the runs already recorded")
    r.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    r.add_argument("--no-bound", dest="bound", action="store_false",
                   help="no clairvoyant bound per scenario (by default each (vehicle, cycle, road, window) gets "
                   "one, journalled in bounds.jsonl, and the tables give each run's L/100km above it)")
    o = p.add_argument_group("figures")
    o.add_argument("--fig3", action="append", metavar="VEHICLE:CYCLE:ROAD",
                   help="draw Fig. 3 (every planner of the grid at the first horizon, slope prediction on) for this "
                   "scenario; repeatable; 'none' for no Fig. 3 (default: each vehicle on the first cycle and the last road)")


def _fig3_scenarios(args: argparse.Namespace) -> list[tuple[str, str, str]]:
    if not args.fig3:
        return [(v, args.cycles[0], args.roads[-1]) for v in args.vehicles]
    out = []
    for item in args.fig3:
        if item.lower() == "none":
            return []
        parts = item.split(":")
        if len(parts) != 3:
            from ecotraj import InvalidParameterError

            raise InvalidParameterError(f"invalid --fig3 {item!r}: expected VEHICLE:CYCLE:ROAD")
        out.append(tuple(parts))
    return out


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj table`` with the parsed ``args``: the sweep (local or on a Dask scheduler), then
    the tables and figures in ``--out``. Returns the exit code: 0, 1 when some runs failed, 3 when
    runs of the grid are left unrecorded (the message names the command that resumes). Bad input
    raises an :class:`ecotraj.EcoError` subclass, which :func:`ecotraj.cli.main` turns into one line
    on stderr and exit code 2.
    """
    from ecotraj import InvalidParameterError, sweep

    if args.jobs < 1:
        raise InvalidParameterError(f"invalid --jobs {args.jobs}: must be >= 1")
    from ecotraj.cli._common import prepare_outputs

    prepare_outputs({}, {"--out": args.out}, plot=True)  # the tables come with figures
    if args.scheduler:
        from ecotraj.extras import require

        require("dask", "a Dask scheduler (--scheduler)")
    weights = sweep.load_weights(args.weights_file) if args.weights_file else None
    scorers = []
    if args.score:
        from ecotraj.scoring import parse_scorers

        scorers = parse_scorers(args.score)
    specs = sweep.make_grid(args.vehicles, args.cycles, args.roads, args.planners, args.horizons,
                            args.slope_predictions, weights=weights, start=args.start, end=args.end, dt=args.dt,
                            presets=args.presets, scorers=scorers, forecasts=args.forecasts,
                            terminal_costs=args.terminal_costs, tracking_fades=args.tracking_fades)
    scenarios = _fig3_scenarios(args)
    fig_specs = [s for s in specs if (s.vehicle, s.cycle, s.road) in set(scenarios)
                 and s.horizon_s == specs[0].horizon_s and s.slope_prediction == args.slope_predictions[0]]
    t0 = time.perf_counter()
    from ecotraj import tables

    try:
        if not args.report_only:
            report = sweep.run_sweep(specs, args.out, jobs=args.jobs, executor=args.executor,
                                     scheduler=args.scheduler, retry_failed=args.retry_failed,
                                     progress=args.progress, keep_trajectories=[s.key for s in fig_specs])
            print(f"{report.total} runs in the grid: {report.skipped} already done, {report.ran} run now "
                  f"({report.failed} failed) in {report.wall_s:.1f} s on {report.executor}", file=sys.stderr)
            if args.bound:
                b = sweep.run_bounds(specs, args.out, retry_failed=args.retry_failed)
                print(f"{b.total} bounds (one per scenario): {b.skipped} already done, {b.ran} computed now "
                      f"({b.failed} failed or not converged: their runs have no gap) in {b.wall_s:.1f} s",
                      file=sys.stderr)
        written = tables.write_reports(specs, args.out, fig3=fig_specs, bound=args.bound)
    except KeyboardInterrupt:
        # Wherever Ctrl-C lands (a run, a bound, the figures), the tables of what is done are
        # written (no figures: they are slow and may need runs); then exit 130.
        if not os.path.isdir(args.out):  # stopped before the sweep made its folder
            raise
        tables.write_reports(specs, args.out, fig3=[], figures=False, bound=args.bound)
        print(f"ecotraj: stopped; the finished runs{' and bounds' if args.bound else ''} are in {args.out} "
              "(tables of them written); the same command resumes", file=sys.stderr)
        raise
    sys.stdout.write(written.table1_md)
    sys.stdout.write("\n")
    if scorers:
        sys.stdout.write(_write_score_tables(specs, args.out, scorers))
        sys.stdout.write("\n")
    sys.stdout.write(written.table2_md)
    sys.stdout.write(f"\nwritten to {args.out}: {', '.join(written.files)} ({time.perf_counter() - t0:.1f} s)\n")
    if written.missing and not args.report_only:
        print(f"ecotraj: unfinished: {written.missing} runs of the grid are not recorded; to run them: "
              f"{_resume_command(args)}", file=sys.stderr)
        return EXIT_UNFINISHED
    if written.missing:
        print(f"ecotraj: {written.missing} runs of the grid are not recorded yet", file=sys.stderr)
    if written.failed:
        print(f"ecotraj: {written.failed} runs of the grid failed (status and error in runs.csv); "
              "--retry-failed runs them again", file=sys.stderr)
        return 1
    return 0


def _write_score_tables(specs, out: str, scorers) -> str:
    """table1_scores.md/.csv: each agent's savings under every scorer, over all runs and per
    cycle kind; returns the markdown."""
    from ecotraj.journal import atomic_write_text
    from ecotraj.scoring import tables as st
    from ecotraj.sweep import records_for

    records = records_for(specs, out)
    rows = st.score_rows(specs, records, scorers) + st.score_rows(specs, records, scorers, by_kind=True)
    md = st.markdown(rows, scorers, "Savings under each scorer (from sums over the runs)")
    atomic_write_text(os.path.join(out, "table1_scores.md"), md)
    atomic_write_text(os.path.join(out, "table1_scores.csv"), st.csv_text(rows, scorers))
    return md


if __name__ == "__main__":  # pragma: no cover
    sys.exit(fail("run as `ecotraj table`"))
