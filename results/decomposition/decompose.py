"""Usage: python results/decomposition/decompose.py (from the repository's root).

The gap to the clairvoyant bound, decomposed over the grid (2 vehicles x 6 cycles x flat and
steep roads, paper windows), for the `sqp` and `qp` planners with their default presets:

- bound: the fuel bound (`ecotraj optimum`);
- objective: the whole-window optimum of the planner's own objective, the leader known
  (`ecotraj optimum --objective mpc`): what the objective costs;
- preview H: the planner with a perfect preview of the leader over its horizon (non-causal):
  what the horizon costs, against the objective's optimum;
- as run: the planner with its own causal forecast (constant acceleration) at H = 5 s: what
  the forecast costs, against preview at 5 s.

Sources (each folder's commands are in RESULTS.md): the bounds of results/terminal_cost and
results/terminal_cost_heldout; the sqp planner's runs there (preview and as run at 5/10/20 s,
`energy-credit:0.5`, the preset's) and in results/preview_h50* (50 s); its objective's optima
in results/decomposition/objective_sqp; the qp planner's rows from `ecotraj gap --planner qp
--out results/decomposition/qp`. Sums per split and vehicle as in the other tables
(summed fuel over summed distance against the bounds' sums); RMS acceleration weighted by
the window's duration; ACC violations are steps outside the band (either side), of which
`below d_min` on the lower side."""
import glob
import json
import os
import sys
from collections import defaultdict

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.dirname(HERE)
TUNING = ("HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN")
HELD_OUT = ("INDIA_HWY", "NYCTRUCK")
PREVIEW = (5.0, 10.0, 20.0, 50.0)
KINDS = ("objective",) + tuple(f"preview {h:g} s" for h in PREVIEW) + ("as run 5 s",)
SQP_COST = "energy-credit:0.5"


def split_of(cycle):
    return "tuning" if cycle in TUNING else "held-out" if cycle in HELD_OUT else None


def row(fuel, dist, viol, below, emerg, rms):
    return {"fuel": fuel, "dist": dist, "viol": viol, "below": below, "emerg": emerg, "rms": rms}


def load_bounds():
    bounds = {}
    for folder in ("terminal_cost", "terminal_cost_heldout"):
        for line in open(os.path.join(RESULTS, folder, "bounds.jsonl")):
            b = json.loads(line)
            i, s = b["inputs"], b["summary"]
            if b["status"] != "ok" or s["status"] != "converged":
                sys.exit(f"bound of {i['vehicle']} {i['cycle']} {i['road']} in {folder} did not converge")
            bounds[(i["vehicle"], i["cycle"], i["road"])] = row(s["fuel_ml"], s["distance_m"], 0, 0, 0, 0.0)
    return bounds


def sqp_rows():
    """{scenario: {kind: row}} of the sqp planner."""
    out = defaultdict(dict)
    for folder in ("terminal_cost", "terminal_cost_heldout", "preview_h50", "preview_h50_heldout"):
        for line in open(os.path.join(RESULTS, folder, "runs.jsonl")):
            r = json.loads(line)
            i = r["inputs"]
            if r["status"] != "ok" or i.get("terminal_cost") != SQP_COST or i.get("preset", "sqp") != "sqp":
                continue
            forecast, h = i.get("forecast", "constant-acceleration"), float(i["horizon_s"])
            if forecast == "preview" and h in PREVIEW:
                kind = f"preview {h:g} s"
            elif forecast == "constant-acceleration" and h == 5.0:
                kind = "as run 5 s"
            else:
                continue
            e = r["summary"]["ego"]
            out[(i["vehicle"], i["cycle"], i["road"])][kind] = row(
                e["fuel_ml"], e["distance_m"], e["acc_violations"], e["acc_violations_below"], e["emergency_steps"],
                e["rms_accel_m_s2"])
    for path in glob.glob(os.path.join(HERE, "objective_sqp", "*.json")):
        o = json.load(open(path))
        if o["status"] != "converged":
            sys.exit(f"{path}: the optimum did not converge ({o['status']})")
        e = o["ego"]
        out[(o["vehicle"], o["cycle"], o["road"])]["objective"] = row(
            o["fuel_ml"], o["distance_m"], e["acc_violations"], e["acc_violations_below"], e["emergency_steps"],
            e["rms_accel_m_s2"])
    return out


def qp_rows():
    out = defaultdict(dict)
    for path in glob.glob(os.path.join(HERE, "qp", "*.json")):
        g = json.load(open(path))
        for r in g["rows"]:
            if r["kind"] == "bound":
                continue
            if r["status"] not in ("ok", "converged"):
                sys.exit(f"{path}: row {r['label']!r} has status {r['status']}")
            if r["acc_violations"]:  # `ecotraj gap` does not say on which side
                sys.exit(f"{path}: row {r['label']!r} left the band; its side is not in the file")
            kind = r["kind"] if r["kind"] == "objective" else f"{r['kind']} {r['horizon_s']:g} s"
            out[(g["vehicle"], g["cycle"], g["road"])][kind] = row(
                r["fuel_ml"], r["distance_m"], 0, 0, r["emergency_steps"], r["rms_accel_m_s2"])
    return out


def durations():
    """Each scenario's window duration (s), from the objective optima."""
    out = {}
    for path in glob.glob(os.path.join(HERE, "objective_sqp", "*.json")):
        o = json.load(open(path))
        out[(o["vehicle"], o["cycle"], o["road"])] = o["window_s"][1] - o["window_s"][0]
    return out


def pct(fuel, dist, bfuel, bdist):
    return 100.0 * ((fuel / dist) / (bfuel / bdist) - 1.0)


def complete(planner, rows, bounds):
    """The scenarios with every row; exits naming what is missing."""
    missing = [(s, k) for s in bounds for k in KINDS if k not in rows.get(s, {})]
    if missing:
        sys.exit(f"{planner}: {len(missing)} rows missing, e.g. {missing[:3]}")


def gap_of(a):
    """% above the bound of a sum."""
    return pct(a["fuel"], a["dist"], a["bfuel"], a["bdist"])


def safety_of(a):
    """The safety and comfort cells of a sum."""
    return f"{int(a['viol'])} | {int(a['below'])} | {int(a['emerg'])} | {(a['a2t'] / a['t']) ** 0.5:.3f}"


def header(text, *columns):
    """A table's header: the first `text` columns left-aligned, the others right-aligned."""
    print("| " + " | ".join(columns) + " |")
    print("| " + " | ".join("---" if k < text else "---:" for k in range(len(columns))) + " |")


SAFETY = ("ACC violations", "below d_min", "emergency steps", "RMS accel (m/s^2)")


def per_scenario(planners, bounds):
    print("Per scenario, % above the bound (`as run` is the planner at H = 5 s with its causal forecast):\n")
    header(5, "planner", "vehicle", "cycle", "road", "split", "bound (L/100km)", *KINDS)
    for name, rows in planners.items():
        for s in sorted(bounds, key=lambda s: (s[0], split_of(s[1]) != "tuning", s[1], s[2])):
            b = bounds[s]
            cells = [f"{pct(r['fuel'], r['dist'], b['fuel'], b['dist']):+.2f}" for r in (rows[s][k] for k in KINDS)]
            print(f"| {name} | {' | '.join(s)} | {split_of(s[1])} | {100 * b['fuel'] / b['dist']:.4f} | "
                  + " | ".join(cells) + " |")


def summed(planners, bounds, dur):
    """{(split, vehicle, planner, row kind or "bound"): sums}."""
    sums = defaultdict(lambda: defaultdict(float))
    for name, rows in planners.items():
        for s, b in bounds.items():
            for k in ("bound",) + KINDS:
                r = b if k == "bound" else rows[s][k]
                a = sums[(split_of(s[1]), s[0], name, k)]
                for f in ("fuel", "dist", "viol", "below", "emerg"):
                    a[f] += r[f]
                a["bfuel"] += b["fuel"]
                a["bdist"] += b["dist"]
                a["a2t"] += r["rms"] ** 2 * dur[s]
                a["t"] += dur[s]
    return sums


def agents(planners):
    for split in ("tuning", "held-out"):
        for v in ("sedan", "truck"):
            for name in planners:
                yield split, v, name


def main():
    bounds, dur = load_bounds(), durations()
    planners = {"sqp": sqp_rows(), "qp": qp_rows()}
    for name, rows in planners.items():
        complete(name, rows, bounds)
    per_scenario(planners, bounds)
    sums = summed(planners, bounds, dur)
    print("\nPer split and vehicle (sums over the split's scenarios):\n")
    header(4, "split", "vehicle", "planner", "row", "L/100km", "above bound (%)", *SAFETY)
    for split, v, name in agents(planners):
        for k in (("bound",) if name == "sqp" else ()) + KINDS:
            a = sums[(split, v, name, k)]
            # The bounds' files keep no ego metrics.
            safety = " | ".join([""] * len(SAFETY)) if k == "bound" else safety_of(a)
            print(f"| {split} | {v} | {'' if k == 'bound' else name} | {'fuel bound' if k == 'bound' else k} | "
                  f"{100 * a['fuel'] / a['dist']:.4f} | {gap_of(a):+.2f} | {safety} |")
    print("\nPer agent, % above the bound (sums as above; the `as run` row's steps outside the band, emergency steps "
          "and RMS acceleration):\n")
    header(3, "split", "vehicle", "planner", "bound (L/100km)", *KINDS, *SAFETY)
    for split, v, name in agents(planners):
        b = sums[(split, v, name, "bound")]
        cells = [f"{gap_of(sums[(split, v, name, k)]):+.2f}" for k in KINDS]
        print(f"| {split} | {v} | {name} | {100 * b['fuel'] / b['dist']:.4f} | " + " | ".join(cells)
              + f" | {safety_of(sums[(split, v, name, 'as run 5 s')])} |")
    print("\nThe shares (points of the gap at H = 5 s: objective + horizon + forecast = as run):\n")
    header(3, "split", "vehicle", "planner", "objective's share", "horizon's share (preview 5 s - objective)",
           "forecast's share (as run - preview 5 s)", "as run", "preview 50 s")
    for split, v, name in agents(planners):
        g = {k: gap_of(sums[(split, v, name, k)]) for k in KINDS}
        print(f"| {split} | {v} | {name} | {g['objective']:+.2f} | {g['preview 5 s'] - g['objective']:+.2f} | "
              f"{g['as run 5 s'] - g['preview 5 s']:+.2f} | {g['as run 5 s']:+.2f} | {g['preview 50 s']:+.2f} |")


if __name__ == "__main__":
    main()
