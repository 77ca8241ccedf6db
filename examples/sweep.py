"""A small experiment grid (2 planners x 2 roads) run in parallel and journaled to a folder:
rerunning the script resumes instead of repeating finished runs. `ecotraj table` is the same
on the command line, with the paper's tables and figures.

    python examples/sweep.py
"""

import csv
import os

from ecotraj import sweep
from _out import out_dir

specs = sweep.make_grid(vehicles=["truck"], cycles=["HWFET"], roads=["flat", "steep"], planners=["qp", "sqp"],
                        horizons=[5.0], slope_predictions=[True], start=100, end=160)
out = os.path.join(out_dir(), "sweep")
report = sweep.run_sweep(specs, out, jobs=2)
print(f"{report.total} runs: {report.ran} run now, {report.skipped} already done, {report.failed} failed")
with open(os.path.join(out, "runs.csv"), newline="", encoding="utf-8") as f:
    rows = list(csv.DictReader(f))
for row in rows:
    print(f"{row['planner']:>4} on {row['road']:<6} {float(row['ego_l_per_100km']):.3f} L/100km ({row['status']})")
again = sweep.run_sweep(specs, out, jobs=2)
assert again.ran == 0 and again.skipped == report.total  # resumed: nothing to redo
