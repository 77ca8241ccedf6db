"""SUMO co-simulation: an ecotraj planner drives one vehicle (the ego) of an Eclipse SUMO
scenario at every SUMO step (0.1 s), in real traffic with lane changes, cut-ins, traffic
lights and hills; SUMO runs in-process through ``libsumo`` (``traci`` as the fallback).
Needs the ``sumo`` extra (``pip install 'ecotraj[sumo]'``).

- :func:`run`: one run of a bundled scenario (:data:`SCENARIOS`) or a user's ``.sumocfg``;
- :func:`compare`: the same seeded traffic with the ego driven by SUMO's Krauss model, by
  IDM, and by ecotraj's ``qp`` and ``sqp``;
- what the coupling assumes (sensing, forecast, lights, no leader): :mod:`ecotraj.sumo.coupling`.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from typing import Any, Optional, Sequence, Union

from ecotraj.sumo.coupling import DRIVERS, SumoError, SumoRun
from ecotraj.sumo.scenarios import SCENARIOS

__all__ = ["DRIVERS", "SCENARIOS", "SumoComparison", "SumoError", "SumoRun", "compare", "run", "scenario_names"]


def scenario_names() -> list:
    """The bundled scenarios' names."""
    return list(SCENARIOS)


def _scenario_config(scenario: Optional[str], sumocfg: Optional[str], folder: str) -> str:
    from ecotraj._core import InvalidParameterError
    from ecotraj.sumo.scenarios import write_scenario

    if (scenario is None) == (sumocfg is None):
        raise InvalidParameterError("invalid parameter `scenario`: give either a bundled scenario or a sumocfg")
    if scenario is not None:
        return write_scenario(scenario, folder)
    return os.fspath(sumocfg)  # type: ignore[arg-type]


def run(scenario: Optional[str] = None, *, sumocfg: Optional[str] = None, ego: str = "ego", driver: str = "sqp",
        **options: Any) -> SumoRun:
    """One SUMO run of the bundled ``scenario`` or of a user's ``sumocfg`` with the vehicle
    ``ego`` driven by ``driver`` (``krauss``, ``idm``, ``qp``, ``sqp``). ``options``: those of
    :func:`ecotraj.sumo.coupling.run` (``vehicle``, ``horizon``, ``preset``, ``end``,
    ``seed``, ``idm_type``, ``fcd_output``, ``emission_class``)."""
    from ecotraj.sumo import coupling

    with tempfile.TemporaryDirectory(prefix="ecotraj-scenario-") as folder:
        cfg = _scenario_config(scenario, sumocfg, folder)
        result = coupling.run(cfg, ego=ego, driver=driver, **options)
        result.summary["scenario"] = scenario or os.path.abspath(os.fspath(sumocfg))  # type: ignore[arg-type]
        return result


class SumoComparison:
    """The drivers' runs in the same seeded traffic: ``runs`` (driver -> :class:`SumoRun`)."""

    def __init__(self, scenario: str, runs: dict, seed: int) -> None:
        self.scenario = scenario
        self.runs = runs
        self.seed = seed

    def to_dict(self) -> dict:
        """One object in the layout of ``ecotraj compare --json``: each driver under ``runs``
        with its ``ego`` metrics and ``real_time_factor``."""
        from ecotraj.simulation import _json_safe

        first = next(iter(self.runs.values())).summary
        return _json_safe({
            "scenario": self.scenario,
            "vehicle": first["vehicle"],
            "seed": self.seed,
            "dt_s": first["dt_s"],
            "sumo_emission_class": first["sumo_emission_class"],
            "planners": list(self.runs),
            "runs": {d: {"ego": r.summary["ego"], "real_time_factor": r.summary["real_time_factor"],
                         "real_time_factor_cpu": r.summary["real_time_factor_cpu"],
                         "planner_ms_per_step": r.summary["planner_ms_per_step"], "wall_s": r.summary["wall_s"],
                         "sim_s": r.summary["sim_s"], "ended": r.summary["ended"],
                         "others_emergency_braking_steps": r.summary["others_emergency_braking_steps"],
                         "settings_preset": r.summary["settings_preset"], "leaders": r.leaders}
                     for d, r in self.runs.items()},
        })

    def to_json(self, indent: Optional[int] = None) -> str:
        import json

        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def table(self) -> str:
        """The comparison as a readable table, one column per driver."""
        first = next(iter(self.runs.values())).summary
        rows = [
            ("fuel, ecotraj model (ml)", "fuel_ml", 1), ("L/100km, ecotraj model", "l_per_100km", 3),
            ("fuel, SUMO HBEFA4 (ml)", "fuel_sumo_ml", 1), ("L/100km, SUMO HBEFA4", "l_per_100km_sumo", 3),
            ("travel time (s)", "travel_time_s", 1), ("distance (m)", "distance_m", 0),
            ("min gap (m)", "min_gap_m", 2), ("min time to collision (s)", "min_ttc_s", 2),
            ("collisions", "collisions", 0), ("emergency steps (ecotraj)", "emergency_steps", 0),
            ("SUMO emergency braking steps", "sumo_emergency_braking_steps", 0),
            ("harsh braking steps (< -3 m/s^2)", "harsh_braking_steps", 0),
            ("followers' mean travel time (s)", "followers_travel_time_s", 1),
            ("followers arrived", "followers_arrived", 0), ("leaders seen", "leaders_seen", 0),
        ]
        names = list(self.runs)
        width = max(10, *(len(n) + 2 for n in names))
        lines = [f"SUMO scenario {self.scenario}, seed {self.seed}; ego: {first['vehicle']} "
                 f"(SUMO class {first['sumo_emission_class']}); step {first['dt_s']:g} s", "",
                 f"{'':<34}" + "".join(f"{n:>{width}}" for n in names)]

        def cell(x: Any, digits: int) -> str:
            if x is None or (isinstance(x, float) and not math.isfinite(x)):
                return "-" if x is None or math.isnan(x) else "inf"
            return f"{x:.{digits}f}" if digits else f"{int(round(x))}"

        for label, key, digits in rows:
            lines.append(f"{label:<34}" + "".join(f"{cell(self.runs[n].summary['ego'].get(key), digits):>{width}}"
                                                  for n in names))
        for label, key, digits in (("planner ms a step", "planner_ms_per_step", 3),
                                   ("real-time factor (wall)", "real_time_factor", 1),
                                   ("real-time factor (CPU)", "real_time_factor_cpu", 1)):
            lines.append(f"{label:<34}" + "".join(f"{cell(self.runs[n].summary[key], digits):>{width}}" for n in names))
        ended = [f"{n}: {r.summary['ended']}" for n, r in self.runs.items() if r.summary["ended"] != "arrived"]
        if ended:
            lines += ["", "ended early: " + "; ".join(ended)]
        return "\n".join(lines) + "\n"

    def plot(self, path: Optional[str] = None) -> Any:
        """Speed, gap and elevation over the route position for every driver (one figure)."""
        from ecotraj.extras import require

        require("plot", "the SUMO comparison figure")
        import matplotlib

        if path is not None:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for name, r in self.runs.items():
            t = r.trajectory
            s0 = t["s"][0]
            axes[0].plot(t["s"] - s0, t["v"], label=name, lw=1)
            gap = np.where(t["leader_id"] != "", t["gap"], np.nan)
            axes[1].plot(t["s"] - s0, gap, lw=1)
        t = next(iter(self.runs.values())).trajectory
        axes[2].plot(t["s"] - t["s"][0], t["elevation"], color="0.3")
        axes[0].set_ylabel("speed (m/s)")
        axes[1].set_ylabel("gap to SUMO leader (m)")
        axes[2].set_ylabel("elevation (m)")
        axes[2].set_xlabel("distance along the ego's route (m)")
        axes[0].legend(ncol=len(self.runs))
        axes[0].set_title(f"ecotraj in SUMO: {self.scenario}, seed {self.seed}")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig


def parse_drivers(text: Union[str, Sequence[str]]) -> list:
    """``"krauss,idm,qp,sqp"`` -> the list; unknown or repeated names are refused."""
    from ecotraj._core import InvalidParameterError, UnknownNameError

    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    for n in names:
        if n not in DRIVERS:
            err = UnknownNameError(f"unknown driver `{n}` (known: {', '.join(DRIVERS)})")
            err.kind, err.name, err.known = "driver", n, ", ".join(DRIVERS)
            raise err
    if not names or len(set(names)) != len(names):
        raise InvalidParameterError(f"invalid parameter `compare`: expected distinct drivers like krauss,sqp, got {text!r}")
    return names


def compare(scenario: Optional[str] = None, *, sumocfg: Optional[str] = None, ego: str = "ego",
            drivers: Union[str, Sequence[str]] = DRIVERS, seed: int = 42, progress: Any = None,
            **options: Any) -> SumoComparison:
    """Runs the same seeded traffic once per driver; see :class:`SumoComparison`."""
    from ecotraj.sumo import coupling

    names = parse_drivers(drivers)
    runs = {}
    with tempfile.TemporaryDirectory(prefix="ecotraj-scenario-") as folder:
        cfg = _scenario_config(scenario, sumocfg, folder)
        for name in names:
            if progress is not None:
                progress(name)
            t0 = time.perf_counter()
            runs[name] = coupling.run(cfg, ego=ego, driver=name, seed=seed, **options)
            runs[name].summary["wall_total_s"] = time.perf_counter() - t0
    return SumoComparison(scenario or os.path.abspath(os.fspath(sumocfg)), runs, seed)  # type: ignore[arg-type]
