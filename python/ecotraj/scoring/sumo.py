"""The ``sumo-emissions`` scorer: SUMO's HBEFA4 emission model on the trace, through the
``emissionsDrivingCycle`` tool that the ``eclipse-sumo`` package ships
(``pip install 'ecotraj[sumo]'``; the tool is found through the package's ``sumo.SUMO_HOME``).

Emission classes (HBEFA 4.2 subsegments, SUMO's default model since 1.23):
- sedan: ``HBEFA4/PC_petrol_Euro-6ab``, a petrol passenger car of the current fleet's
  majority norm (the sedan is a 1200 kg petrol car);
- truck: ``HBEFA4/RT_le7.5t_Euro-VI_A-C``, a diesel rigid truck up to 7.5 t, Euro VI (the
  truck is a 4800 kg diesel).
HBEFA's classes carry their own mass and road load, not the project's body.

The timeline is the trace's time, speed (m/s), acceleration and slope (degrees); the tool's
fuel rate (mg/s) is converted at the fuel's density: diesel 0.85 g/ml (the truck's, as the
fit), petrol 0.745 g/ml (within EN 228's 0.720-0.775). No step is flagged: HBEFA4 is defined
at every speed, acceleration and slope.
"""

from __future__ import annotations

import csv
import math
import os
import subprocess
import tempfile
from typing import Any, Optional

import numpy as np

from ecotraj._core import EcoError, InvalidParameterError

#: Each preset's emission class and its fuel's density (g/ml).
CLASSES = {
    "sedan": ("HBEFA4/PC_petrol_Euro-6ab", 0.745),
    "truck": ("HBEFA4/RT_le7.5t_Euro-VI_A-C", 0.85),
}
#: Column of the fuel rate (mg/s) in the tool's output: time;v;a;slope;CO;CO2;HC;PMx;NOx;fuel;electricity.
FUEL_COLUMN = 9


def tool() -> tuple[str, dict]:
    """The ``emissionsDrivingCycle`` executable of the installed ``eclipse-sumo`` and the
    environment to run it in."""
    from ecotraj.extras import require  # noqa: PLC0415 (the extra is imported on first use)

    try:
        sumo = require("sumo", "scorer `sumo-emissions`")
    except ImportError as e:  # installed, but it does not import
        raise EcoError(f"scorer `sumo-emissions`: SUMO does not import ({e})") from None
    home = sumo.SUMO_HOME
    exe = os.path.join(home, "bin", "emissionsDrivingCycle")
    if not os.path.isfile(exe):
        raise EcoError(f"scorer `sumo-emissions`: the eclipse-sumo package has no {exe}")
    return exe, dict(os.environ, SUMO_HOME=home)


def score_trace(vehicle: Any, time: np.ndarray, v: np.ndarray, a: np.ndarray, grade: np.ndarray,
                emission_class: Optional[str] = None, density_g_per_ml: Optional[float] = None) -> dict:
    """Runs the tool on the trace; the fuel per step (ml/s) and in total. ``emission_class``
    and ``density_g_per_ml`` (of its fuel) default to the preset's (:data:`CLASSES`)."""
    default_class, default_density = CLASSES.get(vehicle.name.lower(), (None, None))
    emission_class = emission_class or default_class
    density = density_g_per_ml or default_density
    if emission_class is None or density is None:
        raise InvalidParameterError(
            f"invalid parameter `emission_class`: vehicle `{vehicle.name}` has no default HBEFA4 class "
            "(known: sedan, truck); pass emission_class (e.g. HBEFA4/PC_petrol_Euro-6ab) and density_g_per_ml"
        )
    if not (isinstance(density, (int, float)) and math.isfinite(density) and density > 0):
        raise InvalidParameterError(f"invalid parameter `density_g_per_ml`: must be a number > 0, got {density!r}")
    exe, env = tool()
    with tempfile.TemporaryDirectory(prefix="ecotraj-sumo-") as tmp:
        timeline = os.path.join(tmp, "timeline.csv")
        out = os.path.join(tmp, "emissions.csv")
        with open(timeline, "w", encoding="utf-8") as f:
            for row in zip(time, v, a, np.degrees(grade)):
                f.write(";".join(repr(float(x)) for x in row) + "\n")
        cmd = [exe, "-t", timeline, "--have-slope", "-e", emission_class, "-o", out]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        if done.returncode != 0 or not os.path.isfile(out):
            msg = (done.stderr or done.stdout).strip().splitlines()
            raise EcoError(f"emissionsDrivingCycle failed with class {emission_class}: {msg[0] if msg else done.returncode}")
        with open(out, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f, delimiter=";") if r and not r[0].startswith("#")]
    if len(rows) != len(time):
        raise EcoError(f"emissionsDrivingCycle returned {len(rows)} rows for a trace of {len(time)} steps")
    rate = np.array([float(r[FUEL_COLUMN]) for r in rows]) / 1000.0 / density
    dt = np.diff(time, append=time[-1] + (time[-1] - time[-2]))
    fuel = float(np.sum(rate * dt))
    if not math.isfinite(fuel):
        raise EcoError(f"emissionsDrivingCycle returned a fuel rate that is not finite with class {emission_class}")
    return {"rate_ml_s": rate, "fuel_ml": fuel, "flagged_steps": 0, "emission_class": emission_class}
