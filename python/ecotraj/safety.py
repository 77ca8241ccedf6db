"""The safety scenario library: leader traces built in code (eco-core ``scenarios``), each with
what an ACC must do on it, for any planner, a Rust one by name, ``"nlp"`` or a planner object
of the Python planner protocol.

Where the leader brakes within the ego's comfort limits, a run must have no emergency step, a
distance of at least d_min on every step, and executed jerk and deceleration within the
comfort limits. Where it does not (a stop at 8.5 m/s^2), there must be no collision, at most
one emergency episode and no alternation between the modes. Every run is on a flat road.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Optional, Union

from ecotraj import _core
from ecotraj._core import InvalidParameterError
from ecotraj.simulation import PathLike, Vehicle, _check_number, load_vehicle, resolve_planner

__all__ = ["check_safety", "scenario_names"]


def scenario_names() -> list[str]:
    """The names of the library's scenarios, in order."""
    return list(_core.safety_scenario_names())


def check_safety(
    planner: Any = "sqp",
    vehicle: Union[str, PathLike, Vehicle, Mapping[str, Any]] = "truck",
    horizon: float = 5.0,
    *,
    preset: Optional[str] = None,
    scenarios: Optional[Iterable[str]] = None,
    forecast: Optional[str] = None,
    terminal_cost: Optional[str] = None,
    tracking_fade: Optional[float] = None,
) -> list[dict[str, Any]]:
    """Runs ``planner`` on each scenario (default: all of them) and checks it.

    - ``planner``: a Rust planner's name, ``"nlp"`` or an object with ``plan(problem) -> dict``;
    - ``vehicle``: ``"sedan"``, ``"truck"``, a :class:`Vehicle`, a dict or a JSON path;
    - ``horizon`` (s): the planning horizon (stages of 0.1 s);
    - ``preset``: the settings preset (default: the planner's own, the safe one);
    - ``scenarios``: names from :func:`scenario_names`;
    - ``forecast``, ``terminal_cost``: override the preset's, names as in
      :func:`ecotraj.simulate` (a candidate preset is checked here before it becomes one);
    - ``tracking_fade`` (s): the forecast fade, as in :func:`ecotraj.simulate` (None: the preset's).

    Returns one dict a scenario: ``scenario``, ``within_comfort``, ``planner``, ``preset``,
    ``horizon_s``, ``forecast``, ``terminal_cost``, ``tracking_fade``, ``failures`` (the broken expectations, one line each; empty when the run
    passes) and ``ego`` (the run's metrics, as in :func:`ecotraj.simulate`'s summary).
    Raises :class:`ecotraj.UnknownNameError` or :class:`ecotraj.InvalidParameterError` on bad
    input.
    """
    v = load_vehicle(vehicle)
    _check_number("horizon", horizon)
    if tracking_fade is not None:
        _check_number("tracking_fade", tracking_fade)
    if preset is None and planner == "nlp":
        preset = "nlp"
    p = resolve_planner(planner)
    names = scenario_names() if scenarios is None else list(scenarios)
    for name, opt in (("forecast", forecast), ("terminal_cost", terminal_cost)):
        if opt is not None and not isinstance(opt, str):
            raise InvalidParameterError(f"invalid parameter `{name}`: must be a name (str), got {opt!r}")
    return [_core.run_safety_scenario(v, name, p, horizon=float(horizon), preset=preset, forecast=forecast,
                                      terminal_cost=terminal_cost, tracking_fade=tracking_fade) for name in names]
