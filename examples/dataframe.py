"""Results into pandas (the extra `pandas`): the trajectory of a run as a DataFrame, and the
summaries of several runs as one table.

    python examples/dataframe.py
"""

import pandas as pd

import ecotraj

runs = {p: ecotraj.simulate(vehicle="sedan", cycle="MANHATTAN", road="rolling", planner=p, start=30, end=180)
        for p in ("qp", "sqp")}
df = runs["sqp"].to_dataframe()
print(df[["time", "v", "a", "gap", "fuel_rate"]].describe().round(3))
# Per 30 s of cycle time: mean speed and fuel used.
df["slot"] = (df["time"] // 30) * 30
print(df.groupby("slot").agg(mean_v=("v", "mean"), fuel_ml=("fuel_rate", lambda x: x.sum() * 0.1)).round(2))
table = pd.DataFrame({p: r.summary["ego"] for p, r in runs.items()}).T
print(table[["l_per_100km", "min_gap_m", "rms_accel_m_s2", "max_jerk_m_s3"]])
