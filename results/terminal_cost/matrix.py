"""Usage: python matrix.py DIR [DIR ...] (`ecotraj table --out` folders).

The gap to the clairvoyant bound (%, from sums over each vehicle's runs and bounds) per
vehicle x forecast x terminal cost, one column per horizon, with the steps below d_min and
the emergency steps summed over the horizons."""
import json, sys
from collections import defaultdict


def runs(out):
    """(inputs, ego summary, bound summary) of each completed run of a folder with a converged
    bound."""
    bounds = {}
    for line in open(f"{out}/bounds.jsonl"):
        b = json.loads(line)
        i = b["inputs"]
        if b.get("status") == "ok" and b["summary"]["status"] == "converged":
            bounds[(i["vehicle"], i["cycle"], i["road"], i["start_s"], i["end_s"])] = b["summary"]
    for line in open(f"{out}/runs.jsonl"):
        r = json.loads(line)
        if r["status"] != "ok":
            continue
        i = r["inputs"]
        yield i, r["summary"]["ego"], bounds[(i["vehicle"], i["cycle"], i["road"], i["start_s"], i["end_s"])]


def add(a, h, e, b):
    """Adds a run (its ego summary `e`, its bound `b`) at horizon `h` to the sums `a`."""
    for k, x in (("fuel", e["fuel_ml"]), ("dist", e["distance_m"]), ("bfuel", b["fuel_ml"]), ("bdist", b["distance_m"])):
        a[(h, k)] += x
    a["below"] += e["acc_violations_below"]
    a["emerg"] += e["emergency_steps"]
    a["a2t"] += e["rms_accel_m_s2"] ** 2 * e["travel_time_s"]
    a["t"] += e["travel_time_s"]


def cells(a, horizons):
    """The % above the bound at each horizon ("" where the row has no run)."""
    out = []
    for h in horizons:
        if a[(h, "dist")] == 0:
            out.append("")
            continue
        run, bound = a[(h, "fuel")] / a[(h, "dist")], a[(h, "bfuel")] / a[(h, "bdist")]
        out.append(f"{(run - bound) / bound * 100:+.2f}")
    return out


def horizons_of(acc):
    return sorted({k[0] for a in acc.values() for k in a if isinstance(k, tuple)})


if __name__ == "__main__":
    acc = defaultdict(lambda: defaultdict(float))
    for out in sys.argv[1:]:
        for i, e, b in runs(out):
            add(acc[(i["vehicle"], i.get("forecast", "constant-acceleration"), i.get("terminal_cost", "none"))], i["horizon_s"], e, b)
    horizons = horizons_of(acc)
    print("| vehicle | forecast | terminal cost | " + " | ".join(f"H = {h:g} s" for h in horizons) + " | below d_min | emergency |")
    print("| --- | --- | --- | " + " | ".join("---:" for _ in horizons) + " | ---: | ---: |")
    for row in sorted(acc):
        a = acc[row]
        print(f"| {row[0]} | {row[1]} | {row[2]} | " + " | ".join(cells(a, horizons)) + f" | {int(a['below'])} | {int(a['emerg'])} |")
