"""``ecotraj sumo``: an ecotraj planner drives the ego of a SUMO scenario (bundled or the
user's), or several drivers are compared in the same seeded traffic."""

from __future__ import annotations

import argparse
import sys

from ecotraj.cli._common import add_json_flag, add_planner_arguments


HELP = "drive a vehicle of a SUMO scenario with an ecotraj planner (co-simulation)"
DESCRIPTION = (
    "Run a SUMO scenario in-process (libsumo) with the ego driven at every 0.1 s step by "
    "an ecotraj planner (qp, sqp) or by SUMO's own models (krauss, idm). Needs the sumo extra: "
    "pip install 'ecotraj[sumo]'."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_argument_group("scenario")
    src.add_argument("--list", action="store_true", help="name the bundled scenarios and exit")
    src.add_argument("--scenario", metavar="NAME", help="a bundled scenario (see --list)")
    src.add_argument("--sumocfg", metavar="PATH", help="a user's SUMO configuration")
    src.add_argument("--ego", default="ego", metavar="ID", help="the ego: a vehicle of the scenario's routes (default: ego)")
    src.add_argument("--route", metavar="EDGES",
                     help="add the ego to the scenario on this route (edge ids, comma- or space-separated) "
                     "instead of taking a vehicle of its route files")
    src.add_argument("--depart", type=float, default=0.0, metavar="S", help="with --route: the ego's departure time (default: 0)")
    src.add_argument("--end", type=float, metavar="S", help="stop at this simulated time (default: when the ego arrives)")
    src.add_argument("--seed", type=int, default=42, metavar="N", help="SUMO's random seed (default: 42)")
    d = p.add_argument_group("driver")
    d.add_argument("--driver", default="sqp", metavar="NAME", help="krauss, idm, qp or sqp (default: sqp)")
    d.add_argument("--compare", metavar="LIST", help="run each of these drivers in the same traffic, e.g. krauss,idm,qp,sqp")
    add_planner_arguments(d)
    o = p.add_argument_group("output")
    add_json_flag(o)
    o.add_argument("--csv", metavar="PATH", help="the ego's trajectory, one row per step (single run)")
    o.add_argument("--plot", metavar="PATH", help="with --compare: speed, gap and elevation of every driver (PNG)")


def run(args: argparse.Namespace) -> int:
    from ecotraj._core import InvalidParameterError
    from ecotraj.cli._common import fail

    if args.list:
        from ecotraj.sumo.scenarios import SCENARIOS

        for s in SCENARIOS.values():
            print(f"{s.name:<18}{s.description}")
        return 0
    if (args.scenario is None) == (args.sumocfg is None):
        return fail("give one of --scenario NAME or --sumocfg PATH (see ecotraj sumo --list)")
    if args.route is not None and args.sumocfg is None:
        return fail("--route adds the ego to a user's scenario: give --sumocfg PATH with it")
    if args.csv and args.compare:
        return fail("--csv writes one run's trajectory: drop --compare or --csv")
    if args.plot and not args.compare:
        return fail("--plot draws a comparison: give --compare LIST with it")
    from ecotraj import sumo

    options = dict(vehicle=args.vehicle, horizon=args.horizon, preset=args.preset, end=args.end)
    if args.route is not None:
        edges = [e for e in args.route.replace(",", " ").split() if e]
        if not edges:
            raise InvalidParameterError("invalid parameter `route`: expected edge ids")
        options["add_ego"] = (edges, args.depart)
    if args.compare:
        def progress(name: str) -> None:
            print(f"sumo: running {name}", file=sys.stderr, flush=True)

        c = sumo.compare(args.scenario, sumocfg=args.sumocfg, ego=args.ego, drivers=args.compare, seed=args.seed,
                         progress=None if args.json else progress, **options)
        if args.plot:
            c.plot(args.plot)
        sys.stdout.write(c.to_json() + "\n" if args.json else c.table())
        return 0
    try:
        r = sumo.run(args.scenario, sumocfg=args.sumocfg, ego=args.ego, driver=args.driver, seed=args.seed, **options)
    except sumo.SumoError as e:
        if e.result is not None and args.csv:
            e.result.to_csv(args.csv)
        raise
    if args.csv:
        r.to_csv(args.csv)
    sys.stdout.write(r.to_json() + "\n" if args.json else _report(r))
    return 0


def _report(r) -> str:
    s, e = r.summary, r.summary["ego"]

    def f(x, d=2):
        return "-" if x is None else f"{x:.{d}f}"

    return "\n".join([
        f"SUMO {s['scenario']}: ego `{s['ego_id']}` ({s['vehicle']}) driven by {s['driver']} ({s['sumo_interface']}); "
        f"ended: {s['ended']}",
        f"fuel {f(e['fuel_ml'], 1)} ml ({f(e['l_per_100km'], 3)} L/100km, ecotraj model); SUMO {s['sumo_emission_class']}: "
        f"{f(e['fuel_sumo_ml'], 1)} ml ({f(e['l_per_100km_sumo'], 3)} L/100km)",
        f"travel {f(e['travel_time_s'], 1)} s over {f(e['distance_m'], 0)} m; min gap {f(e['min_gap_m'])} m, "
        f"min TTC {f(e['min_ttc_s'])} s, collisions {e['collisions']}, emergency steps {e['emergency_steps']}, "
        f"SUMO emergency braking {e['sumo_emergency_braking_steps']}, harsh braking {e['harsh_braking_steps']}",
        f"leaders seen {e['leaders_seen']}; followers' mean travel time {f(e['followers_travel_time_s'], 1)} s "
        f"({e['followers_arrived']} of {e['followers']} arrived)",
        f"planner {f(s['planner_ms_per_step'], 3)} ms a step; {f(s['sim_s'], 1)} s simulated in {f(s['wall_s'], 2)} s "
        f"(real-time factor {f(s['real_time_factor'], 1)}; {f(s['real_time_factor_cpu'], 1)} over CPU time)",
    ]) + "\n"
