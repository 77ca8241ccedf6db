"""Type stubs of the Rust extension module ``ecotraj._core`` (crates/eco-py)."""

from __future__ import annotations

from os import PathLike
from typing import Any, Callable, ClassVar, Final, Mapping, Optional, Sequence, Union, final, overload

import numpy as np
import numpy.typing as npt
from typing_extensions import TypedDict, Unpack

__version__: str
__all__ = [
    "check_trace",
    "Cycle",
    "DataError",
    "default_preset",
    "forecast_label",
    "terminal_cost_label",
    "EcoError",
    "fit_fuel_model",
    "fit_motor_loss",
    "horizon_problem",
    "InternalError",
    "InvalidParameterError",
    "leader_trace",
    "load_fuel_model",
    "optimum",
    "Planner",
    "planner_names",
    "PlannerError",
    "preset_names",
    "preset_settings",
    "protocol_problem",
    "Road",
    "run_metrics",
    "run_safety_scenario",
    "rust_scorer_names",
    "safety_scenario_names",
    "score_trace",
    "simulate",
    "solve_horizon",
    "solve_sequence",
    "SolverError",
    "truck_drivetrain_toml",
    "UnknownNameError",
    "Vehicle",
    "__version__",
]

_Floats = Union[Sequence[float], npt.NDArray[np.float64]]
_Path = Union[str, PathLike[str]]

class _ProblemSettings(TypedDict, total=False):
    """The controller settings a preset gives and a keyword overrides (None: the preset's):
    eco-core's ControllerSettings, the keys of ``preset_settings`` (with ``_Settings``'
    ``forecast``, which ``horizon_problem`` takes as the leader's prediction)."""

    w1: Optional[float]
    w2: Optional[float]
    w3: Optional[float]
    d_min: Optional[float]
    d_max: Optional[float]
    time_headway: Optional[float]
    penalty_below: Optional[float]
    penalty_above: Optional[float]
    a_min: Optional[float]
    a_max: Optional[float]
    jerk_max: Optional[float]
    plan_jerk: Optional[bool]
    leader_decel: Optional[float]
    emergency_jerk_max: Optional[float]
    emergency_release_steps: Optional[int]
    # By name (``terminal_cost_label``) or in the serde form.
    terminal_cost: Union[None, str, Mapping[str, Any]]
    # The forecast fade (s): stage t's speed-tracking weight is w1 exp(-t / fade).
    tracking_fade: Optional[float]

class _Settings(_ProblemSettings, total=False):
    # By name (``forecast_label``) or in the serde form.
    forecast: Union[None, str, Mapping[str, Any]]

class EcoError(ValueError):
    """Base class of every ecotraj error."""

class InvalidParameterError(EcoError):
    parameter: str

class DataError(EcoError):
    path: str
    line: Optional[int]

class UnknownNameError(EcoError):
    kind: str
    name: str
    known: str

class SolverError(EcoError): ...
class PlannerError(EcoError): ...
class InternalError(EcoError): ...

@final
class Vehicle:
    """A vehicle (SI units); every construction is validated."""

    __hash__: ClassVar[None]  # type: ignore[assignment]  # compared by value, not hashable

    def __new__(
        cls,
        *,
        # Required (mass .. idle_rate): checked at run time, so that a missing one is an
        # InvalidParameterError naming it rather than a TypeError.
        mass: Optional[float] = None,
        frontal_area: Optional[float] = None,
        drag_coefficient: Optional[float] = None,
        rolling_resistance: Optional[float] = None,
        v_max: Optional[float] = None,
        u_max: Optional[float] = None,
        fuel_o: Optional[_Floats] = None,
        fuel_c: Optional[_Floats] = None,
        idle_rate: Optional[float] = None,
        b_max: Optional[float] = None,  # 5.0
        air_density: Optional[float] = None,  # 1.184
        gravity: Optional[float] = None,  # 9.81
        name: Optional[str] = None,  # "custom"
        # A battery-electric vehicle's powertrain (eco_core::ev::ElectricDrive); then fuel_o,
        # fuel_c and idle_rate are not needed.
        electric: Optional[Mapping[str, Any]] = None,
    ) -> Vehicle: ...
    @staticmethod
    def preset(name: str, **overrides: Any) -> Vehicle: ...
    @staticmethod
    def sedan() -> Vehicle: ...
    @staticmethod
    def truck() -> Vehicle: ...
    def replace(self, **overrides: Any) -> Vehicle: ...
    def to_dict(self) -> dict[str, Any]: ...
    def resistance(self, v: float, theta: float) -> float: ...
    def fuel_rate(self, v: float, u: float) -> float: ...
    def battery_power(self, v: float, u: float) -> float: ...
    # The parameters (the keys of to_dict: eco-core's Vehicle, fuel model at the top).
    name: Final[str]
    mass: Final[float]
    frontal_area: Final[float]
    air_density: Final[float]
    drag_coefficient: Final[float]
    rolling_resistance: Final[float]
    gravity: Final[float]
    v_max: Final[float]
    u_max: Final[float]
    b_max: Final[float]
    fuel_o: Final[list[float]]
    fuel_c: Final[list[float]]
    idle_rate: Final[float]
    electric: Final[Optional[dict[str, Any]]]
    @property
    def k1(self) -> float: ...
    @property
    def k2(self) -> float: ...
    @property
    def k3(self) -> float: ...

@final
class Road:
    """A road grade profile theta(s) (rad) along s (m)."""

    __hash__: ClassVar[None]  # type: ignore[assignment]  # compared by value, not hashable

    @staticmethod
    def preset(name: str) -> Road: ...
    @staticmethod
    def flat() -> Road: ...
    @staticmethod
    def rolling() -> Road: ...
    @staticmethod
    def steep() -> Road: ...
    @staticmethod
    def sines(theta0: float, amplitudes: _Floats, wavelengths: _Floats, name: Optional[str] = None) -> Road: ...
    @staticmethod
    def from_csv(path: _Path) -> Road: ...
    @staticmethod
    def from_grade(distance: _Floats, grade: _Floats, name: Optional[str] = None) -> Road: ...
    @staticmethod
    def from_elevation(distance: _Floats, elevation: _Floats, name: Optional[str] = None) -> Road: ...
    @property
    def name(self) -> str: ...
    @overload
    def grade(self, s: float) -> float: ...
    @overload
    def grade(self, s: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    @overload
    def elevation(self, s: float) -> float: ...
    @overload
    def elevation(self, s: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

@final
class Cycle:
    """A driving cycle: speed (m/s) at strictly increasing times (s)."""

    def __new__(cls, time: _Floats, speed: _Floats, name: Optional[str] = None) -> Cycle: ...
    @staticmethod
    def standard(name: str) -> Cycle: ...
    @staticmethod
    def standard_names() -> list[str]: ...
    @staticmethod
    def from_csv(path: _Path) -> Cycle: ...
    @property
    def name(self) -> str: ...
    @property
    def time(self) -> npt.NDArray[np.float64]: ...
    @property
    def speed(self) -> npt.NDArray[np.float64]: ...
    @property
    def duration(self) -> float: ...
    @property
    def is_standard(self) -> bool: ...
    @property
    def default_window(self) -> tuple[float, float]: ...
    def __len__(self) -> int: ...

def simulate(
    vehicle: Vehicle,
    cycle: Cycle,
    road: Road,
    planner: Any,
    *,
    horizon: float = 5.0,
    dt: float = 0.1,
    slope_prediction: bool = True,
    start: Optional[float] = None,
    end: Optional[float] = None,
    preset: Optional[str] = None,
    d_init: float = 50.0,
    leader_stops: bool = True,
    emergency_braking: bool = True,
    record_problems_every: int = 0,
    progress: Optional[Callable[[int, int], Any]] = None,
    **settings: Unpack[_Settings],
) -> dict[str, Any]:
    """Runs one closed loop; returns ``{"summary", "trajectory", "problems"}``."""

def optimum(
    vehicle: Vehicle,
    cycle: Cycle,
    road: Road,
    *,
    objective: str = "fuel",
    dt: float = 0.1,
    start: Optional[float] = None,
    end: Optional[float] = None,
    preset: str = "sqp",
    d_init: float = 50.0,
    regularisation: float = 1e-2,
    max_iterations: int = 200,
    problem_only: bool = False,
    **settings: Unpack[_Settings],
) -> dict[str, Any]:
    """The clairvoyant whole-window optimum of a scenario (the friendly front end is
    ecotraj.optimum); with ``problem_only`` the problem's data without a solve."""

def preset_settings(name: str) -> dict[str, Any]: ...
def default_preset(planner: str, paper: bool = False) -> str: ...
def forecast_label(forecast: Union[str, Mapping[str, Any]]) -> str: ...
def terminal_cost_label(cost: Union[None, str, Mapping[str, Any]]) -> str: ...
def preset_names() -> list[str]: ...
def planner_names() -> list[str]: ...
def solve_horizon(planner: str, problem: Mapping[str, Any]) -> dict[str, Any]: ...
def protocol_problem(problem: Mapping[str, Any]) -> dict[str, Any]:
    """The protocol dict of a problem in eco-core's serde form (``weights``, ``band`` and
    ``vehicle`` nested)."""


# The safety scenario library (crates/eco-py/src/safety.rs; front end ecotraj.safety).
def safety_scenario_names() -> list[str]: ...
def run_safety_scenario(
    vehicle: Vehicle,
    scenario: str,
    planner: Any,
    *,
    horizon: float = 5.0,
    preset: Optional[str] = None,
    forecast: Optional[str] = None,
    terminal_cost: Optional[str] = None,
    tracking_fade: Optional[float] = None,
) -> dict[str, Any]: ...

# The planner handle for host loops (crates/eco-py/src/handle.rs).
_Leader = Optional[Sequence[float]]
_Grade = Union[None, float, _Floats, Road, Callable[[float], float]]

class _StepKeywords(TypedDict, total=False):
    """A step's keywords after (s, v, a_prev): the leader as a state (with ``forecast``,
    default constant-acceleration), as a forecast, or absent (cruise at ``set_speed``); the grade."""

    leader: _Leader
    leader_s: Optional[_Floats]
    leader_v: Optional[_Floats]
    grade: _Grade
    set_speed: Optional[float]
    forecast: str

class _HorizonProblemKeywords(_StepKeywords, _ProblemSettings, total=False):
    """``horizon_problem``'s keywords: a step's, and the planner's vehicle (default the truck),
    planner (default sqp), horizon (s, default 5), dt (s, default 0.1), preset and settings."""

    vehicle: Union[None, str, Vehicle]
    planner: str
    horizon: float
    dt: float
    preset: Optional[str]

@final
class Planner:
    """A stateful planner for a host loop: the planner, its settings and its warm start."""

    def __new__(
        cls,
        planner: str = "sqp",
        vehicle: Union[None, str, Vehicle] = None,
        horizon: float = 5.0,
        preset: Optional[str] = None,
        *,
        dt: float = 0.1,
        **settings: Unpack[_Settings],
    ) -> Planner: ...
    @property
    def name(self) -> str: ...
    @property
    def stages(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def settings(self) -> dict[str, Any]: ...
    def plan(self, problem: Mapping[str, Any]) -> dict[str, Any]: ...
    def command(self, problem: Mapping[str, Any], grade: Optional[float] = None) -> dict[str, Any]: ...
    def comfort_stopping_distance(self, v: float, a: float) -> float: ...
    def problem(self, s: float, v: float, a_prev: float = 0.0, **keywords: Unpack[_StepKeywords]) -> dict[str, Any]: ...
    def reset(self) -> None: ...

def horizon_problem(
    s: float, v: float, a_prev: float = 0.0, **keywords: Unpack[_HorizonProblemKeywords]
) -> dict[str, Any]: ...
def run_metrics(
    trajectory_json: str, dt: float, s_end: float, *, preset: str = "sqp", leader_l_per_100km: float = ...
) -> dict[str, Any]: ...

# Scoring (crates/eco-py/src/score.rs; the friendly front end is ecotraj.scoring).
def score_trace(
    vehicle: Vehicle,
    scorer_name: str,
    time: Sequence[float],
    v: Sequence[float],
    a: Sequence[float],
    grade: Sequence[float],
    *,
    distance_m: float | None = None,
    upshift_rad_s: float | None = None,
    cut_off: bool = True,
) -> dict[str, Any]: ...
def leader_trace(cycle: Cycle, road: Road, dt: float, start: float, end: float) -> dict[str, Any]: ...
def rust_scorer_names() -> list[str]: ...
def check_trace(time: Sequence[float], v: Sequence[float], a: Sequence[float], grade: Sequence[float]) -> None: ...

# The benchmark binding (crates/eco-py/src/bench.rs; the friendly front end is ecotraj.bench).
def solve_sequence(planner: str, problems: Sequence[Mapping[str, Any]], *, repeat: int = 1) -> dict[str, Any]:
    """Solves the problems in order with one Rust planner (warm as in the closed loop), each
    ``plan`` call timed in Rust with the GIL released. Returns numpy arrays ``solve_ms``,
    ``iterations``, ``qp_iterations``, ``objective``, ``kkt_residual``, ``gap_violation``, a
    list ``status`` and ``planner``; with ``repeat`` > 1 the fastest time of each problem."""

# The fuel fit (crates/eco-py/src/fit.rs; the friendly front end is ecotraj.fit).
def fit_fuel_model(
    map: Optional[str] = None,
    max_torque: Optional[str] = None,
    drivetrain: Optional[str] = None,
    *,
    constrained: bool = True,
    sampling: str = "physical",
    low_speed: str = "drop",
    speed_range: Optional[tuple[float, float]] = None,
    speed_points: Optional[int] = None,
    accel_range: Optional[tuple[float, float]] = None,
    accel_points: Optional[int] = None,
    rate_floor: Optional[float] = None,
) -> tuple[dict[str, Any], str]:
    """Algorithm 1 and least squares; returns (the report as plain data, the MODEL.json text)."""

def fit_motor_loss(map: str) -> dict[str, Any]:
    """The loss model k1..k5 fitted to a motor map CSV: ``loss``, ``points``, ``rms_error_w``,
    ``max_error_w``, ``max_loss_w``."""
def load_fuel_model(path: str) -> dict[str, Any]:
    """``{"o": [5 floats], "c": [3 floats], "idle_rate": float}`` from a model file."""
def truck_drivetrain_toml() -> str:
    """The truck's drivetrain TOML shipped with ecotraj: a template for another vehicle's."""
