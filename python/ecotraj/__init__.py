"""ecotraj: energy-aware longitudinal trajectory planning for an automated vehicle following a
leader (eco-driving adaptive cruise control), simulated in closed loop over driving cycles and
road-grade profiles.

The model, the planners and the closed loop are Rust (``ecotraj._core``); this package adds
the friendly front end (:func:`simulate`), the command line (``ecotraj``) and plots
(:mod:`ecotraj.plots`, imported on demand). Units are SI throughout (m, s, m/s, m/s^2, rad),
fuel in ml and ml/s.

Importing ecotraj has no side effects: no files are read, no backend is chosen.
"""

from ecotraj._core import (
    Cycle,
    DataError,
    EcoError,
    InternalError,
    InvalidParameterError,
    Planner,
    PlannerError,
    Road,
    SolverError,
    UnknownNameError,
    Vehicle,
    __version__,
    horizon_problem,
    planner_names,
    preset_settings,
    solve_horizon,
)
from ecotraj.extras import MissingExtraError
from ecotraj.fit import FitResult, fit_fuel_model, load_fuel_model
from ecotraj.simulation import (
    SimulationResult,
    load_cycle,
    load_road,
    load_vehicle,
    simulate,
)

__all__ = [
    "Cycle",
    "DataError",
    "EcoError",
    "FitResult",
    "InternalError",
    "InvalidParameterError",
    "MissingExtraError",
    "Planner",
    "PlannerError",
    "Road",
    "SimulationResult",
    "SolverError",
    "UnknownNameError",
    "Vehicle",
    "__version__",
    "fit_fuel_model",
    "horizon_problem",
    "load_cycle",
    "load_fuel_model",
    "load_road",
    "load_vehicle",
    "planner_names",
    "preset_settings",
    "simulate",
    "solve_horizon",
]
