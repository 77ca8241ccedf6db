"""The ``fastsim`` and ``fastsim-shipped`` scorers: a trace driven by a FASTSim 3 vehicle
(``pip install 'ecotraj[fastsim]'``, FASTSim 3.1 from PyPI).

Vehicles. FASTSim ships light-duty vehicles only (``fastsim.Vehicle.list_resources()``):
the sedan is the 2012 Ford Fusion (a conventional gasoline mid-size sedan); no truck is
shipped, so the truck is the heaviest conventional vehicle there, the 2026 Chrysler Pacifica
Select (a gasoline minivan, 2398 kg, 211 kW). ``fastsim-shipped`` drives them as FASTSim ships
them; ``fastsim`` gives them the project's body: mass, drag area (C_d A, with C_d scaled by
the project's air density over FASTSim's 1.2 kg/m^3) and rolling-resistance coefficient.
Powertrain, auxiliary load (700 W) and wheel inertia stay FASTSim's, so the truck's figures
under ``fastsim`` are a heavy body on a minivan's gasoline engine: compare savings, not
litres, with the other scorers.

The trace: the cycle is the trace's time and speed, its grade as tan(theta) (FASTSim's rise
over run), and the vehicle starts at the trace's first speed.

Settings. FASTSim 3.1.0 limits an engine's power by a ramp (``pwr_ramp_lag_seconds``: 6 s on
the Fusion, from ``pwr_out_max_init_watts``, about a sixth of full power): whenever the power
asked for jumps, the vehicle falls behind the trace. After the first step whose achieved speed
misses the trace, FASTSim 3.1.0 no longer reads the cycle's grade: it holds the grade of the
cycle's first point for the rest of the run (its distance interpolator of the grade is a
constant). The adapter sets ``pwr_out_max_init_watts = pwr_out_max_watts`` (no ramp: full
power is available at once), which removes the misses the ramp caused; with them goes the
frozen grade. A trace the engine truly cannot follow (a truck body climbing fast on the
minivan's engine) still misses: ``trace_miss_opts = "Allow"`` lets the run go on, every missed
step (achieved speed more than 0.01 m/s off) is counted in ``trace_misses`` and flagged, and
so is every step from the first one whose grade is not the trace's
(``grade_frozen_from_step``).

Fuel: FASTSim's fuel energy converted at 33.7 kWh per US gallon (the EPA's gasoline
equivalence FASTSim reports fuel economy with).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from ecotraj._core import EcoError, InvalidParameterError

#: FASTSim's vehicle for each preset (file names of ``fastsim.Vehicle.list_resources()``).
VEHICLES = {"sedan": "2012_Ford_Fusion.yaml", "truck": "2026_Chrysler_Pacifica_Select.yaml"}
#: FASTSim's constant air density (kg/m^3) with ``f2_const_air_density`` (its default).
FASTSIM_AIR_DENSITY = 1.2
#: Fuel energy per ml of gasoline (J): 33.7 kWh per US gallon (3785.411784 ml).
GASOLINE_J_PER_ML = 33.7 * 3.6e6 / 3785.411784
#: A step misses the trace when its achieved speed is this far off (m/s).
MISS_TOLERANCE_M_S = 0.01


def _fastsim():
    from ecotraj.extras import require  # noqa: PLC0415 (the extra is imported on first use)

    try:
        return require("fastsim", "scorer `fastsim`")
    except ImportError as e:  # installed, but it does not import
        raise EcoError(f"scorer `fastsim`: FASTSim does not import ({e})") from None


def fastsim_vehicle(vehicle: Any, body: str = "project") -> tuple[Any, str]:
    """The FASTSim vehicle for an ecotraj vehicle (sedan or truck, by name) and its name."""
    fsim = _fastsim()
    key = vehicle.name.lower()
    if key not in VEHICLES:
        raise InvalidParameterError(
            f"invalid parameter `scorer.fastsim`: vehicle `{vehicle.name}` has no FASTSim vehicle (known: sedan, truck)"
        )
    if body not in ("project", "shipped"):
        raise InvalidParameterError(f"invalid parameter `body`: expected project or shipped, got {body!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        d = fsim.Vehicle.from_resource(VEHICLES[key]).to_pydict()
    fc = d["pt_type"]["Conv"]["fc"]
    fc["pwr_out_max_init_watts"] = fc["pwr_out_max_watts"]
    if body == "project":
        d["mass_kilograms"] = vehicle.mass
        ch = d["chassis"]
        ch["drag_coef"] = vehicle.drag_coefficient * vehicle.air_density / FASTSIM_AIR_DENSITY
        ch["frontal_area_square_meters"] = vehicle.frontal_area
        ch["wheel_rr_coef"] = vehicle.rolling_resistance
    return d, d["name"]


def score_trace(vehicle: Any, time: np.ndarray, v: np.ndarray, grade: np.ndarray, body: str = "project") -> dict:
    """Drives the trace with the FASTSim vehicle; the fuel per step (ml/s) and in total."""
    fsim = _fastsim()
    d, name = fastsim_vehicle(vehicle, body)
    d["state"]["speed_ach_meters_per_second"] = float(v[0])
    slope = np.tan(grade)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        veh = fsim.Vehicle.from_pydict(d)
        cyc = fsim.Cycle.from_pydict({"time_seconds": time.tolist(), "speed_meters_per_second": v.tolist(),
                                      "grade": slope.tolist()})
        params = fsim.SimParams.default().to_pydict()
        params["trace_miss_opts"] = "Allow"
        sd = fsim.SimDrive(veh, cyc, fsim.SimParams.from_pydict(params))
        try:
            sd.run()
        except Exception as e:  # FASTSim raises RuntimeError (or a PanicException) on a failed step
            raise EcoError(f"FASTSim could not drive the trace with {name}: {str(e).splitlines()[0]}") from None
        out = sd.to_dict()
    hist = out["veh"]["history"]
    fc = out["veh"]["pt_type"]["Conv"]["fc"]["history"]
    ach = np.asarray(hist["speed_ach_meters_per_second"], dtype=float)
    grade_used = np.asarray(hist["grade_curr"], dtype=float)
    missed = np.abs(ach - v) > MISS_TOLERANCE_M_S
    off = np.nonzero(np.abs(grade_used[1:] - slope[1:]) > 1e-9)[0]
    frozen_from = int(off[0]) + 1 if len(off) else None
    flagged = missed.copy()
    if frozen_from is not None:
        flagged[frozen_from:] = True
    pwr_fuel = np.asarray(fc["pwr_fuel_watts"], dtype=float)
    fuel_ml = float(fc["energy_fuel_joules"][-1]) / GASOLINE_J_PER_ML
    if not math.isfinite(fuel_ml):
        raise EcoError(f"FASTSim returned no finite fuel for the trace with {name}")
    return {
        "rate_ml_s": pwr_fuel / GASOLINE_J_PER_ML,
        "fuel_ml": fuel_ml,
        "flagged_steps": int(np.count_nonzero(flagged)),
        "trace_misses": int(np.count_nonzero(missed)),
        "grade_frozen_from_step": frozen_from,
        "fastsim_vehicle": f"{name} ({'project body' if body == 'project' else 'as shipped'}, no power ramp)",
    }
