"""The clairvoyant optimum: the least fuel any controller can use on a window, knowing the
leader's whole trajectory (eco-core's whole-window SQP, ``ecotraj optimum``), each run's gap
to it, and an independent CasADi/IPOPT build of the same problem to check it against.

The problem (eco-core ``optimum.rs``): steps k = 0..K-1 of dt, states (S_k, V_k) before each
step, A_k = (V_{k+1} - V_k) / dt, U_k = A_k + B_k + R(V_k, theta(S_k)); the closed loop's
limits (gap band at k = 1..K-1, speed, apparent acceleration, traction, brake, and the jerk
limit |A_k - A_{k-1}| <= jerk dt with A_{-1} = 0); objective ``fuel``: sum (F_k + r_k) dt +
reg * sum (A_k^2 + B_k^2) with r_k >= idle - F_k, r_k >= 0 (the floored fuel), or ``mpc``: the
planners' objective summed over the window. The band is softened under the planners' exact
L1 penalties, so every window has a bound; the summary reports the slacks (``band_below_m``,
``band_above_m``, ``band_violations``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np

from ecotraj import _core
from ecotraj._core import InvalidParameterError
from ecotraj.nlp import resistance
from ecotraj.simulation import _json_safe, load_cycle, load_road, load_vehicle

#: The summary's keys in the documented order (extra keys follow).
SUMMARY_KEYS = ("fuel_ml", "distance_m", "l_per_100km", "mean_speed_m_s", "status", "iterations", "solve_s",
                "kkt_residual")


@dataclass
class OptimumResult:
    """The optimum of one window: ``summary`` (JSON-ready), ``trajectory`` (numpy arrays, as a
    closed-loop run's), ``problem`` (the problem's data, see :func:`solve_ipopt`)."""

    summary: dict
    trajectory: dict
    problem: dict = field(repr=False)
    vehicle: Any = field(default=None, repr=False, compare=False)
    road: Any = field(default=None, repr=False, compare=False)
    label: str = "optimum"

    def to_json(self, indent: Optional[int] = None) -> str:
        """The summary as one JSON object (non-finite numbers become null)."""
        return json.dumps(_json_safe(self.summary), indent=indent, allow_nan=False)

    def gap_pct(self, l_per_100km: float) -> float:
        """A run's L/100km above this bound (%)."""
        return 100.0 * (l_per_100km - self.summary["l_per_100km"]) / self.summary["l_per_100km"]


def _ordered(summary: dict) -> dict:
    out = {k: summary[k] for k in SUMMARY_KEYS}
    out.update({k: v for k, v in summary.items() if k not in out})
    return out


def _scenario(vehicle, cycle, road):
    return load_vehicle(vehicle), load_cycle(cycle), load_road(road)


def optimum(vehicle: Any = "truck", cycle: Any = "HWFET", road: Any = "flat", *, objective: str = "fuel",
            dt: float = 0.1, start: Optional[float] = None, end: Optional[float] = None, preset: str = "sqp",
            d_init: float = 50.0, regularisation: float = 1e-2, max_iterations: int = 200,
            **settings: Any) -> OptimumResult:
    """The whole-window optimum (eco-core's SQP, warm-started from the QP closed loop). The
    limits are the closed loop's with the settings preset (``sqp`` by default: band 10..110 m)
    and ``settings``, keys of ``preset_settings`` (``w1``, ``d_min``, ...), over it.

    Ctrl-C stops the solve within about 0.1 s: KeyboardInterrupt, whose ``result`` holds
    the last accepted iterate (status ``interrupted``) when the SQP had started."""
    v, c, r = _scenario(vehicle, cycle, road)
    _check_numbers(dt=dt, d_init=d_init, regularisation=regularisation)
    _check_numbers(start=start, end=end, optional=True)
    for name, x in (("objective", objective), ("preset", preset)):
        if not isinstance(x, str):
            raise InvalidParameterError(f"invalid parameter `{name}`: must be a string, got {x!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or not 1 <= max_iterations < 2**32:
        raise InvalidParameterError(f"invalid parameter `max_iterations`: must be an int >= 1, got {max_iterations!r}")
    try:
        out = _core.optimum(v, c, r, objective=objective, dt=float(dt), start=_opt(start), end=_opt(end),
                            preset=preset, d_init=float(d_init), regularisation=float(regularisation),
                            max_iterations=int(max_iterations), **settings)
    except KeyboardInterrupt as e:
        # What the solve reached rides on the interrupt (status "interrupted": the last
        # accepted iterate, no bound; or the whole result if Ctrl-C came as it ended).
        kept = getattr(e, "result", None)
        if isinstance(kept, dict):
            setattr(e, "result", OptimumResult(_ordered(kept["summary"]), kept["trajectory"], kept["problem"],
                                               vehicle=v, road=r))
        raise
    return OptimumResult(_ordered(out["summary"]), out["trajectory"], out["problem"], vehicle=v, road=r)


def _opt(x: Any) -> Optional[float]:
    return None if x is None else float(x)


def _check_numbers(optional: bool = False, **values: Any) -> None:
    for name, x in values.items():
        if x is None and optional:
            continue
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
            raise InvalidParameterError(f"invalid parameter `{name}`: must be a number, got {x!r}")


def window_problem(vehicle: Any = "truck", cycle: Any = "HWFET", road: Any = "flat", **kw: Any) -> dict:
    """The whole-window problem's data (no solve): what :func:`solve_ipopt` builds from."""
    v, c, r = _scenario(vehicle, cycle, road)
    return _core.optimum(v, c, r, problem_only=True, **kw)["problem"]


def _grade(road: Mapping[str, Any], s):
    import casadi as ca

    if "Sines" in road:
        g = road["Sines"]
        out = g["theta0"] + 0 * s
        for a, wl in zip(g["amplitudes"], g["wavelengths"]):
            out = out + a * ca.sin(2 * np.pi * s / wl)
        return out
    t = road["Table"]
    d, gr = list(t["distance"]), list(t["grade"])
    if len(d) == 1:
        return gr[0] + 0 * s
    f = ca.interpolant("grade", "linear", [d], gr)
    lo, hi = d[0], d[-1]
    return f(ca.fmin(ca.fmax(s, lo), hi))


def solve_ipopt(problem: Mapping[str, Any], start: Optional[Mapping[str, np.ndarray]] = None, *,
                tol: float = 1e-10, max_iter: int = 3000, print_level: int = 0) -> dict:
    """The same whole-window problem built independently in CasADi and solved by IPOPT.

    ``start``: a closed-loop record on the window (``v``, ``a``, ``b`` per step) as the initial
    guess (default: the leader's speeds). Returns ``objective``, ``v`` (K + 1), ``s`` (K),
    ``a``, ``b``, the band's slacks ``sigma_below`` and ``sigma_above`` (K - 1, m), ``status``,
    ``iterations``, ``solve_s``.

    Raises:
        MissingExtraError: CasADi (the extra ``nlp``) is not installed.
    """
    from ecotraj.extras import require

    ca = require("nlp", "the IPOPT optimum")

    p = problem
    K = len(p["leader_s"])
    dt, veh, band = p["dt"], p["vehicle"], p["band"]
    o, c, idle = veh["fuel"]["o"], veh["fuel"]["c"], veh["fuel"]["idle_rate"]
    fuel_obj = p["objective"] == "fuel"
    Vx, B, Sx = ca.SX.sym("V", K), ca.SX.sym("B", K), ca.SX.sym("S", K - 1)
    R = ca.SX.sym("r", K) if fuel_obj else None
    V = ca.vertcat(p["v0"], Vx)
    S = ca.vertcat(p["s0"], Sx)
    v = V[:K]
    A = (V[1:] - V[:K]) / dt
    th = _grade(p["road"], S)
    U = A + B + resistance(veh, v, th, ca.cos, ca.sin)
    F = o[0] + v * (o[1] + v * (o[2] + v * (o[3] + v * o[4]))) + (c[0] + v * (c[1] + v * c[2])) * U
    if fuel_obj:
        f = ca.sum1(F + R) * dt + p["regularisation"] * ca.sum1(A**2 + B**2)
    else:
        w = p["weights"]
        f = ca.sum1(w["w1"] * (v - np.asarray(p["leader_v"])) ** 2 + w["w2"] * (A**2 + B**2) + w["w3"] * F)
    # The band softened under the exact L1 penalties (slacks below d_min and above d_max).
    # IPOPT must not relax the slacks' bounds (its default 1e-8 a slack, times the penalty at
    # every state, took 0.07 ml off a minute's objective).
    Lo, Hi = ca.SX.sym("sigma_below", K - 1), ca.SX.sym("sigma_above", K - 1)
    f = f + band["penalty_below"] * ca.sum1(Lo) + band["penalty_above"] * ca.sum1(Hi)
    jdt = p["jerk_max"] * dt
    jerk = A - ca.vertcat(p["a_prev"], A[: K - 1])
    sl = np.asarray(p["leader_s"])
    term = sl[1:] - S[1:] - band["time_headway"] * V[1:K]
    g = [S[1:] - S[: K - 1] - 0.5 * dt * (V[: K - 1] + V[1:K]), term + Lo, term - Hi, A, U, jerk]
    lbg = [np.zeros(K - 1), np.full(K - 1, band["d_min"]), np.full(K - 1, -np.inf), np.full(K, p["a_min"]),
           np.zeros(K), np.full(K, -jdt)]
    ubg = [np.zeros(K - 1), np.full(K - 1, np.inf), np.full(K - 1, band["d_max"]), np.full(K, p["a_max"]),
           np.full(K, veh["u_max"]), np.full(K, jdt)]
    if fuel_obj:
        g.append(F + R)
        lbg.append(np.full(K, idle))
        ubg.append(np.full(K, np.inf))
    xs = [Vx, B, Sx, Lo, Hi] + ([R] if fuel_obj else [])
    x = ca.vertcat(*xs)
    vmax = veh["v_max"]
    lbx = [np.r_[np.zeros(K - 1), -np.inf], np.zeros(K), np.full(K - 1, -np.inf), np.zeros(K - 1), np.zeros(K - 1)]
    ubx = [np.r_[np.full(K - 1, vmax), np.inf], np.full(K, veh["b_max"]), np.full(K - 1, np.inf),
           np.full(K - 1, np.inf), np.full(K - 1, np.inf)]
    if fuel_obj:
        lbx.append(np.zeros(K))
        ubx.append(np.full(K, np.inf))
    # Initial guess: the start record's speeds by its accelerations, positions by the kinematics.
    if start is not None:
        vv = p["v0"] + dt * np.cumsum(np.asarray(start["a"], float))
        bb = np.maximum(np.asarray(start["b"], float), 0.0)
    else:
        vv = np.r_[np.asarray(p["leader_v"][1:], float), p["leader_v"][-1]]
        bb = np.zeros(K)
    vfull = np.r_[p["v0"], vv]
    ss = p["s0"] + np.cumsum(0.5 * dt * (vfull[:-1] + vfull[1:]))[: K - 1]
    term0 = sl[1:] - ss - band["time_headway"] * vfull[1:K]
    lo0, hi0 = np.maximum(band["d_min"] - term0, 0.0), np.maximum(term0 - band["d_max"], 0.0)
    x0 = [vv, bb, ss, lo0, hi0] + ([np.zeros(K)] if fuel_obj else [])
    solver = ca.nlpsol("ecotraj_optimum", "ipopt", {"x": x, "f": f, "g": ca.vertcat(*g)},
                       {"print_time": False, "ipopt": {"tol": tol, "max_iter": max_iter, "print_level": print_level,
                                                       "sb": "yes", "bound_relax_factor": 0.0}})
    t0 = time.perf_counter()
    sol = solver(x0=np.concatenate(x0), lbx=np.concatenate(lbx), ubx=np.concatenate(ubx), lbg=np.concatenate(lbg),
                 ubg=np.concatenate(ubg))
    solve_s = time.perf_counter() - t0
    stats = solver.stats()
    xo = np.asarray(sol["x"]).ravel()
    vo = np.r_[p["v0"], xo[:K]]
    return {
        "objective": float(sol["f"]),
        "v": vo,
        "a": np.diff(vo) / dt,
        "b": xo[K: 2 * K],
        "s": np.r_[p["s0"], xo[2 * K: 3 * K - 1]],
        "sigma_below": xo[3 * K - 1: 4 * K - 2],
        "sigma_above": xo[4 * K - 2: 5 * K - 3],
        "status": stats["return_status"],
        "success": bool(stats["success"]),
        "iterations": int(stats["iter_count"]),
        "solve_s": solve_s,
    }
