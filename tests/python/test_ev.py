"""Battery-electric vehicles: the NLP's energy expression and regen rows against eco-core's
model, the closed loop's energy figures against the trajectory, and bad EV input."""

from __future__ import annotations

import numpy as np
import pytest

import ecotraj
from ecotraj import nlp

PRESETS = ("bev-sedan", "bev-van")


def ev_problem(preset="bev-sedan", v0=20.0, leader=(150.0, 20.0, -5.0), w3=0.05):
    veh = ecotraj.Vehicle.preset(preset)
    return ecotraj.horizon_problem(100.0, v0, leader=leader, vehicle=veh, planner="nlp", preset="paper-nlp", w3=w3)


@pytest.mark.parametrize("preset", PRESETS)
def test_nlp_energy_expression_is_eco_cores_battery_power(preset):
    """The NLP's P_b (kW) is the Rust model's battery power at sample points (traction,
    coasting, regen, standstill)."""
    veh = ecotraj.Vehicle.preset(preset)
    e = nlp.validate_problem(ev_problem(preset))["ev"]
    rng = np.random.default_rng(7)
    v = np.concatenate([[0.0, 0.0, 15.0], rng.uniform(0.0, 35.0, 40)])
    u = np.concatenate([[0.0, 1.0, -1.5], rng.uniform(-4.0, 3.0, 40)])
    got = nlp._battery_kw(e, v, u)
    want = np.array([veh.battery_power(a, b) for a, b in zip(v, u)]) * 1e-3
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # The derivatives the NLP's KKT check uses, against central differences of the Rust model.
    p = {"ev": e}
    _, fv, fu = nlp._fuel(p, v, u)
    h = 1e-3
    dv = np.array([(veh.battery_power(a + h, b) - veh.battery_power(a - h, b)) / (2 * h) for a, b in zip(v, u)]) * 1e-3
    du = np.array([(veh.battery_power(a, b + h) - veh.battery_power(a, b - h)) / (2 * h) for a, b in zip(v, u)]) * 1e-3
    np.testing.assert_allclose(fv, dv, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(fu, du, rtol=1e-6, atol=1e-9)


def regen_rows(problem, plan):
    e = nlp.validate_problem(problem)["ev"]
    v, u = np.asarray(plan["v"]), np.asarray(plan["u"])
    torque = u + e["ev_regen_u"] * nlp._regen_fade(e, v, np.where)
    power = v * u + e["ev_regen_p"]
    return torque, power


@pytest.mark.parametrize(
    "leader, active",
    [((150.0, 20.0, -5.0), "power"), ((110.0, 4.0, -1.0), "torque")],
    ids=["high-speed-stop", "low-speed-creep"],
)
def test_nlp_plans_regen_to_its_limit_before_friction_braking(leader, active):
    """A hard stop: the plan is a KKT point of the EV problem, regen stays within both limits,
    and the friction brake works only where regen is at its limit (the limit named binds)."""
    p = ev_problem(v0=leader[1], leader=leader)
    r = nlp.NlpPlanner("paper", tol=1e-10).plan(p)
    assert r["status"] in ("converged", "infeasible_softened"), r["solver_status"]
    ev = nlp.evaluate_trajectory(p, r)
    assert ev["stationarity"] <= 1e-6 and ev["sign_violation"] <= 1e-6, ev
    assert ev["bound_violation"] <= 1e-7 and ev["dynamics_violation"] <= 1e-9, ev
    torque, power = regen_rows(p, r)
    assert torque.min() >= -1e-7 and power.min() >= -1e-7
    braking = np.asarray(r["b"]) > 1e-4
    assert braking.any(), "the case must need the friction brake"
    at_limit = np.minimum(torque, power) <= 1e-4
    assert np.all(at_limit[braking])
    assert np.all((torque if active == "torque" else power)[braking] <= 1e-4)
    assert np.any(np.asarray(r["u"]) < -0.1), "regen is used"
