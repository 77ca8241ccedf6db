"""Fit the planners' fuel model F(v, u) from an engine map (the paper's Algorithm 1 and least
squares, in Rust: ``eco_core::fit``), use a fitted model as a vehicle's fuel model, and draw
the fit as the paper's Fig. 2.

    >>> import ecotraj
    >>> r = ecotraj.fit.fit_fuel_model(constrained=True)     # the shipped truck engine
    >>> r.o, r.c, r.mean_abs_error_ml_s
    >>> r.save("MODEL.json")
    >>> ecotraj.simulate("truck", "HWFET", fuel_model="MODEL.json")

Units: v in m/s, u (traction acceleration, u = a + k1 v^2 + k2 on the flat) in m/s^2, fuel
rates in ml/s; engine speed rad/s, torque N m, BSFC g/kWh.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ecotraj import _core
from ecotraj._core import InvalidParameterError, Vehicle

PathLike = Union[str, "os.PathLike[str]"]

#: The keys of :meth:`FitResult.summary` (and of ``ecotraj fit --json``), in order.
SUMMARY_KEYS = (
    "o",
    "c",
    "samples",
    "mean_abs_error_ml_s",
    "mean_abs_error_general_ml_s",
    "max_abs_error_ml_s",
    "dropped",
    "general_samples",
    "rms_error_ml_s",
    "min_fitted_rate_ml_s",
    "idle_rate",
    "constrained",
    "sampling",
    "solver_status",
)

#: Sampling rules (see ``eco_core::fit::Sampling``): ``physical`` respects the engine's limits
#: (default); ``paper-code`` computes the samples as the authors' code did (no limits, BSFC held
#: at the map's edge) and reproduces the paper's published fit quality.
SAMPLINGS = ("physical", "paper-code")


class FitResult:
    """A fit's result: the coefficients, the error statistics and the samples.

    Attributes: ``o`` (o0..o4), ``c`` (c0..c2), ``idle_rate`` (ml/s), ``samples``, ``dropped``,
    ``general_samples``, ``mean_abs_error_ml_s``, ``mean_abs_error_general_ml_s`` (None when no
    sample lies in the general region), ``max_abs_error_ml_s``, ``rms_error_ml_s``,
    ``constrained``, ``sampling``, ``settings`` (dict), ``gear_map`` (dict of numpy arrays, one
    entry per kept sample: ``v``, ``u``, ``a``, ``gear``, ``engine_speed``, ``engine_torque``,
    ``rate_ml_s``, ``fitted_ml_s``), ``report`` (the whole report as plain data) and
    ``model_json`` (the MODEL.json text).
    """

    def __init__(self, report: Mapping[str, Any], model_json: str, sources: Optional[Mapping[str, Any]] = None):
        self.report = dict(report)
        self.model_json = model_json
        self.sources = dict(sources or {})
        r = self.report
        self.o: list = [float(x) for x in r["o"]]
        self.c: list = [float(x) for x in r["c"]]
        self.idle_rate = float(r["idle_rate"])
        self.samples = int(r["samples"])
        self.dropped = int(r["dropped"])
        self.general_samples = int(r["general_samples"])
        self.mean_abs_error_ml_s = float(r["mean_abs_error_ml_s"])
        g = r["mean_abs_error_general_ml_s"]
        self.mean_abs_error_general_ml_s = None if g is None else float(g)
        self.max_abs_error_ml_s = float(r["max_abs_error_ml_s"])
        self.rms_error_ml_s = float(r["rms_error_ml_s"])
        self.min_fitted_rate_ml_s = float(r["min_fitted_rate_ml_s"])
        self.constrained = bool(r["constrained"])
        self.solver_status = r.get("solver_status")
        self.settings = dict(r["settings"])
        self.sampling = str(self.settings.get("sampling", "physical"))
        gm = r["gear_map"]
        self.gear_map = {k: np.asarray(gm[k], dtype=np.int64 if k == "gear" else np.float64) for k in gm}

    def summary(self) -> dict:
        """The headline figures as plain data (JSON-ready), :data:`SUMMARY_KEYS` first."""
        d = {k: getattr(self, k) for k in SUMMARY_KEYS}
        d["o"], d["c"] = list(self.o), list(self.c)
        d.update(self.sources)
        return d

    def fuel_model(self) -> dict:
        """``{"o": [...], "c": [...], "idle_rate": ...}``: what a Vehicle takes."""
        return {"o": list(self.o), "c": list(self.c), "idle_rate": self.idle_rate}

    def rate(self, v: Any, u: Any) -> Any:
        """The fitted polynomial F(v, u) (ml/s), not floored, at speed ``v`` (m/s) and traction
        acceleration ``u`` (m/s^2): floats (a float back) or arrays (an array back)."""
        v = np.asarray(v, dtype=float)
        u = np.asarray(u, dtype=float)
        o, c = self.o, self.c
        f = o[0] + v * (o[1] + v * (o[2] + v * (o[3] + v * o[4]))) + (c[0] + v * (c[1] + v * c[2])) * u
        return float(f) if f.ndim == 0 else f

    def save(self, path: PathLike) -> None:
        """Writes MODEL.json to ``path``: ``o``, ``c``, ``idle_rate`` and a ``fit`` summary (how
        it was fitted); ``ecotraj simulate --fuel-model`` and ``load_fuel_model`` read it.

        Raises:
            OSError: the file cannot be written.
        """
        with open(os.fspath(path), "w", encoding="utf-8") as f:
            f.write(self.model_json + "\n")

    def vehicle(self, base: Union[str, Vehicle] = "truck") -> Vehicle:
        """``base`` (a preset name or a Vehicle) with this fuel model.

        Raises:
            UnknownNameError: ``base`` is not a preset's name.
        """
        v = base if isinstance(base, Vehicle) else Vehicle.preset(str(base))
        return with_fuel_model(v, self)

    def __repr__(self) -> str:
        g = self.mean_abs_error_general_ml_s
        gs = "n/a" if g is None else f"{g:.4f}"
        return (
            f"FitResult({self.samples} samples, mean |error| {self.mean_abs_error_ml_s:.4f} ml/s, "
            f"general {gs} ml/s, {'constrained' if self.constrained else 'unconstrained'}, {self.sampling})"
        )


def _opt_path(name: str, x: Any) -> Optional[str]:
    if x is None:
        return None
    if isinstance(x, (str, os.PathLike)):
        return os.fspath(x)
    raise InvalidParameterError(f"invalid parameter `{name}`: expected a path, got {type(x).__name__}")


def _range(name: str, x: Any) -> Optional[Tuple[float, float]]:
    if x is None:
        return None
    try:
        lo, hi = x
        return float(lo), float(hi)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"invalid parameter `{name}`: expected (low, high), got {x!r}") from None


def _count(name: str, x: Any) -> Optional[int]:
    if x is None:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 1:
        raise InvalidParameterError(f"invalid parameter `{name}`: must be an int >= 1, got {x!r}")
    return int(x)


def fit_fuel_model(
    map: Optional[PathLike] = None,  # noqa: A002 (the CLI's --map)
    max_torque: Optional[PathLike] = None,
    drivetrain: Optional[PathLike] = None,
    *,
    constrained: bool = True,
    sampling: str = "physical",
    low_speed: str = "drop",
    speed_range: Optional[Sequence[float]] = None,
    speed_points: Optional[int] = None,
    accel_range: Optional[Sequence[float]] = None,
    accel_points: Optional[int] = None,
    rate_floor: Optional[float] = None,
) -> FitResult:
    """Fits F(v, u) = o0 + o1 v + ... + o4 v^4 + (c0 + c1 v + c2 v^2) u from an engine map.

    - ``map``: BSFC map CSV (``speed_rad_s,torque_nm,bsfc_g_per_kwh``) and ``max_torque``: its
      full-load curve CSV (``speed_rad_s,max_torque_nm``); both or neither: neither is the
      shipped truck engine;
    - ``drivetrain``: a TOML file (``ecotraj._core.truck_drivetrain_toml()`` is the truck's,
      a template); default the truck's;
    - ``constrained``: every coefficient >= 0 and every fitted rate >= the idle rate (the
      paper's fit); default True (False: plain least squares, whose negative coefficients the
      planners would then optimise, as ``ecotraj fit --unconstrained``);
    - ``sampling``: ``physical`` (default: only operating points the engine can reach) or
      ``paper-code`` (as the authors' code; reproduces the published fit quality, see
      crates/eco-core/data/engines/README.md in the source);
    - ``low_speed``: ``drop`` (default) or ``slip-clutch``, below the lowest gear's idle speed;
    - ``speed_range`` (m/s), ``speed_points``, ``accel_range`` (apparent acceleration, m/s^2),
      ``accel_points``: the sampling grid, default the paper's 0..30 x 300 and 0..2 x 20;
    - ``rate_floor``: the constrained fit's floor and the model's idle rate (ml/s), default
      the drivetrain's ``idle_fuel_rate_ml_s``.

    Bad input (a malformed map, a drivetrain without gears, ...) raises an
    :class:`ecotraj.EcoError` subclass naming the file and line.
    """
    if sampling not in SAMPLINGS:
        err = _core.UnknownNameError(f"unknown fit sampling `{sampling}` (known: {', '.join(SAMPLINGS)})")
        err.kind, err.name, err.known = "fit sampling", sampling, ", ".join(SAMPLINGS)
        raise err
    if rate_floor is not None and (isinstance(rate_floor, bool) or not isinstance(rate_floor, (int, float))):
        raise InvalidParameterError(f"invalid parameter `rate_floor`: must be a number, got {rate_floor!r}")
    m, t, d = _opt_path("map", map), _opt_path("max_torque", max_torque), _opt_path("drivetrain", drivetrain)
    report, model_json = _core.fit_fuel_model(
        m,
        t,
        d,
        constrained=bool(constrained),
        sampling=sampling,
        low_speed=low_speed,
        speed_range=_range("speed_range", speed_range),
        speed_points=_count("speed_points", speed_points),
        accel_range=_range("accel_range", accel_range),
        accel_points=_count("accel_points", accel_points),
        rate_floor=None if rate_floor is None else float(rate_floor),
    )
    sources = {"map": m or "truck (shipped)", "max_torque": t or "truck (shipped)", "drivetrain": d or "truck (shipped)"}
    return FitResult(report, model_json, sources)


def fit_motor_loss(map: PathLike) -> dict:  # noqa: A002 (the CLI's --motor-map)
    """Fits a battery-electric vehicle's motor, inverter and reduction losses
    P_loss = k1 w + k2 w^2 + T^2 (k3 + k4 w + k5 w^2) (W; motor speed w in rad/s, torque T in
    N m, negative in regen) by least squares with every k >= 0, to a motor map CSV with the
    columns ``speed_rad_s,torque_nm`` and either ``loss_w`` or ``efficiency`` (0..1].

    Returns ``{"loss": {"k1": .., "k5": ..}, "points", "rms_error_w", "max_error_w",
    "max_loss_w"}``; ``loss`` is the vehicle's ``electric.loss`` block. A malformed map raises
    :class:`ecotraj.DataError` naming the file and line.
    """
    path = _opt_path("map", map)
    if path is None:
        raise InvalidParameterError("invalid parameter `map`: a motor map CSV is needed")
    return dict(_core.fit_motor_loss(path))


def load_fuel_model(model: Union[PathLike, FitResult, Mapping[str, Any]]) -> dict:
    """``{"o", "c", "idle_rate"}`` from ``model``: a MODEL.json path, a :class:`FitResult` or a
    mapping with those keys (validated by building a vehicle with it). Coefficients in ml/s per
    (m/s)^k and per m/s^2, the idle rate in ml/s.

    Raises:
        DataError: the file cannot be read or is not a fuel model.
        InvalidParameterError: a key is missing, a coefficient out of range, or ``model`` is of
            another type.
    """
    if isinstance(model, FitResult):
        return model.fuel_model()
    if isinstance(model, (str, os.PathLike)):
        return dict(_core.load_fuel_model(os.fspath(model)))
    if isinstance(model, Mapping):
        missing = [k for k in ("o", "c", "idle_rate") if k not in model]
        if missing:
            raise InvalidParameterError(f"invalid parameter `fuel_model`: missing {', '.join(missing)} (needs o, c, idle_rate)")
        return {"o": list(model["o"]), "c": list(model["c"]), "idle_rate": model["idle_rate"]}
    raise InvalidParameterError(
        f"invalid parameter `fuel_model`: expected a MODEL.json path, a FitResult or a dict, got {type(model).__name__}"
    )


def with_fuel_model(vehicle: Vehicle, model: Union[PathLike, FitResult, Mapping[str, Any]]) -> Vehicle:
    """A copy of ``vehicle`` whose fuel model is ``model`` (see :func:`load_fuel_model`)."""
    m = load_fuel_model(model)
    return vehicle.replace(fuel_o=m["o"], fuel_c=m["c"], idle_rate=m["idle_rate"])


# ---------------------------------------------------------------------------------------------
# Fig. 2: the fitted surface and the chosen gear over (v, u).


def _sample_grid(result: FitResult) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (v, a) sampling grid as 2-D arrays V, U (traction) and the gear (0 where no gear
    served), from the kept samples; u of dropped cells from u - a = k1 v^2 + k2 fitted to the
    kept ones (exact on the flat)."""
    g = result.gear_map
    s = result.settings
    vs = np.linspace(s["speed_range"][0], s["speed_range"][1], int(s["speed_points"]))
    acc = np.linspace(s["accel_range"][0], s["accel_range"][1], int(s["accel_points"]))
    iv = np.clip(np.searchsorted(vs, g["v"] - 1e-9), 0, len(vs) - 1)
    ia = np.clip(np.searchsorted(acc, g["a"] - 1e-9), 0, len(acc) - 1)
    # Road load u - a = k1 v^2 + k2, least squares on the kept samples.
    A = np.stack([g["v"] ** 2, np.ones_like(g["v"])], 1)
    k1, k2 = np.linalg.lstsq(A, g["u"] - g["a"], rcond=None)[0]
    V, Acc = np.meshgrid(vs, acc, indexing="ij")
    U = Acc + k1 * V**2 + k2
    gear = np.zeros(V.shape, dtype=int)
    gear[iv, ia] = g["gear"]
    return V, U, gear, acc


def plot_fit(result: FitResult, path: Optional[PathLike] = None, title: Optional[str] = None):
    """Draws the paper's Fig. 2: (a) the fitted F(v, u) over the sampled (v, u) with contour
    labels and the general region, (b) the gear chosen for each sample. Writes a PNG when
    ``path`` is given; returns the matplotlib figure.

    Raises:
        MissingExtraError: matplotlib (the extra ``plot``) is not installed.
    """
    from ecotraj.extras import require

    matplotlib = require("plot", "the fit's figure")

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    V, U, gear, _ = _sample_grid(result)
    served = gear > 0
    F = np.ma.masked_where(~served, result.rate(V, U))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 4.8), constrained_layout=True)

    from matplotlib.ticker import MaxNLocator

    levels = MaxNLocator(nbins=24).tick_values(float(F.min()), float(F.max()))
    cf = ax1.contourf(V, U, F, levels=levels, cmap="RdYlGn_r")
    cl = ax1.contour(V, U, F, levels=levels[::3], colors="k", linewidths=0.5)
    ax1.clabel(cl, inline=True, fontsize=7, fmt="%.1f")
    fig.colorbar(cf, ax=ax1, label="fitted fuel rate F(v, u) (ml/s)")
    gv = result.settings.get("general_speed", (5.0, 25.0))
    gu = result.settings.get("general_traction", (0.1, 1.0))
    ax1.add_patch(
        plt.Rectangle((gv[0], gu[0]), gv[1] - gv[0], gu[1] - gu[0], fill=False, ls="--", lw=1.2, ec="navy")
    )
    ax1.text(gv[0] + 0.3, gu[1] - 0.03, "general region", color="navy", fontsize=8, va="top")
    g = result.mean_abs_error_general_ml_s
    ax1.set_title(
        f"(a) Fitted fuel model: mean |error| {result.mean_abs_error_ml_s:.4f} ml/s, "
        f"general {'n/a' if g is None else f'{g:.4f}'} ml/s",
        fontsize=10,
    )

    n_gears = max(int(gear.max()), 1)
    base = plt.get_cmap("viridis", n_gears)
    cmap = ListedColormap([base(k) for k in range(n_gears)]).with_extremes(bad="white")
    norm = BoundaryNorm(np.arange(0.5, n_gears + 1.5), n_gears)
    G = np.ma.masked_where(~served, gear)
    pm = ax2.pcolormesh(V, U, G, cmap=cmap, norm=norm, shading="nearest")
    fig.colorbar(pm, ax=ax2, ticks=range(1, n_gears + 1), label="gear")
    # Label each gear's region at its median sample.
    for k in range(1, n_gears + 1):
        m = gear == k
        if m.sum() >= 8:
            wide = np.ptp(V[m]) > 0.08 * np.ptp(V)
            ax2.text(np.median(V[m]), np.median(U[m]), str(k), ha="center", va="center", fontsize=11 if wide else 8,
                     color="white" if k <= n_gears / 2 else "black", weight="bold")
    ax2.set_title(f"(b) Optimised gear selection ({result.sampling} sampling)", fontsize=10)
    if (~served).any():
        ax2.text(0.99, 0.01, f"white: no gear can serve ({result.dropped} samples dropped)", transform=ax2.transAxes,
                 ha="right", va="bottom", fontsize=8)
    for ax in (ax1, ax2):
        ax.set_xlabel("vehicle speed v (m/s)")
        ax.set_ylabel("traction acceleration u (m/s$^2$)")
        ax.set_xlim(float(V.min()), float(V.max()))
        ax.set_ylim(float(U.min()), float(U.max()))
    fig.suptitle(title or "Fitted fuel model and optimised gear selection (Fig. 2)", fontsize=11)
    if path is not None:
        fig.savefig(os.fspath(path), dpi=130)
        plt.close(fig)
    return fig


def _finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def summary_json(result: FitResult, indent: Optional[int] = None) -> str:
    """:meth:`FitResult.summary` as one JSON object."""
    return json.dumps({k: _finite_or_none(v) for k, v in result.summary().items()}, indent=indent, allow_nan=False)
