"""Fit the planners' fuel model from the shipped truck engine map (the paper's Algorithm 1 and
a constrained least-squares fit), then drive the truck with the fitted model.

    python examples/fit_vehicle.py
"""

import os

import ecotraj
from _out import out_dir

fit = ecotraj.fit_fuel_model()  # the shipped engine map and drivetrain; constrained by default
print(fit)
print("o =", [f"{x:.4g}" for x in fit.o], " c =", [f"{x:.4g}" for x in fit.c])
print(f"mean |error| {fit.mean_abs_error_ml_s:.3f} ml/s over {fit.samples} samples")

model = os.path.join(out_dir(), "truck_fit.json")
fit.save(model)  # the file `ecotraj simulate --fuel-model` reads
truck = fit.vehicle("truck")  # the truck preset with the fitted model
r = ecotraj.simulate(vehicle=truck, cycle="HWFET", road="rolling", planner="sqp", start=100, end=220)
print(f"sqp with the fitted model: {r.summary['ego']['l_per_100km']:.2f} L/100km (model in {model})")
