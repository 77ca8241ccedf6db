"""``ecotraj gap``: one planner's gap to the clairvoyant optimum on one scenario, decomposed
into what its objective, its horizon and its forecast cost (``ecotraj.gap``)."""

from __future__ import annotations

import argparse
import json
import sys

from ecotraj.cli._common import add_forecast_arguments, add_json_flag, add_window_arguments, fail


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
    "acceleration."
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
    out = p.add_argument_group("output")
    add_json_flag(out)


def run(args: argparse.Namespace) -> int:
    from ecotraj.gap import as_dicts, decompose, markdown
    from ecotraj.simulation import _json_safe

    if args.dt <= 0:
        return fail("--dt must be > 0")
    if args.horizon <= 0:
        return fail("--horizon must be > 0")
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
