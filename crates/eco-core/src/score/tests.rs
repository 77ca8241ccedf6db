//! The scorers against independent expectations: the fit's training samples, the energy
//! balance of the dynamics, hand-made coasting, standstill and full-load traces.

use super::*;
use crate::fit::{best_gear, fit, Drivetrain, EngineMap, FitSettings, LowSpeed};

fn truck_map_scorer(settings: EngineMapSettings) -> EngineMapScorer {
    EngineMapScorer::for_vehicle(&Vehicle::truck(), settings).unwrap()
}

/// A trace of constant steps of `dt` from speed `v0` with the accelerations `a` on `grade`.
fn trace_of(v0: f64, a: &[f64], grade: f64, dt: f64) -> Trace {
    let mut v = vec![v0];
    for k in 0..a.len() - 1 {
        v.push((v[k] + a[k] * dt).max(0.0));
    }
    let time = (0..a.len()).map(|k| k as f64 * dt).collect();
    Trace::new(time, v, a.to_vec(), vec![grade; a.len()]).unwrap()
}

/// At the fit's own (v, u) samples the map scorer gives the rate the fit was trained on and
/// the gear Algorithm 1 chose, whether asked point by point or along a flat trace with the
/// samples' apparent accelerations.
#[test]
fn engine_map_reproduces_the_fits_training_samples() {
    let report = fit(&EngineMap::truck(), &Drivetrain::truck(), &FitSettings::default()).unwrap();
    let g = &report.gear_map;
    assert_eq!(g.v.len(), 5620);
    let scorer = truck_map_scorer(EngineMapSettings::default());
    for k in 0..g.v.len() {
        let (rate, mode, gear) = scorer.step(g.v[k], g.u[k]);
        assert_eq!(rate, g.rate_ml_s[k], "sample {k}: v {} u {}", g.v[k], g.u[k]);
        assert_eq!(gear as usize, g.gear[k]);
        assert_eq!(mode, StepMode::Traction);
    }
    let time = (0..g.v.len()).map(|k| k as f64 * 0.1).collect();
    let trace = Trace::new(time, g.v.clone(), g.a.clone(), vec![0.0; g.v.len()]).unwrap();
    let score = scorer.score(&trace).unwrap();
    for k in 0..g.v.len() {
        assert!((score.rate_ml_s[k] - g.rate_ml_s[k]).abs() <= 1e-12 * g.rate_ml_s[k], "sample {k}");
    }
    assert_eq!(score.flagged_steps, 0);
    assert_eq!(score.modes.traction, g.v.len());
}

/// The wheel work a score reports against the work the dynamics must do, computed from the
/// vehicle's body: traction - brake = kinetic energy gained + potential energy gained +
/// aerodynamic drag + rolling resistance. The scorers charge each step at its start speed
/// (as the simulator does), so the wheel work falls short of the energy gained by
/// M sum (a^2 + g sin(theta) a) dt^2 / 2, the terms of second order in dt: with them the two
/// sides agree to rounding.
#[test]
fn wheel_work_balances_the_dynamics() {
    let veh = Vehicle::truck();
    let dt = 0.1;
    // Pull away at 1 m/s^2, cruise, then brake hard at 2 m/s^2, on a 3 % climb.
    let mut a = vec![1.0; 200];
    a.extend(vec![0.0; 300]);
    a.extend(vec![-2.0; 100]);
    let grade = 0.03f64.atan();
    let trace = trace_of(0.0, &a, grade, dt);
    let score = truck_map_scorer(EngineMapSettings::default()).score(&trace).unwrap();
    let n = trace.len();
    let v_end = trace.v[n - 1] + a[n - 1] * dt;
    let kinetic = 0.5 * veh.mass * (v_end * v_end - trace.v[0] * trace.v[0]);
    let potential = veh.mass * veh.gravity * grade.sin() * trace.distance_m;
    let (mut drag, mut rolling) = (0.0, 0.0);
    for k in 0..n {
        let v = trace.v[k];
        drag += 0.5 * veh.air_density * veh.drag_coefficient * veh.frontal_area * v.powi(3) * dt;
        rolling += veh.rolling_resistance * veh.mass * veh.gravity * grade.cos() * v * dt;
    }
    let needed = kinetic + potential + drag + rolling;
    let second_order: f64 =
        a.iter().map(|&ak| veh.mass * (ak * ak + veh.gravity * grade.sin() * ak) * dt * dt / 2.0).sum();
    let done = score.traction_work_j - score.brake_work_j;
    assert!((done + second_order - needed).abs() <= 1e-9 * needed, "wheel work {done} J vs dynamics {needed} J");
    assert!(second_order < 0.01 * needed);
    assert!(score.brake_work_j > 0.0 && potential > 0.0);
    // The engine cannot have burned less than its best BSFC (223.3 g/kWh) allows for the
    // work the traction did through the transmission.
    let d = Drivetrain::truck();
    let m = EngineMap::truck();
    let best_bsfc =
        (0..100).flat_map(|i| (0..100).map(move |j| (i, j))).fold(f64::INFINITY, |b, (i, j)| b.min(m.grid_bsfc(i, j)));
    let least_fuel = best_bsfc * score.traction_work_j / d.transmission_efficiency / 3.6e6 / d.fuel_density;
    assert!(score.fuel_ml >= least_fuel, "fuel {} ml below the best-BSFC bound {least_fuel} ml", score.fuel_ml);
    assert!(score.fuel_ml <= 1.6 * least_fuel, "fuel {} ml, best-BSFC bound {least_fuel} ml", score.fuel_ml);
}

/// Coasting at speed (no traction: a = -R) cuts the fuel under the map, while the polynomial
/// charges F(v, 0); without cut-off the map charges the idle rate.
#[test]
fn overrun_cuts_the_fuel() {
    let veh = Vehicle::truck();
    let v0 = 20.0;
    let dt = 0.1;
    let mut v = v0;
    let mut a = Vec::new();
    for _ in 0..100 {
        let ak = -veh.resistance(v, 0.0);
        a.push(ak);
        v += ak * dt;
    }
    let trace = trace_of(v0, &a, 0.0, dt);
    let map = truck_map_scorer(EngineMapSettings::default()).score(&trace).unwrap();
    assert_eq!(map.modes.overrun, 100);
    assert_eq!(map.fuel_ml, 0.0);
    assert_eq!(map.traction_work_j, 0.0);
    let no_cut =
        truck_map_scorer(EngineMapSettings { cut_off: false, ..EngineMapSettings::default() }).score(&trace).unwrap();
    assert!((no_cut.fuel_ml - 0.058 * 100.0 * dt).abs() < 1e-12, "{}", no_cut.fuel_ml);
    let poly = PolynomialScorer::new(&veh).score(&trace).unwrap();
    let f = &veh.fuel;
    let by_hand: f64 = trace.v.iter().map(|&v| (0..5).map(|i| f.o[i] * v.powi(i as i32)).sum::<f64>() * dt).sum();
    assert!((poly.fuel_ml - by_hand).abs() < 1e-9 * by_hand, "{} vs {by_hand}", poly.fuel_ml);
    assert!(poly.fuel_ml > 0.4 * 100.0 * dt);
    assert_eq!(poly.modes.overrun, 100);
}

/// Standing still the map idles at the drivetrain's 0.058 ml/s; the polynomial charges
/// F(0, k2) = o0 + c0 mu g (the rolling resistance as traction). Pulling away from rest the
/// clutch slips in first gear; braking below the first gear's idle speed the engine idles.
#[test]
fn standstill_idles_and_launch_slips_the_clutch() {
    let veh = Vehicle::truck();
    let trace = trace_of(0.0, &[0.0; 50], 0.0, 0.1);
    let map = truck_map_scorer(EngineMapSettings::default()).score(&trace).unwrap();
    assert_eq!(map.modes.idle, 50);
    assert!(map.rate_ml_s.iter().all(|&r| r == 0.058));
    let poly = PolynomialScorer::new(&veh).score(&trace).unwrap();
    let f = &veh.fuel;
    assert!(
        poly.rate_ml_s.iter().all(|&r| (r - (f.o[0] + f.c[0] * veh.k2())).abs() < 1e-12),
        "{:?}",
        &poly.rate_ml_s[..3]
    );
    assert_eq!(poly.modes.idle, 50);

    let launch = trace_of(0.0, &[1.0; 20], 0.0, 0.1);
    let s = truck_map_scorer(EngineMapSettings::default()).score(&launch).unwrap();
    // First gear turns the engine at the map's lowest speed (71.2 rad/s) from 1.51 m/s on.
    let slip_below = 71.19 * 0.5 / (7.59 * 3.1);
    for k in 0..launch.len() {
        let expect = if launch.v[k] < slip_below - 0.01 { StepMode::ClutchSlip } else { s.mode[k] };
        assert_eq!(s.mode[k], expect, "v = {}", launch.v[k]);
        assert_eq!(s.gear[k], 1);
    }
    assert!(s.modes.clutch_slip >= 15);

    // Braking to a stop: above 1.32 m/s (idle in first gear) the fuel is cut, below it idles.
    let stop = trace_of(3.0, &[-1.0; 30], 0.0, 0.1);
    let s = truck_map_scorer(EngineMapSettings::default()).score(&stop).unwrap();
    let engaged = 62.0 * 0.5 / (7.59 * 3.1);
    for k in 0..stop.len() {
        let (u, _) = veh.actuation(stop.v[k], -1.0, 0.0);
        assert_eq!(u, 0.0);
        let want = if stop.v[k] >= engaged { (0.0, StepMode::Overrun) } else { (0.058, StepMode::Idle) };
        assert_eq!((s.rate_ml_s[k], s.mode[k]), want, "v = {}", stop.v[k]);
    }
}

/// A demand no gear can deliver is flagged and charged its power at the BSFC of the full-load
/// point of the reported gear.
#[test]
fn demand_above_full_load_is_flagged() {
    let scorer = truck_map_scorer(EngineMapSettings::default());
    let (map, d) = (EngineMap::truck(), Drivetrain::truck());
    let (v, u) = (20.0, 4.0); // 4800 kg x 4 m/s^2 x 20 m/s / 0.92 = 417 kW at the engine
    assert!(best_gear(&map, &d, v, u, LowSpeed::SlipClutch).is_none());
    let (rate, mode, gear) = scorer.step(v, u);
    assert_eq!(mode, StepMode::AboveFullLoad);
    let g = gear as usize - 1;
    let (w, torque) = d.engine_point(g, v, u);
    let t_max = map.max_torque(w).unwrap();
    assert!(torque > t_max);
    let by_hand = map.bsfc(w, t_max).unwrap() * torque * w / 3.6e6 / 0.85;
    assert!((rate - by_hand).abs() < 1e-12 * by_hand);
    // The reported gear has the most torque to spare of the gears that can turn at v.
    for h in 0..d.gear_ratios.len() {
        let (wh, th) = d.engine_point(h, v, u);
        if let Some(m) = map.max_torque(wh).filter(|_| (62.0..=630.0).contains(&wh)) {
            assert!(m / th <= t_max / torque + 1e-12, "gear {} has more headroom", h + 1);
        }
    }
    let trace = Trace::new(
        vec![0.0, 0.1],
        vec![v, v],
        vec![u - Vehicle::truck().k1() * v * v - Vehicle::truck().k2(); 2],
        vec![0.0; 2],
    )
    .unwrap();
    let s = scorer.score(&trace).unwrap();
    assert_eq!((s.flagged_steps, s.modes.above_full_load), (2, 2));
}

/// The shift schedule takes the highest gear turning the engine at least at the upshift speed.
#[test]
fn shift_schedule_picks_the_gear_by_engine_speed() {
    let sched = truck_map_scorer(EngineMapSettings {
        gear_choice: GearChoice::ShiftSchedule { upshift_rad_s: 150.0 },
        cut_off: true,
    });
    let best = truck_map_scorer(EngineMapSettings::default());
    // 15 m/s: w = 93 i_g rad/s; i_g = 2.25 gives 209 rad/s, 1.5 gives 139.5 (< 150).
    let (rate, mode, gear) = sched.step(15.0, 0.3);
    assert_eq!((mode, gear), (StepMode::Traction, 4));
    let (best_rate, _, best_gear) = best.step(15.0, 0.3);
    assert!(best_gear >= 4 && best_rate <= rate);
    // Where the scheduled gear cannot give the torque it shifts down.
    let (_, mode, gear) = sched.step(25.0, 1.6);
    let (w, t) = Drivetrain::truck().engine_point(gear as usize - 1, 25.0, 1.6);
    assert_eq!(mode, StepMode::Traction);
    assert!(t <= EngineMap::truck().max_torque(w).unwrap() && gear < 5, "gear {gear}");
    let bad = EngineMapSettings { gear_choice: GearChoice::ShiftSchedule { upshift_rad_s: -1.0 }, cut_off: true };
    assert!(EngineMapScorer::for_vehicle(&Vehicle::truck(), bad).unwrap_err().to_string().contains("upshift_rad_s"));
}

#[test]
fn the_sedan_has_no_engine_map() {
    let e = scorer("engine-map", &Vehicle::sedan(), &EngineMapSettings::default()).err().unwrap();
    assert!(matches!(e, EcoError::InvalidParameter { .. }));
    let m = e.to_string();
    assert!(m.contains("`sedan` has no engine map") && m.contains("scorer.engine-map"), "{m}");
    let e = scorer("bsfc", &Vehicle::truck(), &EngineMapSettings::default()).err().unwrap();
    assert!(e.to_string().contains("unknown scorer `bsfc` (known: polynomial, engine-map)"), "{e}");
}

#[test]
fn bad_traces_are_typed_errors() {
    let ok = || (vec![0.0, 0.1, 0.2], vec![1.0, 1.1, 1.2], vec![1.0; 3], vec![0.0; 3]);
    let err = |(t, v, a, g): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)| match Trace::new(t, v, a, g) {
        Err(e @ EcoError::InvalidParameter { .. }) => e.to_string(),
        other => panic!("expected an invalid parameter, got {other:?}"),
    };
    let (t, mut v, a, g) = ok();
    v[1] = f64::NAN;
    assert!(err((t, v, a, g)).contains("`trace.v`: step 1 is NaN"));
    let (mut t, v, a, g) = ok();
    t[2] = 0.1;
    assert!(err((t, v, a, g)).contains("`trace.time`: must increase strictly: step 2"));
    let (t, v, a, mut g) = ok();
    g.pop();
    assert!(err((t, v, a, g)).contains("`trace.grade`: has 2 steps"));
    let (t, mut v, a, g) = ok();
    v[0] = -0.5;
    assert!(err((t, v, a, g)).contains("negative speed"));
    assert!(err((vec![0.0], vec![1.0], vec![0.0], vec![0.0])).contains("at least 2 steps"));
    let (t, v, a, mut g) = ok();
    g[0] = f64::INFINITY;
    assert!(err((t, v, a, g)).contains("trace.grade"));
}
