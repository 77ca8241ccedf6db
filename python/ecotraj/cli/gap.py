"""``ecotraj gap``: one planner's gap to the clairvoyant optimum on one scenario, decomposed
into what its objective, its horizon and its forecast cost (``ecotraj.gap``); with ``--out``,
over a grid of scenarios, summed per vehicle."""

from __future__ import annotations

import argparse
import json
import sys

from ecotraj.cli._common import add_forecast_arguments, add_json_flag, add_window_arguments, comma_list, fail


def _horizons(text: str) -> list[float]:
    try:
        out = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid list of horizons: {text!r}") from None
    if not out or any(not h > 0 for h in out):
        raise argparse.ArgumentTypeError(f"invalid list of horizons: {text!r} (each > 0 s)")
    return out


HELP = "decompose a planner's gap to the clairvoyant optimum (objective, horizon, forecast)"
DESCRIPTION = (
    "From the fuel bound upwards: the whole-window optimum of the planner's own objective, the "
    "planner with a perfect preview of the leader (non-causal) at each preview horizon, and the planner as it "
    "runs with its forecast. Each row: L/100km, % above the bound, ACC violations, emergency steps, RMS "
    "acceleration. With --out DIR, over the grid of --vehicles x --cycles x --roads: one JSON file a "
    "scenario in DIR (a stopped grid resumes), and the rows summed per vehicle."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_window_arguments(p)
    a = p.add_argument_group("planner")
    a.add_argument("--planner", default="sqp", metavar="NAME", help="planner (default: sqp)")
    a.add_argument("--preset", metavar="NAME", help="settings preset (default: the planner's)")
    a.add_argument("--horizon", type=float, default=5.0, metavar="S", help="horizon of the 'as run' row (default: 5)")
    add_forecast_arguments(a, "; in the preview rows and the 'as run' row")
    a.add_argument("--preview-horizons", type=_horizons, default=[5.0, 10.0, 20.0, 50.0], metavar="H,..",
                   help="horizons of the perfect-preview rows (s) (default: 5,10,20,50)")
    g = p.add_argument_group("grid (with --out)")
    g.add_argument("--out", metavar="DIR", help="decompose the grid into DIR, one VEHICLE_CYCLE_ROAD.json a scenario")
    for flag, kind in (("--vehicles", "vehicles"), ("--cycles", "cycles"), ("--roads", "roads")):
        g.add_argument(flag, type=comma_list(kind), metavar=kind[0].upper() + ",..",
                       help=f"the grid's {kind} (default: the --{kind[:-1]} flag's)")
    g.add_argument("--jobs", type=int, metavar="N", help="scenarios at a time (default: 1)")
    out = p.add_argument_group("output")
    add_json_flag(out)


def run(args: argparse.Namespace) -> int:
    from ecotraj.gap import as_dicts, decompose, markdown
    from ecotraj.simulation import _json_safe

    if args.dt <= 0:
        return fail("--dt must be > 0")
    if args.horizon <= 0:
        return fail("--horizon must be > 0")
    if args.out is None:
        given = [f"--{k}" for k in ("vehicles", "cycles", "roads", "jobs") if getattr(args, k) is not None]
        if given:
            return fail(f"{', '.join(given)} {'needs' if len(given) == 1 else 'need'} --out DIR")
    else:
        return _run_grid(args)
    rows = decompose(args.vehicle, args.cycle, args.road, args.planner, horizon=args.horizon,
                     forecast=args.forecast, terminal_cost=args.terminal_cost, preset=args.preset,
                     start=args.start, end=args.end, dt=args.dt,
                     preview_horizons=args.preview_horizons,
                     progress=None if args.json else (lambda label: print(f"solving: {label}", file=sys.stderr)))
    if args.json:
        obj = {"vehicle": args.vehicle, "cycle": args.cycle, "road": args.road, "planner": args.planner,
               "rows": as_dicts(rows)}
        sys.stdout.write(json.dumps(_json_safe(obj), allow_nan=False) + "\n")
    else:
        sys.stdout.write(markdown(rows))
    return 0


def _run_grid(args: argparse.Namespace) -> int:
    from ecotraj.gap import as_dicts, decompose_grid, markdown, summed
    from ecotraj.simulation import _json_safe

    if args.jobs is not None and args.jobs < 1:
        return fail("--jobs must be >= 1")
    grid = decompose_grid(args.vehicles or [args.vehicle], args.cycles or [args.cycle], args.roads or [args.road],
                          args.planner, out=args.out, jobs=args.jobs or 1,
                          progress=None if args.json else (lambda s: print(f"solving: {' '.join(map(str, s))}",
                                                                           file=sys.stderr)),
                          horizon=args.horizon, forecast=args.forecast, terminal_cost=args.terminal_cost,
                          preset=args.preset, start=args.start, end=args.end, dt=args.dt,
                          preview_horizons=args.preview_horizons)
    sums = summed(grid)
    if args.json:
        obj = {"planner": args.planner, "out": args.out,
               "scenarios": [{"vehicle": v, "cycle": c, "road": r, "rows": as_dicts(rows)}
                             for (v, c, r), rows in grid.items()],
               "sums": {v: as_dicts(rows) for v, rows in sums.items()}}
        sys.stdout.write(json.dumps(_json_safe(obj), allow_nan=False) + "\n")
        return 0
    for vehicle, rows in sums.items():
        count = sum(1 for k in grid if k[0] == vehicle)
        sys.stdout.write(f"{vehicle}, {count} scenarios summed (each in {args.out}):\n\n" + markdown(rows) + "\n")
    return 0
