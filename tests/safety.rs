//! The safety scenario library: leader traces built in code, each with what an ACC must do
//! on it, run by every Rust planner with the default (safe) presets, truck and sedan, at
//! H = 5 and 10 s; and a seeded property test over random leader traces that brake within
//! the assumed deceleration and jerk (the recursive feasibility of the terminal condition).
//!
//! The library and its expectations live in `eco_core::scenarios`.

use eco_core::scenarios::safety_scenarios;
use eco_core::settings::preset;
use eco_core::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn run(planner: &str, vehicle: &Vehicle, cycle: &Cycle, horizon: f64, d_init: f64) -> SimResult {
    let cfg = SimConfig { horizon, d_init, controller: preset(planner).unwrap(), ..Default::default() };
    let mut p = planner::by_name(planner).unwrap();
    simulate(vehicle, &Road::flat(), cycle, &cfg, p.as_mut()).unwrap()
}

#[test]
fn every_planner_keeps_every_scenario_safe() {
    for sc in safety_scenarios() {
        for vehicle in [Vehicle::truck(), Vehicle::sedan()] {
            for horizon in [5.0, 10.0] {
                for planner in ["qp", "sqp"] {
                    let r = run(planner, &vehicle, &sc.cycle, horizon, sc.d_init);
                    let failures = sc.failures(&r);
                    assert!(failures.is_empty(), "{planner} {} H={horizon} on {}: {failures:?}", vehicle.name, sc.name);
                }
            }
        }
    }
}

#[test]
fn the_paper_problem_needs_emergency_braking_where_the_safe_one_does_not() {
    // The leader above v_max that then brakes gently: the paper's problem (no terminal
    // condition, no plan jerk) sees the stop too late, the default preset does not.
    let sc = &safety_scenarios()[0];
    let cfg = |name: &str| SimConfig { d_init: sc.d_init, controller: preset(name).unwrap(), ..Default::default() };
    let mut qp = planner::by_name("qp").unwrap();
    let paper = simulate(&Vehicle::truck(), &Road::flat(), &sc.cycle, &cfg("paper-qp"), qp.as_mut()).unwrap();
    let safe = simulate(&Vehicle::truck(), &Road::flat(), &sc.cycle, &cfg("qp"), qp.as_mut()).unwrap();
    assert!(
        paper.ego.emergency_steps > 0 || paper.ego.min_gap_m < 10.0,
        "the paper problem handled the late stop: {:?}",
        (paper.ego.emergency_steps, paper.ego.min_gap_m)
    );
    assert_eq!(safe.ego.emergency_steps, 0);
    assert!(safe.ego.min_gap_m >= 10.0 - 1e-6);
}

#[test]
fn the_planner_handle_commands_what_the_closed_loop_executes() {
    // Replay a closed loop's recorded problems through the handle: its supervised command is
    // the executed acceleration, emergency mode (entry, hysteresis, release) included.
    let sc = safety_scenarios().into_iter().find(|s| s.name == "hard-stop-8.5").unwrap();
    let truck = Vehicle::truck();
    let cfg = SimConfig {
        d_init: sc.d_init,
        controller: preset("sqp").unwrap(),
        record_problems_every: 1,
        ..Default::default()
    };
    let mut p = planner::by_name("sqp").unwrap();
    let r = simulate(&truck, &Road::flat(), &sc.cycle, &cfg, p.as_mut()).unwrap();
    assert!(r.ego.emergency_steps > 0, "the hard stop needs emergency braking");
    let mut handle = PlannerHandle::with_preset("sqp", &truck, cfg.horizon, cfg.dt, Some("sqp")).unwrap();
    // The comfort problems: an emergency re-plan's problem follows its own with a lower a_min.
    let comfort: Vec<_> = r.problems.iter().filter(|q| q.a_min == cfg.controller.a_min).collect();
    assert_eq!(comfort.len(), r.trajectory.a.len());
    for (k, q) in comfort.into_iter().enumerate() {
        let c = handle.command(q, 0.0).unwrap();
        assert_eq!((c.a, c.emergency), (r.trajectory.a[k], r.trajectory.emergency[k]), "step {k}");
        assert_eq!((c.iterations, c.qp_solves), (r.trajectory.iterations[k], r.trajectory.qp_solves[k]), "step {k}");
    }
}

/// A random leader trace within the assumed braking: segments of 1-6 s whose acceleration
/// lies in [-leader_decel, 1.5] m/s^2, reached from the last at a jerk of at most 2 m/s^3.
fn random_leader(v0: f64, targets: &[(f64, f64)], v_cap: f64) -> Cycle {
    let dt = 0.1;
    let jerk = 2.0;
    let (mut v, mut a, mut t) = (v0, 0.0f64, 0.0);
    let (mut time, mut speed) = (vec![0.0], vec![v0]);
    for &(duration, target) in targets {
        for _ in 0..(duration / dt).round() as usize {
            a += (target - a).clamp(-jerk * dt, jerk * dt);
            v = (v + a * dt).clamp(0.0, v_cap);
            if v == 0.0 || v == v_cap {
                a = 0.0;
            }
            t += dt;
            time.push(t);
            speed.push(v);
        }
    }
    Cycle::new("random", time, speed).unwrap()
}

/// The property: over 1,000 seeded random leaders that brake within the terminal
/// condition's assumed deceleration, `planner` never brakes in an emergency and keeps d_min.
fn random_leaders_never_force_emergency_braking(planner: &str) {
    let decel = preset(planner).unwrap().terminal.unwrap().leader_decel;
    let strategy = (
        0.0f64..25.0,
        prop::collection::vec((1.0f64..5.0, -decel..1.5f64), 3..7),
        prop_oneof![Just(Vehicle::truck()), Just(Vehicle::sedan())],
    );
    let config = Config { cases: 1000, failure_persistence: None, ..Config::default() };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    runner
        .run(&strategy, |(v0, segments, vehicle)| {
            let cycle = random_leader(v0, &segments, vehicle.v_max);
            let r = run(planner, &vehicle, &cycle, 5.0, 50.0);
            let e = &r.ego;
            let label = format!("{planner} {} from {v0:.2} m/s, {segments:?}", vehicle.name);
            prop_assert_eq!(e.emergency_steps, 0, "{}", label);
            prop_assert!(e.min_gap_m >= 10.0 - 1e-6, "{}: min gap {}", label, e.min_gap_m);
            prop_assert_eq!(e.acc_violations_below, 0, "{}", label);
            Ok(())
        })
        .unwrap();
}

#[test]
fn random_leaders_braking_within_the_assumption_never_force_emergency_braking_qp() {
    random_leaders_never_force_emergency_braking("qp");
}

#[test]
fn random_leaders_braking_within_the_assumption_never_force_emergency_braking_sqp() {
    random_leaders_never_force_emergency_braking("sqp");
}
