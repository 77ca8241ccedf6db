//! The clairvoyant optimum: feasible, never above a closed loop's fuel on the same window,
//! its fuel accounted as a closed loop's, and bad input rejected with clear errors.
use eco_core::*;

fn config(start: f64, end: f64) -> SimConfig {
    SimConfig { window: Some((start, end)), controller: settings::preset("sqp").unwrap(), ..Default::default() }
}

fn closed_loop_fuel(v: &Vehicle, r: &Road, c: &Cycle, cfg: &SimConfig, name: &str) -> (f64, Trajectory) {
    let mut cfg = cfg.clone();
    cfg.controller = settings::preset(name).unwrap();
    let mut p = planner::by_name(name).unwrap();
    let res = simulate(v, r, c, &cfg, p.as_mut()).unwrap();
    (res.ego.travel.fuel_ml, res.trajectory)
}

/// The closed loop's limits, checked on the optimum's record itself, and its fuel as the
/// closed loop accounts it.
fn assert_feasible(veh: &Vehicle, road: &Road, cfg: &SimConfig, r: &OptimumResult) {
    let t = &r.trajectory;
    let band = cfg.controller.band;
    for k in 0..t.time.len() {
        assert!(t.headway_term[k] >= band.d_min - 1e-6 && t.headway_term[k] <= band.d_max + 1e-6, "band at {k}");
        assert!(t.a[k] >= -3.0 - 1e-6 && t.a[k] <= 2.0 + 1e-6 && t.v[k] >= -1e-9, "limits at {k}");
        assert!(t.u[k] <= veh.u_max + 1e-6 && t.b[k] <= veh.b_max + 1e-6, "actuation at {k}");
        let prev = if k == 0 { 0.0 } else { t.a[k - 1] };
        assert!((t.a[k] - prev).abs() <= 0.1 + 1e-6, "jerk at step {k}");
    }
    let fuel: f64 =
        t.v.iter()
            .zip(&t.a)
            .zip(&t.s)
            .map(|((&v, &a), &s)| veh.fuel.floored_rate(v, veh.actuation(v, a, road.grade(s)).0) * 0.1)
            .sum();
    assert!((fuel - r.ego.travel.fuel_ml).abs() < 1e-9 * fuel);
    assert!(
        r.ego.travel.fuel_ml <= r.objective_value - r.regularisation_ml + 1e-6,
        "fuel {} ml, objective {} ml, regularisation {} ml, KKT {}",
        r.ego.travel.fuel_ml,
        r.objective_value,
        r.regularisation_ml,
        r.kkt_residual
    );
}

/// The optimum of a window, checked: converged (KKT and violation at most 1e-6), feasible,
/// and a bound on the fuel of both planners' closed loops.
fn converged_bound(veh: &Vehicle, road: &Road, cycle: &Cycle, cfg: &SimConfig) -> OptimumResult {
    let r = optimum(veh, road, cycle, cfg, &OptimumSettings::default()).unwrap();
    assert_eq!(r.status, OptimumStatus::Converged, "{} KKT {}", veh.name, r.kkt_residual);
    assert!(r.kkt_residual <= 1e-6 && r.max_violation <= 1e-6);
    assert_feasible(veh, road, cfg, &r);
    for name in ["qp", "sqp"] {
        let (f, _) = closed_loop_fuel(veh, road, cycle, cfg, name);
        assert!(r.ego.travel.fuel_ml <= f, "{} optimum {} above {name}'s {f}", veh.name, r.ego.travel.fuel_ml);
    }
    r
}

#[test]
fn optimum_is_feasible_and_below_every_closed_loop() {
    let cycle = Cycle::standard("HWFET").unwrap();
    // The sedan's 100..160 s is downhill at the idle floor (where the SQP stalled at KKT 4e-5
    // with the planner's band convexification; 4 iterations now).
    for (veh, road, end) in [
        (Vehicle::truck(), Road::steep(), 160.0),
        (Vehicle::sedan(), Road::rolling(), 160.0),
        (Vehicle::sedan(), Road::rolling(), 220.0),
    ] {
        let r = converged_bound(&veh, &road, &cycle, &config(100.0, end));
        assert_eq!(r.trajectory.time.len(), ((end - 100.0) * 10.0) as usize);
    }
}

/// Stop-and-go: 60 s of NYCC in which the leader stops for 13 s (240..253 s); the optimum
/// creeps behind it at about 1 m/s (at the idle floor creeping costs what standing does).
/// Braking, coasting and creeping at the idle floor made the whole-window SQP crawl (200 QPs
/// without converging on the whole NYCC window) before the stage-block Hessian.
#[test]
fn optimum_converges_through_a_stop() {
    let cycle = Cycle::standard("NYCC").unwrap();
    let cfg = config(230.0, 290.0);
    for (veh, road) in [(Vehicle::truck(), Road::steep()), (Vehicle::sedan(), Road::rolling())] {
        let r = converged_bound(&veh, &road, &cycle, &cfg);
        assert!(r.iterations <= 60, "{} took {} iterations", veh.name, r.iterations);
        let slowest = r.trajectory.v.iter().fold(f64::INFINITY, |m, &v| m.min(v));
        assert!(slowest < 1.6, "{}: the ego never slows below {slowest} m/s", veh.name);
    }
}

#[test]
fn the_start_trajectory_does_not_change_the_optimum() {
    let (veh, road, cycle) = (Vehicle::truck(), Road::steep(), Cycle::standard("HWFET").unwrap());
    let cfg = config(100.0, 160.0);
    let st = OptimumSettings::default();
    let a = optimum(&veh, &road, &cycle, &cfg, &st).unwrap();
    let (_, sqp_traj) = closed_loop_fuel(&veh, &road, &cycle, &cfg, "sqp");
    let b = optimum_from(&veh, &road, &cycle, &cfg, &st, &sqp_traj, &Interrupt::never()).unwrap();
    assert_eq!(b.status, OptimumStatus::Converged);
    assert!((a.objective_value - b.objective_value).abs() <= 1e-6 * a.objective_value);
}

#[test]
fn mpc_objective_converges_and_spends_more_fuel_than_the_fuel_optimum() {
    let (veh, road, cycle) = (Vehicle::truck(), Road::steep(), Cycle::standard("HWFET").unwrap());
    let cfg = config(100.0, 160.0);
    let mpc = OptimumSettings { objective: OptimumObjective::Mpc, ..Default::default() };
    let r = optimum(&veh, &road, &cycle, &cfg, &mpc).unwrap();
    assert_eq!(r.status, OptimumStatus::Converged);
    assert_eq!(r.regularisation_ml, 0.0);
    let f = optimum(&veh, &road, &cycle, &cfg, &OptimumSettings::default()).unwrap();
    assert!(f.ego.travel.fuel_ml <= r.ego.travel.fuel_ml + 1e-6);
}

#[test]
fn bad_windows_are_errors() {
    let (veh, road, cycle) = (Vehicle::truck(), Road::flat(), Cycle::standard("HWFET").unwrap());
    let st = OptimumSettings::default();
    let msg = |cfg: SimConfig| optimum(&veh, &road, &cycle, &cfg, &st).unwrap_err().to_string();
    assert!(msg(config(700.0, 900.0)).contains("outside cycle"));
    assert!(msg(config(200.0, 100.0)).contains("start must be before end"));
    assert!(msg(config(100.0, 100.1)).contains("fewer than 3 steps"));
    let bad = OptimumSettings { regularisation: -1.0, ..Default::default() };
    assert!(optimum(&veh, &road, &cycle, &config(100.0, 160.0), &bad)
        .unwrap_err()
        .to_string()
        .contains("regularisation"));
}

#[test]
fn a_battery_electric_vehicle_is_refused_naming_the_vehicle() {
    // The window's model has the fuel polynomial and its idle floor, not the battery power.
    let (road, cycle) = (Road::flat(), Cycle::standard("HWFET").unwrap());
    let e =
        optimum(&Vehicle::bev_sedan(), &road, &cycle, &config(100.0, 110.0), &OptimumSettings::default()).unwrap_err();
    assert!(matches!(&e, EcoError::InvalidParameter { name, .. } if name == "vehicle"), "{e:?}");
    assert!(e.to_string().contains("battery-electric"), "{e}");
}

/// Where no trajectory keeps the band the optimum is still a bound: the band is softened
/// under the planners' exact penalties and the violation is reported.
#[test]
fn a_leader_faster_than_v_max_still_has_a_bound_and_its_violation() {
    let (veh, road) = (Vehicle::truck(), Road::flat());
    // 32 m/s against v_max = 27 m/s: from 50 m behind the headway term grows by 5 m a second
    // and leaves d_max = 110 m after about 30 s, whatever the ego does.
    let cycle = Cycle::new("fast", vec![0.0, 60.0], vec![32.0, 32.0]).unwrap();
    let cfg = SimConfig { window: Some((0.0, 60.0)), ..config(0.0, 60.0) };
    let r = optimum(&veh, &road, &cycle, &cfg, &OptimumSettings::default()).unwrap();
    assert_eq!(r.status, OptimumStatus::Converged, "KKT {}", r.kkt_residual);
    assert!(r.max_violation <= 1e-6 && r.ego.travel.fuel_ml.is_finite() && r.ego.travel.fuel_ml > 0.0);
    // The slack above d_max at the last state is how far the headway term lies beyond it.
    let t = &r.trajectory;
    let last = t.time.len() - 1;
    let hand = t.headway_term[last] - cfg.controller.band.d_max;
    assert!(hand > 10.0, "the leader pulls away: {hand} m beyond d_max");
    assert!((r.band_above_m - hand).abs() < 1e-6, "{} vs {hand}", r.band_above_m);
    assert!(r.band_violations > 50 && r.band_below_m <= 1e-6);
    // The ego drives at v_max where the band is lost (the penalty makes it chase).
    assert!(t.v[last] > veh.v_max - 1e-3);
    // Starting inside the band's lower side (a cut-in, d_init = 10 m at 20 m/s) has a bound
    // too, with the violation below d_min reported.
    let hwfet = Cycle::standard("HWFET").unwrap();
    let cut_in = SimConfig { d_init: 10.0, ..config(100.0, 130.0) };
    let r = optimum(&veh, &road, &hwfet, &cut_in, &OptimumSettings::default()).unwrap();
    assert_eq!(r.status, OptimumStatus::Converged);
    assert!(r.band_below_m > 1.0 && r.ego.travel.fuel_ml.is_finite());
}

/// Where the band can be kept the softened optimum is the hard one: no slack.
#[test]
fn a_keepable_band_needs_no_slack() {
    let (veh, road, cycle) = (Vehicle::truck(), Road::steep(), Cycle::standard("HWFET").unwrap());
    let r = optimum(&veh, &road, &cycle, &config(100.0, 160.0), &OptimumSettings::default()).unwrap();
    assert!(r.band_below_m <= 1e-6 && r.band_above_m <= 1e-6 && r.band_violations == 0);
}
