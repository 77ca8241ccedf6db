"""Runs the C example (examples/c/plan.c) on recorded horizon problems and checks its plans
against the Rust planners' (through ecotraj's Python bindings, a separate path into the same
planners): the same problem through the C structs must give the same plan.

Usage: python examples/c/check_plan.py PLAN_BINARY tests/fixtures/horizon_problems.json
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile

import numpy as np

import ecotraj

#: Problems checked per planner: one of each kind (stop, even, braking, gap, hill) and cycle.
PER_KIND = 1
STATUS = ("converged", "infeasible_softened", "max_iterations", "failed")


def problem_text(p: dict) -> str:
    """The problem in plan.c's "key value" format."""
    scal = {"dt": p["dt"], "s0": p["s0"], "v0": p["v0"], "a_prev": p["a_prev"], **p["weights"],
            "d_min": p["band"]["d_min"], "d_max": p["band"]["d_max"], "time_headway": p["band"]["time_headway"],
            "a_min": p["a_min"], "a_max": p["a_max"]}
    veh = p["vehicle"]
    scal.update({k: veh[k] for k in ("k1", "k2", "k3", "v_max", "u_max", "b_max")})
    scal.update({f"o{k}": x for k, x in enumerate(veh["fuel"]["o"])})
    scal.update({f"c{k}": x for k, x in enumerate(veh["fuel"]["c"])})
    scal["idle_rate"] = veh["fuel"]["idle_rate"]
    scal["jerk_max"] = p.get("jerk_max") or 0.0  # 0: none
    scal["terminal_leader_decel"] = (p.get("terminal") or {}).get("leader_decel", 0.0)
    cost = p.get("terminal_cost") or {"kind": "energy-credit", "scale": 0.0}
    if cost["kind"] != "energy-credit":
        raise ValueError(f"the C problem has no {cost['kind']} terminal cost")
    scal["terminal_energy_credit"] = cost["scale"]
    lines = ["problem"] + [f"{k} {float(x)!r}" for k, x in scal.items()]
    for k in ("leader_s", "leader_v", "grade"):
        lines.append(f"{k} {len(p[k])} " + " ".join(repr(float(x)) for x in p[k]))
    return "\n".join(lines + ["end"]) + "\n"


def protocol_dict(p: dict) -> dict:
    """The recorded (nested) problem as the flat dict ecotraj.solve_horizon takes."""
    veh, fuel = p["vehicle"], p["vehicle"]["fuel"]
    return {**p, **p["weights"], **p["band"], **{k: veh[k] for k in ("k1", "k2", "k3", "v_max", "u_max", "b_max")},
            "fuel_o": fuel["o"], "fuel_c": fuel["c"], "idle_rate": fuel["idle_rate"],
            "leader_decel": (p.get("terminal") or {}).get("leader_decel")}


def parse_plans(out: str) -> list[dict]:
    plans: list[dict] = []
    for line in out.splitlines():
        head, *rest = line.split()
        if head == "plan":
            plans.append({"status": STATUS[int(rest[0])], "iterations": int(rest[1]), "objective": float(rest[2])})
        else:
            plans[-1][head] = np.array([float(x) for x in rest])
    return plans


def main(binary: str, fixture: str) -> int:
    with open(fixture, encoding="utf-8") as f:
        entries = json.load(f)["problems"]
    seen: dict[tuple, int] = {}
    problems = []
    for e in entries:
        key = (e["kind"], e["cycle"], e["road"])
        if seen.get(key, 0) < PER_KIND:
            seen[key] = seen.get(key, 0) + 1
            p = dict(e["problem"])
            if len(problems) % 2 == 1:  # every other one with the default presets' safety rows
                p["jerk_max"], p["terminal"] = 1.0, {"leader_decel": 3.0}
            problems.append(p)
    bad = 0
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write("".join(problem_text(p) for p in problems))
        path = f.name
    for planner in ("qp", "sqp"):
        run = subprocess.run([binary, planner, path], capture_output=True, text=True, check=False)
        if run.returncode != 0:
            print(f"{binary} {planner}: exit {run.returncode}: {run.stderr.strip()}", file=sys.stderr)
            return 1
        plans = parse_plans(run.stdout)
        if len(plans) != len(problems):
            print(f"{planner}: {len(plans)} plans for {len(problems)} problems", file=sys.stderr)
            return 1
        worst = 0.0
        for i, (p, c) in enumerate(zip(problems, plans)):
            r = ecotraj.solve_horizon(planner, protocol_dict(p))
            same = (c["status"] == r["status"] and c["iterations"] == r["iterations"]
                    and np.allclose(c["a"], r["a"], rtol=0, atol=1e-12) and np.allclose(c["v"], r["v"], rtol=0, atol=1e-12)
                    and abs(c["objective"] - r["objective"]) <= 1e-12 * max(1.0, abs(r["objective"])))
            worst = max(worst, float(np.max(np.abs(c["a"] - r["a"]))))
            if not same:
                bad += 1
                print(f"{planner} problem {i}: C plan differs from the Rust planner's "
                      f"({c['status']} vs {r['status']}, max |da| {np.max(np.abs(c['a'] - r['a'])):.3g})", file=sys.stderr)
        print(f"C example, planner {planner}: {len(problems)} recorded problems, plans equal to the Rust planner's "
              f"(max |a_C - a_Rust| = {worst:.3g} m/s^2)" if bad == 0 else f"{planner}: {bad} plans differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
