"""Battery-electric vehicles: the NLP's energy expression and regen rows against eco-core's
model, the closed loop's energy figures against the trajectory, and bad EV input."""

from __future__ import annotations

from pathlib import Path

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


# ---------------------------------------------------------------------------------------------
# Closed loop and metrics
# ---------------------------------------------------------------------------------------------

EV_KEYS = ("kwh", "kwh_per_100km", "regen_kwh", "friction_brake_kwh", "soc_end")
WINDOW = dict(cycle="HWFET", road="steep", start=100.0, end=160.0)


@pytest.mark.parametrize("preset", PRESETS)
def test_closed_loop_energy_figures_follow_from_the_trajectory(preset):
    """kWh, regen, friction braking and the state of charge, recomputed here from the executed
    speed, motor force and brake with the vehicle's battery power and mass."""
    veh = ecotraj.Vehicle.preset(preset)
    r = ecotraj.simulate(veh, WINDOW["cycle"], WINDOW["road"], "qp", start=WINDOW["start"], end=WINDOW["end"])
    e, t = r.summary["ego"], r.trajectory
    v, u, b = (np.asarray(t[k]) for k in ("v", "u", "b"))
    dt = r.summary["dt_s"]
    p = np.array([veh.battery_power(a, c) for a, c in zip(v, u)])  # W
    aux = veh.electric["aux_power_w"]
    assert e["kwh"] == pytest.approx(p.sum() * dt / 3.6e6, rel=1e-9)
    assert e["kwh_per_100km"] == pytest.approx(1e5 * e["kwh"] / e["distance_m"], rel=1e-12)
    assert e["regen_kwh"] == pytest.approx(np.sum(np.where(u < 0, np.maximum(aux - p, 0), 0)) * dt / 3.6e6, rel=1e-9)
    assert e["friction_brake_kwh"] == pytest.approx(np.sum(veh.mass * b * v) * dt / 3.6e6, rel=1e-9, abs=1e-15)
    cap, soc0 = veh.electric["battery"]["capacity_kwh"], veh.electric["battery"]["initial_soc"]
    assert e["soc_end"] == pytest.approx(soc0 - e["kwh"] / cap, rel=1e-12)
    assert t["soc"][0] == soc0 and np.all(np.diff(t["soc"]) == pytest.approx(-p[:-1] * dt / 3.6e6 / cap, rel=1e-9))
    # The steep road's descents regenerate; the motor never brakes beyond its limits.
    assert e["regen_kwh"] > 0
    assert np.all(veh.mass * v * u >= -veh.electric["regen_power_w"] * (1 + 1e-12))
    # The improvement compares kWh/100km with the leader's.
    lead = r.summary["leader"]
    assert e["improvement_pct"] == pytest.approx(100 * (lead["kwh_per_100km"] - e["kwh_per_100km"]) / lead["kwh_per_100km"])


def test_cli_json_has_the_ev_keys_and_null_fuel():
    import json

    from conftest import run_cli

    out = run_cli("simulate", "--vehicle", "bev-van", "--cycle", "HWFET", "--start", "100", "--end", "130", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for who in ("ego", "leader"):
        for k in EV_KEYS:
            assert isinstance(d[who][k], float), (who, k)
        assert d[who]["fuel_ml"] is None and d[who]["l_per_100km"] is None
        assert 0 < d[who]["soc_end"] < 0.9 and d[who]["kwh"] > 0
    # A combustion vehicle keeps its fuel and has no battery figures.
    ice = json.loads(run_cli("simulate", "--vehicle", "truck", "--start", "100", "--end", "110", "--json").stdout)
    assert ice["ego"]["fuel_ml"] > 0 and all(ice["ego"].get(k) is None for k in EV_KEYS)


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------

def _full_ev_without(key):
    d = ecotraj.Vehicle.preset("bev-sedan").to_dict()
    for k in ("fuel_o", "fuel_c", "idle_rate"):
        d.pop(k)
    del d["electric"][key]
    return d


BAD_EVS = {
    "no_efficiency_data": ({"base": "bev-sedan", "electric": {"loss": None}}, "vehicle.electric.loss"),
    "no_efficiency_data_full_json": (_full_ev_without("loss"), "vehicle.electric.loss"),
    "regen_torque_above_the_motors": ({"base": "bev-sedan", "electric": {"regen_torque_nm": 500}}, "vehicle.electric.regen_torque_nm"),
    "regen_power_above_the_motors": ({"base": "bev-van", "electric": {"regen_power_w": 3e5}}, "vehicle.electric.regen_power_w"),
    "negative_battery_energy": ({"base": "bev-sedan", "electric": {"battery": {"capacity_kwh": -5}}},
                                "vehicle.electric.battery.capacity_kwh"),
    "missing_battery": (_full_ev_without("battery"), "vehicle.electric"),
}


@pytest.mark.parametrize("case", sorted(BAD_EVS))
def test_bad_ev_json_is_one_line_and_exit_2(case, write):
    import json

    from conftest import run_cli
    from conftest import one_line_error

    params, needle = BAD_EVS[case]
    path = write(f"{case}.json", json.dumps(params))
    one_line_error(run_cli("simulate", "--vehicle", str(path), "--end", "120"), needle)
    with pytest.raises(ecotraj.InvalidParameterError, match=needle.replace(".", r"\.")):
        ecotraj.simulation.vehicle_from_dict(dict(params))


def test_a_full_ev_json_without_fuel_model_is_accepted():
    d = ecotraj.Vehicle.preset("bev-sedan").to_dict()
    for k in ("fuel_o", "fuel_c", "idle_rate"):
        d.pop(k)
    v = ecotraj.Vehicle(**d)
    assert v.electric == ecotraj.Vehicle.preset("bev-sedan").electric
    assert v.battery_power(10.0, 0.5) == ecotraj.Vehicle.preset("bev-sedan").battery_power(10.0, 0.5)
    with pytest.raises(ecotraj.InvalidParameterError, match="not battery-electric"):
        ecotraj.Vehicle.sedan().battery_power(10.0, 0.5)


# ---------------------------------------------------------------------------------------------
# The motor-loss fit
# ---------------------------------------------------------------------------------------------

MAPS = Path(__file__).resolve().parents[2] / "crates" / "eco-core" / "data" / "motors"


def test_fit_motor_map_recovers_a_known_loss_model(write):
    import json

    from conftest import run_cli

    k = dict(k1=1.2, k2=1e-3, k3=0.01, k4=2e-6, k5=3e-7)
    rows = ["speed_rad_s,torque_nm,loss_w"]
    for w in np.linspace(0, 1000, 15):
        for t in np.linspace(-300, 300, 13):
            loss = k["k1"] * w + k["k2"] * w * w + t * t * (k["k3"] + k["k4"] * w + k["k5"] * w * w)
            rows.append(f"{w},{t},{float(loss)!r}")
    path = write("motor.csv", "\n".join(rows) + "\n")
    out = run_cli("fit", "--motor-map", str(path), "--json")
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    for name, x in k.items():
        assert got["loss"][name] == pytest.approx(x, rel=1e-6)
    assert got["points"] == 15 * 13 and got["rms_error_w"] < 1e-6


@pytest.mark.parametrize("preset, csv", [("bev-sedan", "bolt_ev_motor_map.csv"), ("bev-van", "e_transit_motor_map.csv")])
def test_the_presets_losses_are_the_fit_of_their_maps(preset, csv, tmp_path):
    import json

    from conftest import run_cli

    out_json = tmp_path / "loss.json"
    out = run_cli("fit", "--motor-map", str(MAPS / csv), "--out", str(out_json))
    assert out.returncode == 0, out.stderr
    assert "k3" in out.stdout
    block = json.loads(out_json.read_text())
    have = ecotraj.Vehicle.preset(preset).electric["loss"]
    for name, x in block["electric"]["loss"].items():
        assert have[name] == pytest.approx(x, rel=1e-9, abs=1e-15)
    # The block drops into a user EV as its efficiency data.
    v = ecotraj.simulation.vehicle_from_dict({"base": preset, **block})
    assert v.electric["loss"] == have


def test_bad_motor_map_is_one_line_and_exit_2(write):
    from conftest import run_cli
    from conftest import one_line_error

    path = write("m.csv", "speed_rad_s,torque_nm\n1,2\n")
    one_line_error(run_cli("fit", "--motor-map", str(path)), "efficiency")
    path = write("m2.csv", "speed_rad_s,torque_nm,efficiency\n" + "100,50,0.9\n" * 7 + "100,50,1.5\n")
    one_line_error(run_cli("fit", "--motor-map", str(path)), "line 9")


def test_fastsim_scores_the_bev_sedan_close_to_its_own_model():
    """FASTSim's battery-electric Bolt EV, an independent model of the car the bev-sedan
    follows, drives the same run: its kWh lie within 2 % of the planner's model and it finds
    the same saving against the leader to within a percentage point."""
    pytest.importorskip("fastsim")
    r = ecotraj.simulate("bev-sedan", "HWFET", "steep", "qp", start=100.0, end=250.0)
    s = r.score("fastsim")
    e = r.summary["ego"]
    assert "Chevrolet Bolt EV" in s["fastsim_vehicle"]
    assert s["kwh"] == pytest.approx(e["kwh"], rel=0.02)
    assert s["leader_kwh_per_100km"] == pytest.approx(r.summary["leader"]["kwh_per_100km"], rel=0.02)
    assert s["saving_vs_leader_pct"] == pytest.approx(e["improvement_pct"], abs=1.0)
    assert s["flagged_steps"] == 0 and np.isnan(s["fuel_ml"])


def test_the_sqp_plans_an_ev_from_the_command_line():
    """The SQP plans the bev-sedan (battery power, regen rows): a run without failures whose
    motor regenerates (its parity with the NLP is in test_parity.py)."""
    import json

    from conftest import run_cli

    out = run_cli("simulate", "--vehicle", "bev-sedan", "--planner", "sqp", "--road", "steep", "--start", "100",
                  "--end", "130", "--json")
    assert out.returncode == 0, out.stderr
    ego = json.loads(out.stdout)["ego"]
    assert ego["planner_failures"] == 0 and ego["kwh"] > 0 and ego["regen_kwh"] > 0, ego


@pytest.mark.parametrize("preset", PRESETS)
def test_the_ev_preset_uses_less_battery_energy_than_the_qp(preset):
    """What the `ev` preset was tuned for, on a tuning cycle: behind MANHATTAN's stop-and-go
    (flat road, 100..300 s) the sqp with it uses at least 0.5 % less battery energy per km than
    the energy-blind qp. Both energies are recomputed from the executed trajectory with the
    vehicle's battery power, with the kinetic energy each run ends with counted as energy not
    spent (so that the saving is not a plan that merely ends slower), at the same distance
    within 3 %, with no emergency step, no step below d_min, and RMS acceleration within 5 % of
    the qp's."""
    veh = ecotraj.Vehicle.preset(preset)
    window = dict(start=100.0, end=300.0)

    def kwh_per_km(r):
        t = r.trajectory
        v, u = np.asarray(t["v"]), np.asarray(t["u"])
        battery_j = sum(veh.battery_power(a, c) for a, c in zip(v, u)) * r.summary["dt_s"]
        kinetic_j = 0.5 * veh.mass * v[-1] ** 2
        return (battery_j - kinetic_j) / 3.6e6 / (r.summary["ego"]["distance_m"] / 1e3)

    qp = ecotraj.simulate(veh, "MANHATTAN", "flat", "qp", **window)
    sqp = ecotraj.simulate(veh, "MANHATTAN", "flat", "sqp", preset="ev", **window)
    assert sqp.summary["settings"]["preset"] == "ev"
    saving = 1 - kwh_per_km(sqp) / kwh_per_km(qp)
    q, s = qp.summary["ego"], sqp.summary["ego"]
    assert saving >= 0.005, f"{preset}: {100 * saving:.2f} %"
    assert s["distance_m"] == pytest.approx(q["distance_m"], rel=0.03)
    assert s["planner_failures"] == 0 and s["emergency_steps"] == 0 and s["acc_violations_below"] == 0
    assert s["rms_accel_m_s2"] <= 1.05 * q["rms_accel_m_s2"]
