"""The NLP reference planner: the horizon problem of DESIGN.md as one CasADi ``nlpsol``.

The planner solves exactly the horizon problem every ecotraj planner solves::

    minimise  sum_i w1_i (V_i - VL_i)^2 + w2 A_i^2 + w2 B_i^2 + w3 F(V_i, U_i)
              + sum_{i>=1} (penalty_below * sl_i + penalty_above * su_i) + T(S_N, V_N)
    s.t.      S_0 = s0, V_0 = v0,
              S_{i+1} = S_i + V_i dt + A_i dt^2/2,  V_{i+1} = V_i + A_i dt   (i = 0..N-2)
              A_i = U_i - B_i - (k1 V_i^2 + k2 cos G_i + k3 sin G_i)          (i = 0..N-1)
              d_min <= SL_i - (S_i + t_h V_i) + sl_i - su_i <= d_max          (i = 1..N-1)
              0 <= V <= v_max, a_min <= A <= a_max, 0 <= U <= u_max, 0 <= B <= b_max,
              sl, su >= 0
              |A_0 - a_prev| <= j dt, |A_i - A_{i-1}| <= j dt     (with a jerk limit j)
              S_{N-1} + D(V_{N-1}, A_{N-1}) - sl_{N-1} <= bound   (with the terminal condition)

with w1_i = w1 exp(-i dt / tracking_fade) (the problem dict's ``tracking_fade``, eco-core's
``problem::tracking_weight``; None: w1 on every stage) and
F(v, u) = o0 + o1 v + ... + o4 v^4 + (c0 + c1 v + c2 v^2) u. For a battery-electric
vehicle (the problem dict's ``electric``, eco-core's ``ev::EvModel``) F is the battery power
P_b(V, U) in kW (eco-core's ``ev`` module gives the expression), U may go negative (regen) and
the lower bound U >= 0 becomes the regen limit, two rows per stage appended after the others:
U + r_T fade(V) >= 0 (motor torque with the low-speed fade) and M V U + P_r >= 0 (power). T is
the terminal cost on the
end state S_N = S_{N-1} + V_{N-1} dt + A_{N-1} dt^2/2, V_N = V_{N-1} + A_{N-1} dt (eco-core's
``terminal_cost`` module; the problem dict's ``terminal_cost``, None: none):

    energy-credit:  T = -scale w3 / dt * c1 * (V_N^2 / 2 + k3 sin(G_{N-1}) (S_N - s0))
                    (for an EV c1 is M / 1000, the wheel work's value in kJ)
    end-speed:      T = weight (V_N - VL_{N-1})^2

One two-sided row per stage
carries both slacks: at the optimum it is the same exact L1 softening as the QP's two rows
(a metre below d_min costs ``penalty_below``, a metre above d_max ``penalty_above``).

The NLP is built once per horizon length N (and cached): everything a step changes is either
in the parameter vector (dt, t_h, weights, vehicle and fuel coefficients, leader prediction,
grade) or in the bounds (current state, d_min, d_max, speed/acceleration/traction/brake limits),
so a closed loop never rebuilds it. Positions are solved relative to s0 (well scaled whatever
the odometer says) and the slacks are scaled inside the NLP (the lower by 1/100, the upper by
1/10) so that no objective gradient exceeds 100 (IPOPT's gradient-based scaling then leaves
the problem alone).

The jerk rows and the terminal safe-stopping condition are the Rust planners' (eco-core's
``safety`` module documents D, the stopping distance, and the bound): the problem dict's
``jerk_max`` and ``leader_decel`` (None: the paper's problem without them). With a jerk limit
the acceleration bounds widen to what the limit allows from a_prev, as in the Rust planners.

The gap penalties are the problem dict's ``penalty_below`` and ``penalty_above`` (eco-core's
``GapBand``, the Rust planners' too); a dict without them gets eco-core's defaults
(:func:`default_penalties`).

Variables are stored stage-wise, states first: stage i holds S_i, V_i, then A_i, U_i, B_i and,
for i >= 1, sl_i, su_i; the constraints come stage by stage, the two kinematic rows of stage i
(with coefficient +1 on stage i+1) before stage i's own rows. That is the banded layout IPOPT's
sparse solver likes and the structure fatrop (``solver="fatrop"``) needs.

The planner protocol (what the Rust closed loop calls through the bindings): ``name``,
``reset()`` and ``plan(problem: dict) -> dict``; see :meth:`NlpPlanner.plan`.

Besides the planner, :func:`evaluate_trajectory` checks any trajectory (from any planner) on
the same footing: objective, dynamics and bound violations, the gap band and a KKT-style
stationarity residual, in plain numpy.

Reference solutions: :func:`reference_planner` is IPOPT run to tol 1e-12 with no bound
relaxation, cold on every problem; :func:`record_solutions` solves the recorded horizon
problems (``tests/fixtures/horizon_problems.json``, in the Rust ``HorizonProblem`` serde form,
converted by :func:`protocol_problem`) with it and writes the optima to a JSON fixture, which
the parity tests compare the Rust SQP against. From the command line::

    python -m ecotraj.nlp --record tests/fixtures/nlp_horizon_solutions.json
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from typing import Any, Callable, Mapping, Optional

import numpy as np

__all__ = [
    "CONFIGS",
    "NlpPlanner",
    "REFERENCE_SOLVER_OPTIONS",
    "REFERENCE_TOL",
    "default_penalties",
    "evaluate_trajectory",
    "fatrop_available",
    "protocol_problem",
    "record_solutions",
    "reference_planner",
    "resistance",
    "validate_problem",
]

#: The slacks are solved as sl' = _SL_SCALE * sl and su' = _SU_SCALE * su, so that with the
#: default penalties no objective gradient exceeds 100 (IPOPT then does not rescale the
#: objective, and its tolerance means what it says).
_SL_SCALE = 100.0
_SU_SCALE = 10.0

#: Named configurations: ``paper`` is IPOPT as the paper used it through CasADi (its defaults,
#: tol 1e-8, primal warm start only); ``tuned`` warm-starts primal and dual variables and starts
#: the barrier low; ``fatrop`` is CasADi's structure-exploiting interior-point solver.
CONFIGS = ("paper", "tuned", "fatrop")

_SCALAR_KEYS = (
    "dt", "s0", "v0", "a_prev", "w1", "w2", "w3", "d_min", "d_max", "time_headway",
    "a_min", "a_max", "k1", "k2", "k3", "v_max", "u_max", "b_max", "idle_rate",
)
_ARRAY_KEYS = ("leader_s", "leader_v", "grade")
#: Optional keys: a number, or None / absent for the paper's problem.
_OPTIONAL_KEYS = ("jerk_max", "leader_decel", "tracking_fade")
#: The band's penalties: a positive number, or None / absent for eco-core's default.
_PENALTY_KEYS = ("penalty_below", "penalty_above")

# Parameter vector layout: scalars first, then leader_s - s0, leader_v, grade (N each).
_P_SCALARS = (
    "dt", "time_headway", "w1", "w2", "w3", "k1", "k2", "k3",
    "o0", "o1", "o2", "o3", "o4", "c0", "c1", "c2", "penalty_below", "penalty_above",
    "stop_decel", "stop_jerk", "terminal_bound", "credit_scale", "end_speed_weight",
    # 1 / tracking_fade (0 without a fade): w1_i = w1 exp(-i dt fade_rate).
    "fade_rate",
    # A battery-electric vehicle's (zero otherwise): see _ev_scalars.
    "ev_mass", "ev_g", "ev_h", "ev_l1", "ev_l2", "ev_l3", "ev_l4", "ev_l5", "ev_aux", "ev_c",
    "ev_regen_u", "ev_fade_lo", "ev_fade_hi", "ev_regen_p",
)
_EV_SCALARS = tuple(k for k in _P_SCALARS if k.startswith("ev_"))
_NPS = len(_P_SCALARS)

_IPOPT_STATUS = {
    "Solve_Succeeded": "converged",
    "Solved_To_Acceptable_Level": "converged",
    "Feasible_Point_Found": "converged",
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Maximum_CpuTime_Exceeded": "max_iterations",
    "Maximum_WallTime_Exceeded": "max_iterations",
}


# ---------------------------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------------------------


def validate_problem(problem: Mapping[str, Any]) -> dict:
    """Checks a problem dict and returns a normalised copy (floats, float64 arrays, lists).

    Raises ``ValueError`` naming the offending field.
    """
    if not isinstance(problem, Mapping):
        raise ValueError(f"problem must be a dict, got {type(problem).__name__}")
    missing = [k for k in (*_SCALAR_KEYS, "stages", "fuel_o", "fuel_c", *_ARRAY_KEYS) if k not in problem]
    if missing:
        raise ValueError(f"problem is missing field(s): {', '.join(missing)}")
    out: dict[str, Any] = {k: _finite_number(problem, k) for k in _SCALAR_KEYS}
    stages = problem["stages"]
    if isinstance(stages, bool) or not isinstance(stages, (int, np.integer)) or stages < 2:
        raise ValueError(f"problem['stages'] must be an int >= 2, got {stages!r}")
    n = int(stages)
    out["stages"] = n
    for k in _ARRAY_KEYS:
        try:
            arr = np.asarray(problem[k], dtype=np.float64).reshape(-1).copy()
        except (TypeError, ValueError):
            raise ValueError(f"problem['{k}'] must be an array of floats") from None
        if arr.shape != (n,):
            raise ValueError(f"problem['{k}'] must have length stages = {n}, got {arr.size}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"problem['{k}'] holds a non-finite value")
        out[k] = arr
    for k, m in (("fuel_o", 5), ("fuel_c", 3)):
        try:
            c = [float(x) for x in problem[k]]
        except (TypeError, ValueError):
            raise ValueError(f"problem['{k}'] must be a list of {m} numbers") from None
        if len(c) != m or not all(math.isfinite(x) for x in c):
            raise ValueError(f"problem['{k}'] must be {m} finite numbers, got {problem[k]!r}")
        out[k] = c
    defaults: dict[str, Optional[float]] = dict(zip(_PENALTY_KEYS, default_penalties()))
    for k in (*_OPTIONAL_KEYS, *_PENALTY_KEYS):
        opt = None if problem.get(k) is None else _finite_number(problem, k)
        if opt is not None and not opt > 0:
            raise ValueError(f"problem['{k}'] must be a positive number or None, got {opt}")
        out[k] = defaults.get(k) if opt is None else opt
    electric = problem.get("electric")
    if electric is not None:
        try:
            out["ev"] = _ev_scalars(electric)
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"problem['electric'] must be an EV model dict (mass, drive): {e!r}") from None
    else:
        out["ev"] = None
    out["terminal_cost"] = _validate_terminal_cost(problem.get("terminal_cost"))
    checks = [
        (out["dt"] > 0, "dt must be positive"),
        (out["v0"] >= 0, "v0 must be >= 0"),
        (out["time_headway"] >= 0, "time_headway must be >= 0"),
        (out["d_min"] < out["d_max"], f"d_min must be below d_max ({out['d_min']} >= {out['d_max']})"),
        (out["a_min"] < out["a_max"], f"a_min must be below a_max ({out['a_min']} >= {out['a_max']})"),
        (out["v_max"] > 0, "v_max must be positive"),
        (out["u_max"] > 0, "u_max must be positive"),
        (out["b_max"] >= 0, "b_max must be >= 0"),
        (min(out["w1"], out["w2"], out["w3"]) >= 0, "weights w1, w2, w3 must be >= 0"),
        (out["idle_rate"] >= 0, "idle_rate must be >= 0"),
    ]
    for ok, msg in checks:
        if not ok:
            raise ValueError(f"invalid problem: {msg}")
    return out


def _finite_number(problem: Mapping[str, Any], k: str) -> float:
    """``problem[k]`` as a float; ``ValueError`` naming ``k`` unless it is a finite number."""
    try:
        x = float(problem[k])
    except (TypeError, ValueError):
        raise ValueError(f"problem['{k}'] must be a number, got {problem[k]!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"problem['{k}'] must be finite, got {x}")
    return x


def tracking_weights(p: Mapping[str, Any]) -> np.ndarray:
    """The speed-tracking weight of each stage of a validated problem dict: w1 exp(-i dt /
    tracking_fade), or w1 on every stage without a fade (eco-core's ``tracking_weight``)."""
    return p["w1"] * np.exp(-np.arange(len(p["leader_v"])) * p["dt"] * _fade_rate(p))


def _fade_rate(p: Mapping[str, Any]) -> float:
    """1 / tracking_fade of a validated problem dict, 0 without a fade."""
    return 0.0 if p["tracking_fade"] is None else 1.0 / p["tracking_fade"]


#: The terminal costs (eco-core's ``TerminalCost``) and the parameter each kind carries.
_TERMINAL_COST_PARAMETER = {"energy-credit": "scale", "end-speed": "weight"}


def _validate_terminal_cost(cost: Any) -> Optional[dict]:
    """The problem's terminal cost in its serde form (``{"kind": ..., parameter}``), or None."""
    if cost is None:
        return None
    kind = cost.get("kind") if isinstance(cost, Mapping) else None
    if kind not in _TERMINAL_COST_PARAMETER:
        raise ValueError(f"problem['terminal_cost'] must be None or a dict with kind one of "
                         f"{', '.join(_TERMINAL_COST_PARAMETER)}, got {cost!r}")
    key = _TERMINAL_COST_PARAMETER[kind]
    try:
        x = float(cost[key])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"problem['terminal_cost'] of kind {kind} needs a number '{key}', got {cost!r}") from None
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"problem['terminal_cost']['{key}'] must be finite and >= 0, got {x}")
    return {"kind": kind, key: x}


def _terminal_weights(p: Mapping[str, Any]) -> tuple[float, float]:
    """(credit scale, end-speed weight) of the problem's terminal cost, 0 where off."""
    c = p["terminal_cost"]
    if c is None:
        return 0.0, 0.0
    return (c["scale"], 0.0) if c["kind"] == "energy-credit" else (0.0, c["weight"])


def _terminal_cost(P: Mapping[str, Any], s_rel: Any, v_end: Any, vl_last: Any, sin_grade_last: Any) -> Any:
    """T(S_N, V_N) (module docs) from the scalars of ``_P_SCALARS``; ``s_rel`` = S_N - s0.
    Floats or CasADi expressions alike."""
    k = P["credit_scale"] * P["w3"] / P["dt"] * _traction_work_value(P)
    return (-k * (0.5 * v_end * v_end + P["k3"] * sin_grade_last * s_rel)
            + P["end_speed_weight"] * (v_end - vl_last) ** 2)


def _traction_work_value(P: Mapping[str, Any]) -> Any:
    """What a unit of specific wheel work (J/kg) is worth in the energy term (eco-core's
    ``VehicleModel::traction_work_value``): c1 (ml per J/kg), or an EV's mass / 1000 (kJ per
    J/kg). One of the two is 0: an EV has no fuel polynomial, a combustion vehicle no ev_mass."""
    return P["c1"] + 1e-3 * P["ev_mass"]


def _terminal_scalars(p: Mapping[str, Any]) -> dict:
    """The scalars ``_terminal_cost`` reads, from a validated problem dict."""
    credit, weight = _terminal_weights(p)
    return {"credit_scale": credit, "end_speed_weight": weight, "w3": p["w3"], "dt": p["dt"],
            "c1": p["fuel_c"][1], "ev_mass": p["ev"]["ev_mass"] if p["ev"] else 0.0, "k3": p["k3"]}


def _end_state(p: Mapping[str, Any], s: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[float, float]:
    """(S_N - s0, V_N) after the last stage of a trajectory."""
    dt = p["dt"]
    return (float(s[-1] + v[-1] * dt + 0.5 * a[-1] * dt * dt - p["s0"]), float(v[-1] + a[-1] * dt))


def _terminal_value(p: Mapping[str, Any], s: np.ndarray, v: np.ndarray, a: np.ndarray) -> float:
    """The terminal cost of a trajectory (0 without one)."""
    if p["terminal_cost"] is None:
        return 0.0
    s_rel, v_end = _end_state(p, s, v, a)
    return float(_terminal_cost(_terminal_scalars(p), s_rel, v_end, p["leader_v"][-1], math.sin(p["grade"][-1])))


def default_penalties() -> tuple[float, float]:
    """eco-core's default gap penalties per metre (below d_min, above d_max): the ones every
    problem of a Rust closed loop carries unless its settings change them."""
    from ecotraj import _core

    s = _core.preset_settings("sqp")
    return float(s["penalty_below"]), float(s["penalty_above"])


def resistance(k: Mapping[str, Any], v: Any, grade: Any, cos: Callable = np.cos, sin: Callable = np.sin) -> Any:
    """The resistance R(v, grade) = k1 v^2 + k2 cos(grade) + k3 sin(grade) (m/s^2), as eco-core's
    ``VehicleModel::resistance``; ``k`` holds ``k1``, ``k2``, ``k3`` (numbers or CasADi
    symbols), ``cos`` and ``sin`` are numpy's or CasADi's."""
    return k["k1"] * v * v + k["k2"] * cos(grade) + k["k3"] * sin(grade)


def fatrop_available() -> bool:
    """Whether the installed CasADi ships the fatrop NLP solver."""
    try:
        import casadi as ca
    except ImportError:  # pragma: no cover - casadi is a dependency
        return False
    return bool(ca.has_nlpsol("fatrop"))


# ---------------------------------------------------------------------------------------------
# Pure-numpy evaluation of a trajectory
# ---------------------------------------------------------------------------------------------


def _ev_scalars(electric: Mapping[str, Any]) -> dict:
    """The EV parameters of the energy expression from eco-core's ``EvModel`` dict: mass M,
    motor speed per vehicle speed g = G / r_w, torque per specific force h = M r_w / G, the loss
    coefficients, auxiliaries, c = R_i / V_n^2, the full regen specific force, the fade's speeds
    and P_r / M."""
    m = float(electric["mass"])
    d = electric["drive"]
    loss = d["loss"]
    if loss is None:
        raise ValueError("the drive has no loss model")
    g = d["gear_ratio"] / d["wheel_radius_m"]
    h = m * d["wheel_radius_m"] / d["gear_ratio"]
    bat = d["battery"]
    out = {
        "ev_mass": m, "ev_g": g, "ev_h": h,
        "ev_l1": loss["k1"], "ev_l2": loss["k2"], "ev_l3": loss["k3"], "ev_l4": loss["k4"], "ev_l5": loss["k5"],
        "ev_aux": d["aux_power_w"], "ev_c": bat["internal_resistance_ohm"] / bat["voltage_v"] ** 2,
        "ev_regen_u": d["regen_torque_nm"] / h, "ev_fade_lo": d["regen_cutout_m_s"], "ev_fade_hi": d["regen_full_m_s"],
        "ev_regen_p": d["regen_power_w"] / m,
    }
    return {k: float(x) for k, x in out.items()}


def _battery_kw(e: Mapping[str, Any], v, u):
    """The battery power P_b(V, U) in kW (eco-core's ``EvModel::battery_power``), for numpy
    arrays or CasADi expressions alike."""
    w = e["ev_g"] * v
    t = e["ev_h"] * u
    pe = e["ev_mass"] * v * u + w * (e["ev_l1"] + e["ev_l2"] * w) + t * t * (e["ev_l3"] + w * (e["ev_l4"] + e["ev_l5"] * w)) + e["ev_aux"]
    return (pe + e["ev_c"] * pe * pe) * 1e-3


def _regen_fade(e: Mapping[str, Any], v, where):
    """The C1 fade of the regen torque: 0 below ev_fade_lo, 1 above ev_fade_hi, smoothstep
    between; ``where`` is numpy's ``where`` or CasADi's ``if_else``."""
    lo, hi = e["ev_fade_lo"], e["ev_fade_hi"]
    x = (v - lo) / (hi - lo)
    ramp = x * x * (3 - 2 * x)
    return where(v <= lo, 0.0, where(v >= hi, 1.0, ramp))


def _regen_fade_dv(e: Mapping[str, float], v: np.ndarray) -> np.ndarray:
    """d fade / dV (numpy)."""
    lo, hi = e["ev_fade_lo"], e["ev_fade_hi"]
    x = (v - lo) / (hi - lo)
    return np.where((v <= lo) | (v >= hi), 0.0, 6 * x * (1 - x) / (hi - lo))


def _fuel(p: Mapping[str, Any], v: np.ndarray, u: np.ndarray):
    if p.get("ev") is not None:
        e, h = p["ev"], 1e-6
        # Central differences of the polynomial P_b (exact to rounding at this step).
        f = _battery_kw(e, v, u)
        fv = (_battery_kw(e, v + h, u) - _battery_kw(e, v - h, u)) / (2 * h)
        fu = (_battery_kw(e, v, u + h) - _battery_kw(e, v, u - h)) / (2 * h)
        return f, fv, fu
    o0, o1, o2, o3, o4 = p["fuel_o"]
    c0, c1, c2 = p["fuel_c"]
    f = o0 + v * (o1 + v * (o2 + v * (o3 + v * o4))) + (c0 + v * (c1 + c2 * v)) * u
    fv = o1 + v * (2 * o2 + v * (3 * o3 + 4 * o4 * v)) + (c1 + 2 * c2 * v) * u
    fu = c0 + v * (c1 + c2 * v)
    return f, fv, fu


def evaluate_trajectory(
    problem: Mapping[str, Any],
    traj: Mapping[str, Any],
    *,
    active_tol: float = 1e-5,
) -> dict:
    """Measures a trajectory (dict of arrays ``s, v, a, u, b``) against a problem dict.

    Returns a dict of floats:

    - ``objective``: the horizon objective of DESIGN.md (no penalty), as the Rust planners
      report it; ``penalty``: the L1 gap penalty of the implied slacks (the problem's
      penalties); ``total`` their sum.
    - ``initial_violation``: |S_0 - s0| + |V_0 - v0|; ``dynamics_violation``: worst residual of
      the kinematics and of A = U - B - R; ``bound_violation``: worst bound excess.
    - ``gap_violation`` / ``gap_excess``: worst metres below d_min / above d_max (stages >= 1).
    - ``stationarity``: inf-norm of the gradient of the (penalised) Lagrangian with least-squares
      multipliers of the equalities and the active inequalities (those within ``active_tol``),
      relative to max(1, inf-norm of the objective gradient without the slack penalties);
      ``sign_violation``: the worst
      multiplier of an active inequality with the wrong sign, on the same scale. A KKT point
      has both near zero (up to the solver's tolerance).
    """
    p = validate_problem(problem)
    n = p["stages"]
    x = {}
    for k in ("s", "v", "a", "u", "b"):
        arr = np.asarray(traj[k], dtype=float).reshape(-1)
        if arr.shape != (n,):
            raise ValueError(f"trajectory['{k}'] must have length {n}, got {arr.size}")
        x[k] = arr
    s, v, a, u, b = x["s"], x["v"], x["a"], x["u"], x["b"]
    dt, th = p["dt"], p["time_headway"]
    w1, w2, w3 = tracking_weights(p), p["w2"], p["w3"]
    vl, sl_ = p["leader_v"], p["leader_s"]
    f, fv, fu = _fuel(p, v, u)
    objective = float(np.sum(w1 * (v - vl) ** 2 + w2 * a * a + w2 * b * b + w3 * f)) + _terminal_value(p, s, v, a)
    term = sl_ - (s + th * v)
    below = np.maximum(p["d_min"] - term, 0.0)
    above = np.maximum(term - p["d_max"], 0.0)
    below[0] = above[0] = 0.0
    penalty_below, penalty_above = p["penalty_below"], p["penalty_above"]
    penalty = float(penalty_below * below.sum() + penalty_above * above.sum())

    res_s = s[1:] - (s[:-1] + v[:-1] * dt + 0.5 * a[:-1] * dt * dt)
    res_v = v[1:] - (v[:-1] + a[:-1] * dt)
    res_d = a - (u - b - resistance(p, v, p["grade"]))
    dyn = float(max(np.max(np.abs(res_s)), np.max(np.abs(res_v)), np.max(np.abs(res_d))))
    ev = p["ev"]
    if ev is not None:
        # The regen rows: U + r_T fade(V) >= 0 and V U + P_r / M >= 0.
        fade, dfade = _regen_fade(ev, v, np.where), _regen_fade_dv(ev, v)
        regen_torque = u + ev["ev_regen_u"] * fade
        regen_power = v * u + ev["ev_regen_p"]
        # How far U lies below the regen limit (the power row's in m/s^2 at V).
        below_floor = np.maximum(-regen_torque, -np.minimum(regen_power, 0.0) / np.maximum(v, 1e-12))
    else:
        below_floor = -u
    bnd = float(
        max(
            np.max(np.maximum(-v[1:], 0.0)), np.max(np.maximum(v[1:] - p["v_max"], 0.0)),
            np.max(np.maximum(p["a_min"] - a, 0.0)), np.max(np.maximum(a - p["a_max"], 0.0)),
            np.max(np.maximum(below_floor, 0.0)), np.max(np.maximum(u - p["u_max"], 0.0)),
            np.max(np.maximum(-b, 0.0)), np.max(np.maximum(b - p["b_max"], 0.0)),
        )
    )

    # KKT check on the NLP without S_0, V_0: per stage i the variables (S, V, A, U, B), with
    # S_0, V_0 dropped, plus the implied slacks (sl, su) for i >= 1.
    nz = 5 * n - 2 + 2 * (n - 1)

    def col(i: int, k: int) -> int:  # k: 0 S, 1 V, 2 A, 3 U, 4 B, 5 sl, 6 su
        if i == 0:
            return k - 2
        return 3 + 7 * (i - 1) + k

    grad = np.zeros(nz)
    rows: list[np.ndarray] = []  # equality rows (free multipliers)
    ineq: list[tuple[np.ndarray, float]] = []  # (row gradient, sign): sign * y >= 0 required
    gk = np.asarray(p["grade"], dtype=float)
    for i in range(n):
        if i > 0:
            grad[col(i, 1)] += 2 * w1[i] * (v[i] - vl[i]) + w3 * fv[i]
        grad[col(i, 2)] += 2 * w2 * a[i]
        grad[col(i, 3)] += w3 * fu[i]
        grad[col(i, 4)] += 2 * w2 * b[i]
        # A - U + B + R(V) = 0
        r = np.zeros(nz)
        r[col(i, 2)] = 1.0
        r[col(i, 3)] = -1.0
        r[col(i, 4)] = 1.0
        if i > 0:
            r[col(i, 1)] = 2 * p["k1"] * v[i]
        rows.append(r)
        if i < n - 1:
            rs = np.zeros(nz)
            rv = np.zeros(nz)
            rs[col(i + 1, 0)] = 1.0
            rv[col(i + 1, 1)] = 1.0
            if i > 0:
                rs[col(i, 0)] = -1.0
                rs[col(i, 1)] = -dt
                rv[col(i, 1)] = -1.0
            rs[col(i, 2)] = -0.5 * dt * dt
            rv[col(i, 2)] = -dt
            rows.append(rs)
            rows.append(rv)
    # Bounds: lower bound active -> multiplier on +e_j must be >= 0 (grad = sum y_j e_j ...).
    # Convention: grad f + J_eq^T lam - sum_{active lower} z e_j + sum_{active upper} z e_j = 0,
    # z >= 0. We collect columns c with sign: lower -> -1, upper -> +1.
    def bound(j: int, val: float, lo: float, hi: float) -> None:
        e = np.zeros(nz)
        e[j] = 1.0
        if val - lo <= active_tol:
            ineq.append((e, -1.0))
        elif hi - val <= active_tol:
            ineq.append((e, 1.0))

    for i in range(n):
        if i > 0:
            bound(col(i, 1), v[i], 0.0, p["v_max"])
        bound(col(i, 2), a[i], p["a_min"], p["a_max"])
        if ev is None:
            bound(col(i, 3), u[i], 0.0, p["u_max"])
        else:
            bound(col(i, 3), u[i], -math.inf, p["u_max"])
            for value, dv, du in ((regen_torque[i], ev["ev_regen_u"] * dfade[i], 1.0), (regen_power[i], u[i], v[i])):
                if value <= active_tol:
                    e = np.zeros(nz)
                    e[col(i, 3)] = du
                    if i > 0:
                        e[col(i, 1)] = dv
                    ineq.append((e, -1.0))
        bound(col(i, 4), b[i], 0.0, p["b_max"])
        if i > 0:
            grad[col(i, 5)] += penalty_below
            grad[col(i, 6)] += penalty_above
            bound(col(i, 5), below[i], 0.0, math.inf)
            bound(col(i, 6), above[i], 0.0, math.inf)
            # gap row: SL - S - th V + sl - su in [d_min, d_max]
            e = np.zeros(nz)
            e[col(i, 0)] = -1.0
            e[col(i, 1)] = -th
            e[col(i, 5)] = 1.0
            e[col(i, 6)] = -1.0
            g_row = term[i] + below[i] - above[i]
            if g_row - p["d_min"] <= active_tol:
                ineq.append((e, -1.0))
            elif p["d_max"] - g_row <= active_tol:
                ineq.append((e, 1.0))
    if p["terminal_cost"] is not None:
        # T(S_N, V_N) through S_N = S + V dt + A dt^2/2, V_N = V + A dt of the last stage:
        # dT/dS_N = -k k3 sin G and dT/dV_N = -k V_N + 2 weight (V_N - VL) (module docs).
        sc = _terminal_scalars(p)
        _, v_end = _end_state(p, s, v, a)
        k = sc["credit_scale"] * w3 / dt * _traction_work_value(sc)
        d_s = -k * p["k3"] * math.sin(gk[-1])
        d_v = -k * v_end + 2 * sc["end_speed_weight"] * (v_end - vl[-1])
        last = n - 1
        grad[col(last, 0)] += d_s
        grad[col(last, 1)] += d_s * dt + d_v
        grad[col(last, 2)] += d_s * 0.5 * dt * dt + d_v * dt
    mat_cols = rows + [e * sgn for e, sgn in ineq]
    jt = np.stack(mat_cols, axis=1)  # nz x m
    y, *_ = np.linalg.lstsq(jt, -grad, rcond=None)
    resid = grad + jt @ y
    # Scale by the smooth part of the gradient (the slack penalties would swamp it).
    smooth = np.ones(nz, dtype=bool)
    for i in range(1, n):
        smooth[col(i, 5)] = smooth[col(i, 6)] = False
    scale = max(1.0, float(np.max(np.abs(grad[smooth]))))
    z = y[len(rows):]  # multipliers of the active inequalities, required >= 0
    sign_violation = float(np.max(np.maximum(-z, 0.0))) / scale if z.size else 0.0
    return {
        "objective": objective,
        "penalty": penalty,
        "total": objective + penalty,
        "initial_violation": float(abs(s[0] - p["s0"]) + abs(v[0] - p["v0"])),
        "dynamics_violation": dyn,
        "bound_violation": bnd,
        "gap_violation": float(below.max()),
        "gap_excess": float(above.max()),
        "stationarity": float(np.max(np.abs(resid))) / scale,
        "sign_violation": sign_violation,
    }


# ---------------------------------------------------------------------------------------------
# The CasADi NLP
# ---------------------------------------------------------------------------------------------


class _Layout:
    """Column of each stage variable and row of each constraint, for N stages (with the jerk
    rows, one a stage after its gap row, and the terminal row last, where the problem has them)."""

    def __init__(self, n: int, jerk: bool = False, terminal: bool = False, electric: bool = False) -> None:
        self.n = n
        self.jerk = jerk
        self.terminal = terminal
        self.electric = electric

    def off(self, i: int) -> int:
        return 0 if i == 0 else 5 + 7 * (i - 1)

    @property
    def nx(self) -> int:
        return 5 + 7 * (self.n - 1)

    @property
    def ng(self) -> int:
        return 4 * self.n - 3 + (self.n - 1) * self.jerk + self.terminal + 2 * self.n * self.electric

    def index_arrays(self) -> dict[str, np.ndarray]:
        offs = np.array([self.off(i) for i in range(self.n)])
        later = offs[1:]
        rows_gap = []
        rows_dyn = []
        rows_jerk = []
        r = 0
        for i in range(self.n):
            if i < self.n - 1:
                r += 2  # kinematic rows
            rows_dyn.append(r)
            r += 1
            if i > 0:
                rows_gap.append(r)
                r += 1
                if self.jerk:
                    rows_jerk.append(r)
                    r += 1
        rows_term = [r] if self.terminal else []
        r += self.terminal
        rows_regen = list(range(r, r + 2 * self.n)) if self.electric else []
        r += len(rows_regen)
        assert r == self.ng
        return {
            "S": offs, "V": offs + 1, "A": offs + 2, "U": offs + 3, "B": offs + 4,
            "SL": later + 5, "SU": later + 6,
            "row_dyn": np.array(rows_dyn), "row_gap": np.array(rows_gap),
            "row_jerk": np.array(rows_jerk, dtype=int), "row_term": np.array(rows_term, dtype=int),
            "row_regen": np.array(rows_regen, dtype=int),
        }


def _stopping_distance(ca, v, a, decel, jerk):
    """D(V, A) of eco-core's ``safety`` module in CasADi: the stop braking to -decel at the
    jerk limit (None: at once), piecewise as there (the ramp's root regularised by 1e-12 so that
    its derivatives stay finite at V = A = 0)."""
    b = decel
    if jerk is None:
        return v * v / (2 * b)
    j = jerk
    t1 = (a + b) / j
    v1 = v + (a * a - b * b) / (2 * j)
    through = v * t1 + a * t1 ** 2 / 2 - j * t1 ** 3 / 6 + v1 * v1 / (2 * b)
    w = ca.sqrt(ca.fmax(a * a + 2 * j * v, 0) + 1e-12)
    t = ca.fmax((a + w) / j, 0)
    within = v * t + a * t ** 2 / 2 - j * t ** 3 / 6
    return ca.if_else(v1 >= 0, through, within)


def _build_nlp(n: int, jerk: bool = False, terminal: bool = False, electric: bool = False):
    """The symbolic NLP for N stages (with jerk rows, with the terminal row, for a
    battery-electric vehicle): (dict for nlpsol, layout, KKT function)."""
    import casadi as ca

    lay = _Layout(n, jerk, terminal, electric)
    x = ca.SX.sym("x", lay.nx)
    p = ca.SX.sym("p", _NPS + 3 * n)
    P = {k: p[j] for j, k in enumerate(_P_SCALARS)}
    sl_rel = p[_NPS:_NPS + n]
    vl = p[_NPS + n:_NPS + 2 * n]
    gr = p[_NPS + 2 * n:_NPS + 3 * n]
    dt, th = P["dt"], P["time_headway"]

    obj: Any = 0  # a CasADi expression from the first stage on
    g = []
    for i in range(n):
        o = lay.off(i)
        S, V, A, U, B = x[o], x[o + 1], x[o + 2], x[o + 3], x[o + 4]
        if electric:
            fuel = _battery_kw(P, V, U)
        else:
            fuel = (
                P["o0"] + V * (P["o1"] + V * (P["o2"] + V * (P["o3"] + V * P["o4"])))
                + (P["c0"] + V * (P["c1"] + P["c2"] * V)) * U
            )
        obj += P["w1"] * ca.exp(-i * dt * P["fade_rate"]) * (V - vl[i]) ** 2 + P["w2"] * (A * A + B * B) + P["w3"] * fuel
        if i < n - 1:
            o1 = lay.off(i + 1)
            g.append(x[o1] - (S + V * dt + 0.5 * dt * dt * A))
            g.append(x[o1 + 1] - (V + A * dt))
        g.append(A - U + B + resistance(P, V, gr[i], ca.cos, ca.sin))
        if i > 0:
            SLs, SUs = x[o + 5], x[o + 6]
            obj += P["penalty_below"] / _SL_SCALE * SLs + P["penalty_above"] / _SU_SCALE * SUs
            g.append(sl_rel[i] - (S + th * V) + SLs / _SL_SCALE - SUs / _SU_SCALE)
            if jerk:
                g.append(A - x[lay.off(i - 1) + 2])
    o = lay.off(n - 1)
    s_end = x[o] + x[o + 1] * dt + 0.5 * dt * dt * x[o + 2]
    v_end = x[o + 1] + x[o + 2] * dt
    obj += _terminal_cost(P, s_end, v_end, vl[n - 1], ca.sin(gr[n - 1]))
    if terminal:
        stop = _stopping_distance(ca, x[o + 1], x[o + 2], P["stop_decel"], P["stop_jerk"] if jerk else None)
        g.append(x[o] + stop - x[o + 5] / _SL_SCALE)
    if electric:
        for i in range(n):
            V, U = x[lay.off(i) + 1], x[lay.off(i) + 3]
            g.append(U + P["ev_regen_u"] * _regen_fade(P, V, ca.if_else))
            g.append(V * U + P["ev_regen_p"])
    gv = ca.vertcat(*g)
    nlp = {"x": x, "p": p, "f": obj, "g": gv}
    # Stationarity of the Lagrangian in CasADi's sign convention (grad f + J^T lam_g + lam_x).
    lam_g = ca.SX.sym("lam_g", lay.ng)
    lam_x = ca.SX.sym("lam_x", lay.nx)
    grad_l = ca.gradient(obj + ca.dot(lam_g, gv), x) + lam_x
    kkt = ca.Function("kkt", [x, p, lam_g, lam_x], [grad_l, gv])
    return nlp, lay, kkt


def _ipopt_options(config: str, tol: float, max_iter: int, linear_solver: str, print_level: int,
                   extra: Mapping[str, Any], linear_inequalities: bool = True) -> dict:
    ip: dict[str, Any] = {
        "tol": tol,
        "max_iter": max_iter,
        "linear_solver": linear_solver,
        "print_level": print_level,
        "sb": "yes",
    }
    if config == "tuned":
        ip.update(
            {
                # Restart from the shifted previous primal-dual point with a small barrier.
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_slack_bound_push": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
                "mu_init": 1e-4,
                # Where the inequality rows are linear (the gap band alone), their Jacobian is
                # evaluated once. The terminal row and an EV's regen rows are not: with a
                # constant Jacobian IPOPT stops at a point whose multipliers fit the first
                # iterate's linearisation, not the solution's.
                "jac_d_constant": "yes" if linear_inequalities else "no",
                "hessian_approximation": "exact",
                "mu_strategy": "monotone",
                # Hard bounds mean hard: IPOPT's default relaxes each bound by 1e-8 relative
                # (1.1e-6 m on d_max = 110 m); without it the plan keeps the band exactly.
                "bound_relax_factor": 0.0,
            }
        )
    ip.update(extra)
    return {"ipopt": ip, "print_time": False, "error_on_fail": False}


def _fatrop_options(lay: _Layout, tol: float, max_iter: int, print_level: int,
                    extra: Mapping[str, Any]) -> dict:
    n = lay.n
    fo: dict[str, Any] = {"tol": tol, "max_iter": max_iter, "print_level": print_level}
    fo.update(extra)
    return {
        "structure_detection": "manual",
        "N": n - 1,
        "nx": [2] * n,
        "nu": [3] + [5] * (n - 1),
        "ng": [1] + [2] * (n - 1),
        "fatrop": fo,
        "print_time": False,
        "error_on_fail": False,
    }


class _Built:
    """The solvers of one horizon length and what goes with them."""

    def __init__(self, cold: Any, warm: Any, lay: _Layout, idx: dict, kkt: Any) -> None:
        self.cold, self.warm, self.lay, self.idx, self.kkt = cold, warm, lay, idx, kkt


class NlpPlanner:
    """The CasADi NLP reference planner (IPOPT, or fatrop).

    Parameters
    ----------
    config:
        ``"paper"`` (IPOPT's defaults as the paper used it, tol 1e-8, primal warm start),
        ``"tuned"`` (primal-dual warm start, small initial barrier, constant inequality
        Jacobian, no bound relaxation; the same tolerances) or ``"fatrop"`` (``solver="fatrop"`` with tol 1e-8).
    solver:
        ``"ipopt"`` or ``"fatrop"``; defaults from ``config``.
    tol, max_iter, linear_solver, print_level:
        The solver's tolerance (default 1e-8), iteration limit (default 3000 for IPOPT, as its
        own default, 1000 for fatrop), IPOPT's linear solver (default ``"mumps"``, the one the
        CasADi wheel ships) and print level (default 0: silent).
    warm_start:
        Start each solve from the previous plan shifted one stage (and, for ``tuned``, its
        multipliers). ``reset()`` forgets it.
    dual_warm_start:
        Pass the shifted multipliers too; default: True for ``tuned`` and ``fatrop``.
    solver_options:
        Extra options for the solver (IPOPT's or fatrop's own names), applied last.
    violation_tolerance:
        The slack above which a plan is ``infeasible_softened`` (1e-6 m). The gap penalties
        are the problem's (``penalty_below``, ``penalty_above``).
    name:
        Defaults to ``"nlp"`` for ``tuned``, ``"nlp-paper"``, ``"nlp-fatrop"``.
    """

    def __init__(
        self,
        config: str = "tuned",
        *,
        solver: str | None = None,
        tol: float = 1e-8,
        max_iter: int | None = None,
        linear_solver: str = "mumps",
        print_level: int = 0,
        warm_start: bool = True,
        dual_warm_start: bool | None = None,
        solver_options: Mapping[str, Any] | None = None,
        violation_tolerance: float = 1e-6,
        name: str | None = None,
    ) -> None:
        from ecotraj.extras import require

        require("nlp", "planner `nlp`")
        if config not in CONFIGS:
            raise ValueError(f"config must be one of {', '.join(CONFIGS)}, got {config!r}")
        if solver is None:
            solver = "fatrop" if config == "fatrop" else "ipopt"
        if solver not in ("ipopt", "fatrop"):
            raise ValueError(f"solver must be 'ipopt' or 'fatrop', got {solver!r}")
        if config == "fatrop" and solver != "fatrop":
            raise ValueError("config 'fatrop' needs solver 'fatrop'")
        if solver == "fatrop" and not fatrop_available():
            raise ValueError("this CasADi build has no fatrop solver")
        if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
            raise ValueError(f"tol must be a positive number, got {tol!r}")
        if max_iter is None:
            max_iter = 1000 if solver == "fatrop" else 3000
        if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
            raise ValueError(f"max_iter must be a positive int, got {max_iter!r}")
        if not isinstance(linear_solver, str) or not linear_solver:
            raise ValueError(f"linear_solver must be a solver name, got {linear_solver!r}")
        if isinstance(print_level, bool) or not isinstance(print_level, int) or not 0 <= print_level <= 12:
            raise ValueError(f"print_level must be an int in 0..12, got {print_level!r}")
        val = violation_tolerance
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ValueError(f"violation_tolerance must be a positive number, got {val!r}")
        self.config = config
        self.solver = solver
        self.tol = float(tol)
        self.max_iter = max_iter
        self.linear_solver = linear_solver
        self.print_level = print_level
        self.warm_start = bool(warm_start)
        self.dual_warm_start = (config != "paper") if dual_warm_start is None else bool(dual_warm_start)
        self.solver_options = dict(solver_options or {})
        self.violation_tolerance = float(violation_tolerance)
        if name is None:
            name = {"tuned": "nlp", "paper": "nlp-paper", "fatrop": "nlp-fatrop"}[config]
            if solver == "fatrop" and config != "fatrop":
                name = f"nlp-fatrop-{config}"
        self.name = name
        self._solvers: dict[tuple, _Built] = {}
        self._prev: dict | None = None
        #: Seconds spent inside the last solver call (excludes packing and unpacking).
        self.last_solve_seconds = math.nan
        #: The raw solver statistics of the last solve.
        self.last_stats: dict = {}

    def __repr__(self) -> str:
        return f"NlpPlanner(config={self.config!r}, solver={self.solver!r}, tol={self.tol:g})"

    # -- protocol ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the warm start (a new closed-loop run begins)."""
        self._prev = None

    def build(self, stages: int, jerk: bool = False, terminal: bool = False, electric: bool = False):
        """Builds (once) and returns the solvers for ``stages`` stages.

        ``tuned`` keeps two IPOPT instances on the same NLP: one with the warm-start options
        (used when a shifted previous solution with multipliers is at hand) and one with the
        defaults (first step after ``reset()``, and a retry if a warm solve does not converge:
        a small initial barrier is a poor start far from the solution).
        """
        key = (stages, jerk, terminal, electric)
        if key not in self._solvers:
            import casadi as ca

            if self.solver == "fatrop" and (jerk or terminal or electric):
                raise ValueError("fatrop solves the paper's problem only (no jerk rows, no terminal condition, no EV)")
            nlp, lay, kkt = _build_nlp(stages, jerk, terminal, electric)
            warm = None
            if self.solver == "fatrop":
                opts = _fatrop_options(lay, self.tol, self.max_iter, self.print_level, self.solver_options)
                cold = ca.nlpsol(f"ecotraj_nlp_{stages}", "fatrop", nlp, opts)
            else:
                base = _ipopt_options("paper", self.tol, self.max_iter, self.linear_solver,
                                      self.print_level, self.solver_options)
                if self.config == "tuned" and "bound_relax_factor" not in self.solver_options:
                    base["ipopt"]["bound_relax_factor"] = 0.0  # as the warm instance
                cold = ca.nlpsol(f"ecotraj_nlp_{stages}", "ipopt", nlp, base)
                if self.config == "tuned":
                    opts = _ipopt_options("tuned", self.tol, self.max_iter, self.linear_solver,
                                          self.print_level, self.solver_options,
                                          linear_inequalities=not (terminal or electric))
                    warm = ca.nlpsol(f"ecotraj_nlp_{stages}_warm", "ipopt", nlp, opts)
            self._solvers[key] = _Built(cold, warm, lay, lay.index_arrays(), kkt)
        return self._solvers[key]

    def plan(self, problem: Mapping[str, Any]) -> dict:
        """Solves one horizon problem (a dict as described in the module doc).

        Returns arrays ``s, v, a, u, b`` (length N, s[0] = s0, v[0] = v0), ``status`` (one of
        ``converged``, ``max_iterations``, ``infeasible_softened``, ``failed``), ``iterations``,
        ``kkt_residual`` (max of the unscaled Lagrangian-gradient and constraint-violation
        inf-norms at the returned primal-dual point, the same measure for IPOPT and fatrop;
        about 1e-8 at a converged plan because IPOPT relaxes bounds by 1e-8), ``objective`` (the horizon
        objective without penalty, as the Rust planners report it), ``penalty`` (the gap
        penalty), ``gap_violation`` / ``gap_excess`` (m), ``solver_status`` (the solver's own
        word) and ``solve_seconds``. Raises ``ValueError`` only for a malformed problem.
        """
        p = validate_problem(problem)
        n = p["stages"]
        built = self.build(n, p["jerk_max"] is not None, p["leader_decel"] is not None, p["ev"] is not None)
        lay, idx = built.lay, built.idx
        s0 = p["s0"]
        par = self._parameters(p)
        lbx, ubx, lbg, ubg = self._bounds(p, lay, idx)
        guess = self._guess(p, lay, idx)
        args = {"x0": guess["x"], "p": par, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        attempts = []
        if "lam_x" in guess and self.dual_warm_start:
            warm_args = dict(args, lam_x0=guess["lam_x"], lam_g0=guess["lam_g"])
            attempts.append((built.warm or built.cold, warm_args))
            if built.warm is not None:
                attempts.append((built.cold, args))
        else:
            attempts.append((built.cold, args))

        t0 = time.perf_counter()
        iterations = 0
        for fn, fn_args in attempts:
            status, solver_status, stats, xs, lam_x, lam_g = self._solve_once(fn, fn_args)
            iterations += int(stats.get("iter_count", 0) or 0)
            if status == "converged":
                break
        self.last_solve_seconds = time.perf_counter() - t0
        self.last_stats = stats
        kkt = math.nan
        if status != "failed":
            kkt = self._kkt_residual(built.kkt, xs, par, lam_g, lam_x, lbx, ubx, lbg, ubg)
        else:
            xs = guess["x"]
        traj = {
            "s": xs[idx["S"]] + s0,
            "v": xs[idx["V"]].copy(),
            "a": xs[idx["A"]].copy(),
            "u": xs[idx["U"]].copy(),
            "b": xs[idx["B"]].copy(),
        }
        traj["s"][0] = s0
        traj["v"][0] = p["v0"]
        measures = self._measure(p, traj)
        # Softened means a slack is in use. Judge by the slacks, not by the gap term: IPOPT
        # relaxes every bound by bound_relax_factor (1e-8 relative, so 1.1e-6 m on d_max =
        # 110 m) and a hard plan may sit that far outside the band with zero slack.
        if status == "converged" and xs is not None:
            slack = max(float(np.max(xs[idx["SL"]], initial=0.0)) / _SL_SCALE,
                        float(np.max(xs[idx["SU"]], initial=0.0)) / _SU_SCALE)
            if slack > self.violation_tolerance:
                status = "infeasible_softened"
        if status != "failed":
            self._prev = {"lay": (lay.n, lay.jerk, lay.terminal, lay.electric), "x": xs.copy(), "s": traj["s"].copy(), "lam_x": lam_x.copy(),
                          "lam_g": lam_g.copy()}
        return {
            **traj,
            "status": status,
            "iterations": iterations,
            "kkt_residual": kkt,
            "objective": measures["objective"],
            "penalty": measures["penalty"],
            "gap_violation": measures["gap_violation"],
            "gap_excess": measures["gap_excess"],
            "terminal_violation": measures["terminal_violation"],
            "solver_status": solver_status,
            "solve_seconds": self.last_solve_seconds,
        }

    # -- internals -----------------------------------------------------------------------------

    def _solve_once(self, fn, args):
        """One solver call: (status, solver's word, stats, x, lam_x, lam_g); never raises."""
        try:
            sol = fn(**args)
            stats = fn.stats()
            xs = np.asarray(sol["x"], dtype=float).reshape(-1)
            lam_x = np.asarray(sol["lam_x"], dtype=float).reshape(-1)
            lam_g = np.asarray(sol["lam_g"], dtype=float).reshape(-1)
        except Exception as exc:  # a solver failure is an outcome, never an exception
            return "failed", f"exception: {exc}", {}, None, None, None
        solver_status = str(stats.get("return_status", "unknown"))
        status = self._status(stats, solver_status)
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(lam_x)) and np.all(np.isfinite(lam_g))):
            status = "failed"
        return status, solver_status, stats, xs, lam_x, lam_g

    def _parameters(self, p: dict) -> np.ndarray:
        o, c = p["fuel_o"], p["fuel_c"]
        vals = {
            "dt": p["dt"], "time_headway": p["time_headway"], "w1": p["w1"], "w2": p["w2"], "w3": p["w3"],
            "k1": p["k1"], "k2": p["k2"], "k3": p["k3"],
            "o0": o[0], "o1": o[1], "o2": o[2], "o3": o[3], "o4": o[4], "c0": c[0], "c1": c[1], "c2": c[2],
            "penalty_below": p["penalty_below"], "penalty_above": p["penalty_above"],
            "stop_decel": -p["a_min"], "stop_jerk": p["jerk_max"] or 0.0,
            "fade_rate": _fade_rate(p),
            "terminal_bound": _terminal_bound(p) - p["s0"] if p["leader_decel"] is not None else 0.0,
            **(p["ev"] or dict.fromkeys(_EV_SCALARS, 0.0)),
            **_terminal_scalars(p),
        }
        if p["ev"] is None:
            vals["ev_fade_hi"] = 1.0  # keeps the (unused) fade's division defined
        head = np.array([vals[k] for k in _P_SCALARS])
        return np.concatenate([head, p["leader_s"] - p["s0"], p["leader_v"], p["grade"]])

    def _bounds(self, p: dict, lay: _Layout, idx: dict):
        inf = math.inf
        lbx = np.zeros(lay.nx)
        ubx = np.full(lay.nx, inf)
        lbx[idx["V"]], ubx[idx["V"]] = 0.0, p["v_max"]
        lbx[idx["A"]], ubx[idx["A"]] = _accel_bounds(p, lay.n)
        if p["jerk_max"] is not None:
            step = p["jerk_max"] * p["dt"]
            lbx[idx["A"][0]] = max(lbx[idx["A"][0]], p["a_prev"] - step)
            ubx[idx["A"][0]] = min(ubx[idx["A"][0]], p["a_prev"] + step)
        # An EV's U is bounded below by the regen rows.
        lbx[idx["U"]], ubx[idx["U"]] = (-inf if lay.electric else 0.0), p["u_max"]
        lbx[idx["B"]], ubx[idx["B"]] = 0.0, p["b_max"]
        lbx[idx["S"]], ubx[idx["S"]] = -inf, inf
        # S_0 = 0 (relative), V_0 = v0 (even above v_max: the current state is given).
        lbx[0] = ubx[0] = 0.0
        lbx[1] = ubx[1] = p["v0"]
        lbg = np.zeros(lay.ng)
        ubg = np.zeros(lay.ng)
        lbg[idx["row_gap"]] = p["d_min"]
        ubg[idx["row_gap"]] = p["d_max"]
        if lay.jerk:
            step = p["jerk_max"] * p["dt"]
            lbg[idx["row_jerk"]], ubg[idx["row_jerk"]] = -step, step
        if lay.terminal:
            lbg[idx["row_term"]], ubg[idx["row_term"]] = -inf, _terminal_bound(p) - p["s0"]
        if lay.electric:
            lbg[idx["row_regen"]], ubg[idx["row_regen"]] = 0.0, inf
        return lbx, ubx, lbg, ubg

    def _cold_guess(self, p: dict, lay: _Layout, idx: dict) -> np.ndarray:
        n = lay.n
        x = np.zeros(lay.nx)
        v = np.full(n, p["v0"])
        s = p["v0"] * p["dt"] * np.arange(n)
        r = resistance(p, v, p["grade"])
        x[idx["S"]] = s
        x[idx["V"]] = v
        x[idx["A"]] = 0.0
        x[idx["U"]] = np.clip(r, 0.0, p["u_max"])
        x[idx["B"]] = np.clip(-r, 0.0, p["b_max"])
        term = p["leader_s"] - p["s0"] - (s + p["time_headway"] * v)
        x[idx["SL"]] = _SL_SCALE * np.maximum(p["d_min"] - term[1:], 0.0)
        x[idx["SU"]] = _SU_SCALE * np.maximum(term[1:] - p["d_max"], 0.0)
        return x

    def _guess(self, p: dict, lay: _Layout, idx: dict) -> dict:
        prev = self._prev
        if not self.warm_start or prev is None or prev["lay"] != (lay.n, lay.jerk, lay.terminal, lay.electric):
            return {"x": self._cold_guess(p, lay, idx)}
        n = lay.n
        # Shift every stage one to the left, the last one repeated.
        src = np.minimum(np.arange(n) + 1, n - 1)
        x = np.empty(lay.nx)
        lam_x = np.empty(lay.nx)
        for key in ("S", "V", "A", "U", "B"):
            x[idx[key]] = prev["x"][idx[key][src]]
            lam_x[idx[key]] = prev["lam_x"][idx[key][src]]
        srcl = np.minimum(np.arange(n - 1) + 1, n - 2)
        for key in ("SL", "SU"):
            x[idx[key]] = prev["x"][idx[key][srcl]]
            lam_x[idx[key]] = prev["lam_x"][idx[key][srcl]]
        x[idx["S"]] = prev["s"][src] - p["s0"]
        x[0] = 0.0
        x[1] = p["v0"]
        lam_x[0] = lam_x[1] = 0.0
        # Constraint multipliers, stage by stage, in the same row order.
        lam_g = np.empty(lay.ng)
        rd, rg, rj, rt = idx["row_dyn"], idx["row_gap"], idx["row_jerk"], idx["row_term"]
        rr = idx["row_regen"]
        lam_g[rd] = prev["lam_g"][rd[src]]
        if lay.electric:
            pairs = rr.reshape(n, 2)
            lam_g[rr] = prev["lam_g"][pairs[src].reshape(-1)]
        lam_g[rg] = prev["lam_g"][rg[srcl]]
        if lay.jerk:
            lam_g[rj] = prev["lam_g"][rj[srcl]]
        lam_g[rt] = prev["lam_g"][rt]
        kin = np.setdiff1d(np.arange(lay.ng), np.concatenate([rd, rg, rj, rt, rr]))  # 2 rows per stage < N-1
        kin = kin.reshape(n - 1, 2)
        srck = np.minimum(np.arange(n - 1) + 1, n - 2)
        lam_g[kin.reshape(-1)] = prev["lam_g"][kin[srck].reshape(-1)]
        x = np.clip(x, *self._bounds(p, lay, idx)[:2])
        return {"x": x, "lam_x": lam_x, "lam_g": lam_g}

    @staticmethod
    def _kkt_residual(kkt_fn, x, par, lam_g, lam_x, lbx, ubx, lbg, ubg) -> float:
        """max(stationarity, primal infeasibility) at the solution, unscaled, for any solver."""
        grad_l, g = kkt_fn(x, par, lam_g, lam_x)
        grad_l = np.asarray(grad_l, dtype=float).reshape(-1)
        g = np.asarray(g, dtype=float).reshape(-1)
        # The fixed S_0, V_0 carry whatever multiplier closes their rows.
        grad_l[:2] = 0.0
        pr = max(
            float(np.max(np.maximum(lbg - g, 0.0), initial=0.0)),
            float(np.max(np.maximum(g - ubg, 0.0), initial=0.0)),
            float(np.max(np.maximum(lbx - x, 0.0), initial=0.0)),
            float(np.max(np.maximum(x - ubx, 0.0), initial=0.0)),
        )
        return max(float(np.max(np.abs(grad_l))), pr)

    def _status(self, stats: dict, solver_status: str) -> str:
        if not stats:
            return "failed"
        if self.solver == "fatrop":
            if stats.get("success"):
                return "converged"
            if stats.get("unified_return_status") == "SOLVER_RET_LIMITED" or int(stats.get("iter_count", 0) or 0) >= self.max_iter:
                return "max_iterations"
            return "failed"
        return _IPOPT_STATUS.get(solver_status, "failed")

    def _measure(self, p: dict, traj: dict) -> dict:
        v, u, a, b, s = traj["v"], traj["u"], traj["a"], traj["b"], traj["s"]
        f, _, _ = _fuel(p, v, u)
        objective = float(np.sum(tracking_weights(p) * (v - p["leader_v"]) ** 2 + p["w2"] * (a * a + b * b) + p["w3"] * f))
        objective += _terminal_value(p, s, v, a)
        term = p["leader_s"][1:] - (s[1:] + p["time_headway"] * v[1:])
        below = np.maximum(p["d_min"] - term, 0.0)
        above = np.maximum(term - p["d_max"], 0.0)
        terminal = 0.0
        if p["leader_decel"] is not None:
            import casadi as ca

            stop = float(_stopping_distance(ca, v[-1], a[-1], -p["a_min"], p["jerk_max"]))
            terminal = max(s[-1] + stop - _terminal_bound(p), 0.0)
        return {
            "objective": objective,
            "penalty": float(p["penalty_below"] * below.sum() + p["penalty_above"] * above.sum()),
            "gap_violation": float(below.max(initial=0.0)),
            "gap_excess": float(above.max(initial=0.0)),
            "terminal_violation": terminal,
        }


def _accel_bounds(p: dict, n: int):
    """The acceleration bounds of each stage: a_min, a_max, widened with a jerk limit to what it
    allows from a_prev (eco-core's ``HorizonProblem::accel_bounds``)."""
    lo = np.full(n, p["a_min"])
    hi = np.full(n, p["a_max"])
    if p["jerk_max"] is not None:
        reach = (np.arange(n) + 1) * p["jerk_max"] * p["dt"]
        lo = np.minimum(lo, p["a_prev"] + reach)
        hi = np.maximum(hi, p["a_prev"] - reach)
    return lo, hi


def _terminal_bound(p: dict) -> float:
    """The terminal condition's bound on S_{N-1} + D (absolute position): the leader's stop from
    its last predicted state at ``leader_decel``, less d_min and b t_h^2 / 2 (eco-core's
    ``HorizonProblem::terminal_bound``)."""
    sl, vl = p["leader_s"][-1], max(p["leader_v"][-1], 0.0)
    stop = sl + vl * vl / (2 * p["leader_decel"])
    return stop - p["d_min"] + 0.5 * p["a_min"] * p["time_headway"] ** 2


# ---------------------------------------------------------------------------------------------
# Reference solutions of recorded horizon problems
# ---------------------------------------------------------------------------------------------

#: IPOPT's tolerance for reference solutions.
REFERENCE_TOL = 1e-12
#: IPOPT options of reference solutions: no bound relaxation (IPOPT's default relaxes every
#: bound by 1e-8 relative, 1.1e-6 m on d_max = 110 m), so that the optimum is the problem's.
REFERENCE_SOLVER_OPTIONS: Mapping[str, Any] = {"bound_relax_factor": 0.0}


def reference_planner() -> NlpPlanner:
    """IPOPT (``paper`` configuration) to tol 1e-12 without bound relaxation, no warm start:
    every call solves its problem cold, to the problem's own optimum."""
    return NlpPlanner("paper", tol=REFERENCE_TOL, warm_start=False,
                      solver_options=dict(REFERENCE_SOLVER_OPTIONS), name="nlp-reference")


def protocol_problem(problem: Mapping[str, Any]) -> dict:
    """A planner-protocol problem dict from a Rust ``HorizonProblem`` in its serde JSON form
    (``weights``, ``band`` and ``vehicle`` nested, as in ``tests/fixtures/horizon_problems.json``),
    converted by eco-core's own schema (``_core.protocol_problem``); a protocol dict is returned
    as a copy."""
    if "weights" not in problem:
        return dict(problem)
    from ecotraj import _core

    return _core.protocol_problem(problem)


def _sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _rounded(x: Any) -> list:
    # 12 significant digits: 1e-8 m on positions of a few km, far below the tests' 1e-4.
    return [float(f"{float(v):.12g}") for v in np.asarray(x, dtype=float)]


def record_solutions(problems_path: str, out_path: str, *,
                     progress: Optional[Callable[[int, int], Any]] = None) -> dict:
    """Solves every problem of a horizon-problem fixture file with :func:`reference_planner`
    and writes the optima to ``out_path`` (JSON, one solution a line). Returns the header."""
    import casadi as ca

    with open(problems_path, encoding="utf-8") as f:
        entries = json.load(f)["problems"]
    planner = reference_planner()
    header = {
        "about": "IPOPT's optima of the horizon problems of horizon_problems.json, in the same order",
        "generator": "python -m ecotraj.nlp --record tests/fixtures/nlp_horizon_solutions.json",
        "problems_file": os.path.basename(problems_path),
        "problems_sha256": _sha256(problems_path),
        "solver": {"name": "ipopt", "config": planner.config, "tol": planner.tol,
                   "options": dict(REFERENCE_SOLVER_OPTIONS), "linear_solver": planner.linear_solver,
                   "casadi": ca.__version__,  # type: ignore[attr-defined]  # set at import, unknown to the stubs
                   "warm_start": False},
        "penalty_below": default_penalties()[0],
        "penalty_above": default_penalties()[1],
        "count": len(entries),
    }
    lines = []
    for k, entry in enumerate(entries):
        p = protocol_problem(entry["problem"])
        r = planner.plan(p)
        sol = {
            "index": k, "vehicle": entry["vehicle"], "road": entry["road"], "cycle": entry["cycle"],
            "step": entry["step"], "kind": entry["kind"], "stages": p["stages"], "s0": p["s0"],
            "status": r["status"], "solver_status": r["solver_status"], "iterations": r["iterations"],
            "objective": r["objective"], "penalty": r["penalty"], "kkt_residual": r["kkt_residual"],
            "gap_violation": r["gap_violation"], "gap_excess": r["gap_excess"],
        }
        for key in ("s", "v", "a", "u", "b"):
            sol[key] = _rounded(r[key])
        lines.append(json.dumps(sol, separators=(",", ":"), allow_nan=False))
        if progress is not None:
            progress(k + 1, len(entries))
    text = json.dumps(header, indent=1)[:-2] + ',\n "solutions": [\n' + ",\n".join(lines) + "\n]}\n"
    tmp = f"{out_path}.tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, out_path)
    return header


def _main(argv: Optional[list] = None) -> int:
    import argparse
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    default_problems = os.path.normpath(os.path.join(here, "..", "..", "tests", "fixtures", "horizon_problems.json"))
    ap = argparse.ArgumentParser(prog="python -m ecotraj.nlp",
                                 description="Record IPOPT's reference optima of recorded horizon problems.")
    ap.add_argument("--record", metavar="OUT.json", required=True, help="fixture file to write")
    ap.add_argument("--problems", metavar="PROBLEMS.json", default=default_problems,
                    help="horizon-problem fixture to solve (default: tests/fixtures/horizon_problems.json)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()

    def report(k: int, n: int) -> None:
        if k % 32 == 0 or k == n:
            print(f"{k}/{n} solved", file=sys.stderr)

    header = record_solutions(args.problems, args.record, progress=report)
    print(f"wrote {header['count']} solutions to {args.record} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())
