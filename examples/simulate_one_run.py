"""One closed-loop run: the truck follows the leader over 5 minutes of the highway cycle on a
steep road, planned by the QP planner. Prints what the run cost and how it drove, and draws it.

    python examples/simulate_one_run.py        (needs the extra `plot` for the figure)
"""

import os

import ecotraj
from _out import out_dir

r = ecotraj.simulate(vehicle="truck", cycle="HWFET", road="steep", planner="qp", start=100, end=400)
ego, leader = r.summary["ego"], r.summary["leader"]
print(r)
print(f"fuel {ego['fuel_ml']:.1f} ml over {ego['distance_m']:.0f} m: {ego['l_per_100km']:.2f} L/100km "
      f"(leader {leader['l_per_100km']:.2f}, saved {ego['improvement_pct']:.2f} %)")
print(f"closest gap {ego['min_gap_m']:.1f} m, {ego['acc_violations']} gap-band violations, "
      f"planner median {ego['solve_ms']['p50']:.3f} ms a step")

from ecotraj.plots import plot_runs  # noqa: E402 (matplotlib only when drawing)

fig = os.path.join(out_dir(), "one_run.png")
plot_runs([r], fig)
print(f"figure written to {fig}")
