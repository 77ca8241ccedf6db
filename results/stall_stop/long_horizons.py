"""Usage: python results/stall_stop/long_horizons.py BEFORE AFTER

BENCHMARKS.md "Long horizons": the paper's problems at H = 20 and 50 s with the SQP, every
standard run, before and after the stall stop. BEFORE and AFTER are the output folders of

  ecotraj table --presets paper --planners sqp --horizons 20,50 --no-bound --fig3 none --jobs 2 --out DIR

run with the two builds one after the other. Prints the table (Markdown)."""
import csv
import sys


def load(folder):
    with open(folder + "/runs.csv") as f:
        return {(r["vehicle"], r["cycle"], r["road"], r["horizon_s"], r["slope_prediction"]): r for r in csv.DictReader(f)}


def main(before, after):
    a, b = load(before), load(after)
    print("| road, H | slope prediction | runs | failed plans | short of tolerance (before / after) "
          "| worst step, ms (before / after) | largest fuel change |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for road in ("flat", "rolling", "steep"):
        for h in ("20.0", "50.0"):
            for sp in sorted({k[4] for k in a}, reverse=True):
                ks = [k for k in a if k[2] == road and k[3] == h and k[4] == sp and k in b]
                failed = sum(int(r[k]["ego_planner_failures"]) for r in (a, b) for k in ks)
                short = [sum(int(r[k]["ego_iteration_limit_plans"]) for k in ks) for r in (a, b)]
                worst = [[float(r[k]["ego_solve_ms_max"]) for k in ks] for r in (a, b)]
                fuel = max(abs(float(b[k]["ego_l_per_100km"]) / float(a[k]["ego_l_per_100km"]) - 1) for k in ks)
                spans = " / ".join(f"{min(w):.0f}-{max(w):.0f}" for w in worst)
                print(f"| {road}, {h[:-2]} s | {'on' if sp == 'true' else 'off'} | {len(ks)} | {failed} "
                      f"| {short[0]} / {short[1]} | {spans} | {fuel:.1e} |")


if __name__ == "__main__":
    main(*sys.argv[1:3])
