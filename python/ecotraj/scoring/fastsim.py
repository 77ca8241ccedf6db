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

Battery-electric vehicles are driven with FASTSim's battery-electric model (its motor's
efficiency by output-power fraction, the battery's efficiency, its regen limits) and scored
by the battery's chemical energy out (kWh, net of regen). ``bev-sedan`` is the 2020 Chevrolet
Bolt EV, which the preset follows. FASTSim ships no electric van: ``bev-van`` is the 2022
Tesla Model 3 RWD, the heaviest and most powerful battery-electric vehicle it ships (1752 kg,
239 kW against the van's 198 kW); with ``fastsim`` it gets the van's body (3500 kg, its drag
area and rolling resistance) on the Tesla's powertrain, so compare savings, not kWh. The
battery starts at FASTSim's own 50 % state of charge: near full (the presets' 90 %) FASTSim's
charge-power limit cuts regen to almost nothing and its solver refuses the step.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from ecotraj._core import EcoError, InvalidParameterError

#: FASTSim's vehicle for each preset (file names of ``fastsim.Vehicle.list_resources()``).
VEHICLES = {
    "sedan": "2012_Ford_Fusion.yaml",
    "truck": "2026_Chrysler_Pacifica_Select.yaml",
    "bev-sedan": "2020 Chevrolet Bolt EV thrml.yaml",
    "bev-van": "2022 Tesla Model 3 RWD thrml.yaml",
}
#: FASTSim's constant air density (kg/m^3) with ``f2_const_air_density`` (its default).
FASTSIM_AIR_DENSITY = 1.2
#: Fuel energy per ml of gasoline (J): 33.7 kWh per US gallon (3785.411784 ml).
GASOLINE_J_PER_ML = 33.7 * 3.6e6 / 3785.411784
#: Steps at the first speed before a battery-electric vehicle's trace (see score_trace).
BEV_LEAD_IN = 2
#: A step misses the trace when its achieved speed is this far off (m/s).
MISS_TOLERANCE_M_S = 0.01


def _fastsim():
    from ecotraj.extras import require  # noqa: PLC0415 (the extra is imported on first use)

    try:
        return require("fastsim", "scorer `fastsim`")
    except ImportError as e:  # installed, but it does not import
        raise EcoError(f"scorer `fastsim`: FASTSim does not import ({e})") from None


def fastsim_vehicle(vehicle: Any, body: str = "project") -> tuple[Any, str]:
    """The FASTSim vehicle for an ecotraj vehicle (a preset, by name) and its name."""
    fsim = _fastsim()
    key = vehicle.name.lower()
    if key not in VEHICLES:
        raise InvalidParameterError(
            f"invalid parameter `scorer.fastsim`: vehicle `{vehicle.name}` has no FASTSim vehicle (known: {', '.join(VEHICLES)})"
        )
    if body not in ("project", "shipped"):
        raise InvalidParameterError(f"invalid parameter `body`: expected project or shipped, got {body!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        d = fsim.Vehicle.from_resource(VEHICLES[key]).to_pydict()
    if "Conv" in d["pt_type"]:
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
    # A battery-electric vehicle's first step has FASTSim's charge limit of a vehicle at rest
    # (a few hundred W), which refuses any regen there: a lead-in of BEV_LEAD_IN steps at
    # the first speed on the flat comes first, and the figures start after it.
    lead = BEV_LEAD_IN if "BEV" in d["pt_type"] else 0
    step = float(time[1] - time[0]) if len(time) > 1 else 1.0
    t_in = np.concatenate([time[0] - step * np.arange(lead, 0, -1), time])
    v_in = np.concatenate([np.full(lead, v[0]), v])
    slope_in = np.concatenate([np.zeros(lead), slope])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        veh = fsim.Vehicle.from_pydict(d)
        cyc = fsim.Cycle.from_pydict({"time_seconds": t_in.tolist(), "speed_meters_per_second": v_in.tolist(),
                                      "grade": slope_in.tolist()})
        params = fsim.SimParams.default().to_pydict()
        params["trace_miss_opts"] = "Allow"
        sd = fsim.SimDrive(veh, cyc, fsim.SimParams.from_pydict(params))
        try:
            sd.run()
        except Exception as e:  # FASTSim raises RuntimeError (or a PanicException) on a failed step
            raise EcoError(f"FASTSim could not drive the trace with {name}: {str(e).splitlines()[0]}") from None
        out = sd.to_dict()
    hist = out["veh"]["history"]
    ach = np.asarray(hist["speed_ach_meters_per_second"], dtype=float)[lead:]
    grade_used = np.asarray(hist["grade_curr"], dtype=float)[lead:]
    missed = np.abs(ach - v) > MISS_TOLERANCE_M_S
    off = np.nonzero(np.abs(grade_used[1:] - slope[1:]) > 1e-9)[0]
    frozen_from = int(off[0]) + 1 if len(off) else None
    flagged = missed.copy()
    if frozen_from is not None:
        flagged[frozen_from:] = True
    common = {
        "flagged_steps": int(np.count_nonzero(flagged)),
        "trace_misses": int(np.count_nonzero(missed)),
        "grade_frozen_from_step": frozen_from,
    }
    where = "project body" if body == "project" else "as shipped"
    if "BEV" in out["veh"]["pt_type"]:
        res = out["veh"]["pt_type"]["BEV"]["res"]["history"]
        energy = np.asarray(res["energy_out_chemical_joules"], dtype=float)
        kwh = float(energy[-1] - energy[lead]) / 3.6e6
        if not math.isfinite(kwh):
            raise EcoError(f"FASTSim returned no finite battery energy for the trace with {name}")
        return {
            "rate_ml_s": np.full(len(time), math.nan),
            "fuel_ml": math.nan,
            "battery_power_kw": np.asarray(res["pwr_out_chemical_watts"], dtype=float)[lead:] * 1e-3,
            "kwh": kwh,
            **common,
            "fastsim_vehicle": f"{name} ({where}, battery-electric)",
        }
    fc = out["veh"]["pt_type"]["Conv"]["fc"]["history"]
    pwr_fuel = np.asarray(fc["pwr_fuel_watts"], dtype=float)
    fuel_ml = float(fc["energy_fuel_joules"][-1]) / GASOLINE_J_PER_ML
    if not math.isfinite(fuel_ml):
        raise EcoError(f"FASTSim returned no finite fuel for the trace with {name}")
    return {
        "rate_ml_s": pwr_fuel / GASOLINE_J_PER_ML,
        "fuel_ml": fuel_ml,
        **common,
        "fastsim_vehicle": f"{name} ({where}, no power ramp)",
    }
