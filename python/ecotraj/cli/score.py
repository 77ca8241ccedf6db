"""``ecotraj score``: score a saved trajectory (``ecotraj simulate --csv``) with energy models
the planner did not optimise."""

from __future__ import annotations

import argparse
import json
import sys

from ecotraj.cli._common import add_json_flag


HELP = "score a saved trajectory with energy models (engine map, FASTSim, SUMO)"
DESCRIPTION = (
    "Score a trajectory CSV written by `ecotraj simulate --csv` (columns time_s, v_m_s, a_m_s2, "
    "grade_rad; the leader from leader_s_m and leader_v_m_s when there) with each scorer."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("trajectory", metavar="TRAJ.csv", help="trajectory CSV (ecotraj simulate --csv)")
    p.add_argument("--vehicle", default="truck", metavar="{sedan,truck}|PATH.json",
                   help="the vehicle that drove it (default: truck)")
    p.add_argument("--road", default="flat", metavar="{flat,rolling,steep}|PATH.csv",
                   help="the road it was driven on, for the leader's grade (checked against the grade column) "
                   "(default: flat)")
    p.add_argument("--scorer", default="engine-map", metavar="S,..",
                   help="scorers: polynomial, engine-map, fastsim, fastsim-shipped, sumo-emissions (default: engine-map)")
    add_json_flag(p)


def run(args: argparse.Namespace) -> int:
    """Runs ``ecotraj score`` with the parsed ``args``: reads the trajectory, scores the ego (and the
    leader, where the CSV has it) with each scorer, prints the fuel and L/100km or the ``--json``.
    Returns the exit code, 0. Bad input raises an :class:`ecotraj.EcoError` subclass, which
    :func:`ecotraj.cli.main` turns into one line on stderr and exit code 2.
    """
    from ecotraj import scoring
    from ecotraj.simulation import _json_safe, load_vehicle

    scorers = scoring.parse_scorers(args.scorer)
    vehicle = load_vehicle(args.vehicle)
    traj = scoring.read_trajectory_csv(args.trajectory)
    scoring.check_road(traj, args.road, args.trajectory)
    ego = {k: traj[k] for k in ("time", "v", "a", "grade")}
    leader = scoring.leader_of_csv(traj, args.road)
    scores = {name: scoring.score_run(name, vehicle, ego, leader) for name in scorers}
    if args.json:
        out = {"trajectory": args.trajectory, "vehicle": vehicle.name, "road": args.road, "scores": scores}
        sys.stdout.write(json.dumps(_json_safe(out), allow_nan=False) + "\n")
        return 0
    for name, sc in scores.items():
        if "kwh" in sc:
            line = f"{name:<16} {sc['kwh']:.4f} kWh, {sc['kwh_per_100km']:.4f} kWh/100km"
            if "leader_kwh_per_100km" in sc:
                line += f"; leader {sc['leader_kwh_per_100km']:.4f} kWh/100km, {sc['saving_vs_leader_pct']:+.2f} % vs leader"
        else:
            line = f"{name:<16} {sc['fuel_ml']:.2f} ml, {sc['l_per_100km']:.4f} L/100km"
            if "leader_l_per_100km" in sc:
                line += f"; leader {sc['leader_l_per_100km']:.4f} L/100km, {sc['saving_vs_leader_pct']:+.2f} % vs leader"
        sys.stdout.write(line + f" ({sc['flagged_steps']} steps flagged)\n")
    return 0
