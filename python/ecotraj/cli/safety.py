"""``ecotraj safety``: run a planner on the safety scenario library and check it."""

from __future__ import annotations

import argparse
import json
import sys

from ecotraj.cli._common import add_forecast_arguments, add_json_flag, add_planner_arguments, add_tracking_fade_argument


HELP = "run a planner on the safety scenario library and check each expectation"
DESCRIPTION = (
    "Run a planner on each leader of the safety scenario library (flat road) and check what an "
    "ACC must do there: no emergency braking, the gap at least d_min and jerk within the comfort limit "
    "where the leader brakes within the comfort limits; no collision, one emergency episode at most and no "
    "alternation of modes where it does not. Exits 1 if any scenario fails."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planner", default="sqp", metavar="NAME", help="planner: qp, sqp, nlp (default: sqp)")
    add_planner_arguments(p)
    add_forecast_arguments(p)
    add_tracking_fade_argument(p)
    p.add_argument("--scenario", metavar="NAME,..", help="scenarios to run (default: all; see --list)")
    p.add_argument("--list", action="store_true", help="print the scenarios' names and exit")
    add_json_flag(p)


def run(args: argparse.Namespace) -> int:
    from ecotraj.safety import check_safety, scenario_names
    from ecotraj.simulation import _json_safe

    if args.list:
        sys.stdout.write("\n".join(scenario_names()) + "\n")
        return 0
    names = None if args.scenario is None else [s.strip() for s in args.scenario.split(",") if s.strip()]
    runs = check_safety(args.planner, args.vehicle, args.horizon, preset=args.preset, scenarios=names,
                        forecast=args.forecast, terminal_cost=args.terminal_cost,
                        tracking_fade=args.tracking_fade)
    passed = all(not r["failures"] for r in runs)
    if args.json:
        out = {"planner": args.planner, "vehicle": args.vehicle, "horizon_s": args.horizon,
               "forecast": runs[0]["forecast"] if runs else args.forecast,
               "terminal_cost": runs[0]["terminal_cost"] if runs else args.terminal_cost,
               "tracking_fade": runs[0]["tracking_fade"] if runs else args.tracking_fade, "passed": passed, "runs": runs}
        sys.stdout.write(json.dumps(_json_safe(out), allow_nan=False) + "\n")
        return 0 if passed else 1
    for r in runs:
        e = r["ego"]
        verdict = "pass" if not r["failures"] else "FAIL: " + "; ".join(r["failures"])
        sys.stdout.write(
            f"{r['scenario']:<22} emergency {e['emergency_steps']:3d} steps / {e['emergency_episodes']} episodes, "
            f"min gap {e['min_gap_m']:6.2f} m, max jerk {e['max_jerk_m_s3']:5.2f} m/s^3, "
            f"max decel {e['max_decel_m_s2']:4.2f} m/s^2: {verdict}\n"
        )
    return 0 if passed else 1
