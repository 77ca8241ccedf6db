"""Readable text for results (the CLI's output without ``--json``)."""

from __future__ import annotations

import math
from typing import Any


def _num(x: Any, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, int):
        return str(x)
    return f"{x:,.{digits}f}"


def _forecast_line(st: dict) -> list[str]:
    """The leader's forecast where it is not the default one (non-causal ones say so)."""
    f = st.get("forecast", "constant-acceleration")
    if f == "constant-acceleration":
        return []
    what = "" if st.get("forecast_causal", True) else " (non-causal: it reads the recorded leader's future)"
    return [f"leader forecast {f}{what}"]


def format_summary(result: Any) -> str:
    """A short report of one run: scenario, settings, ego against leader, safety, timing."""
    s = result.summary
    e, l, st = s["ego"], s["leader"], s["settings"]
    ts, te = s["window_s"]
    lines = [
        f"{s['vehicle']} following {s['cycle']} ({ts:g}..{te:g} s) on {s['road']} road; planner {s['planner']}, "
        f"horizon {s['horizon_s']:g} s ({s['stages']} stages), slope prediction {'on' if s['slope_prediction'] else 'off'}",
        f"settings {st['preset']}: w1 {st['w1']:g}, w2 {st['w2']:g}, w3 {st['w3']:g}; "
        f"gap band {st['d_min']:g}..{st['d_max']:g} m on SL - (S + {st['time_headway']:g} s * V)",
        *_forecast_line(st),
        *([f"terminal cost {st['terminal_cost']}"] if st.get("terminal_cost", "none") != "none" else []),
        "",
        f"{'':22}{'ego':>12}{'leader':>12}",
    ]
    electric = e.get("kwh") is not None
    energy_rows = [
        ("battery energy (kWh)", "kwh", 4),
        ("kWh/100km", "kwh_per_100km", 4),
        ("regen (kWh)", "regen_kwh", 4),
        ("friction brakes (kWh)", "friction_brake_kwh", 4),
        ("state of charge, end", "soc_end", 4),
    ] if electric else [
        ("fuel (ml)", "fuel_ml", 1),
        ("fuel rate (ml/s)", "fuel_rate_ml_s", 4),
        ("L/100km", "l_per_100km", 4),
    ]
    rows = [
        ("travel time (s)", "travel_time_s", 1),
        ("distance (m)", "distance_m", 1),
        *energy_rows,
        ("mean speed (m/s)", "mean_speed_m_s", 3),
    ]
    for label, key, d in rows:
        lines.append(f"{label:22}{_num(e[key], d):>12}{_num(l[key], d):>12}")
    sm = e["solve_ms"]
    lines += [
        "",
        f"{('energy' if electric else 'fuel') + ' saved vs leader':<23}{_num(e['improvement_pct'], 2)} % "
        f"({'kWh/100km' if electric else 'L/100km'})",
        f"gap                    min {_num(e['min_gap_m'], 2)} m; ACC violations {e['acc_violations']} "
        f"(worst {_num(e['max_acc_violation_m'], 3)} m); emergency steps {e.get('emergency_steps', 0)}",
        f"safety                 emergency episodes {e.get('emergency_episodes', 0)}; collisions {e.get('collisions', 0)}; "
        f"min time to collision {_ttc(e.get('min_ttc_s'))}; hardest braking {_num(e.get('max_decel_m_s2', 0.0), 2)} m/s^2; "
        f"clamped actions {e.get('clamped_actions', 0)}",
        f"comfort                max jerk {_num(e['max_jerk_m_s3'], 3)} m/s^3; RMS acceleration {_num(e['rms_accel_m_s2'], 3)} m/s^2; "
        f"jerk above the comfort limit outside emergencies {e.get('comfort_jerk_violations', 0)} steps",
        f"planner                failures {e['planner_failures']}; softened {e.get('softened_plans', 0)}; "
        f"iterations/step {_num(e['iterations_mean'], 2)}",
        f"solve time (ms)        mean {_num(sm['mean'], 3)}, p50 {_num(sm['p50'], 3)}, p95 {_num(sm['p95'], 3)}, max {_num(sm['max'], 3)}",
    ]
    return "\n".join(lines) + "\n"


def _ttc(x: "float | None") -> str:
    """The minimum time to collision, or "never closing in" (None or infinite: no step closed in)."""
    if x is None or x == float("inf"):
        return "never closing in"
    return f"{_num(x, 2)} s"
