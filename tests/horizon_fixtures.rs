//! The recorded horizon-problem fixtures (tests/fixtures/horizon_problems.json) load, are
//! what they claim to be, and the QP planner solves every one of them to a plan that meets
//! the kinematics, the bounds and the gap band to 1e-6.

mod common;

use eco_core::*;

#[test]
fn fixtures_cover_every_combination() {
    let all = common::horizon_problems();
    assert!(all.len() >= 240, "{} problems", all.len());
    let combos = common::combinations();
    assert_eq!(combos.len(), 8, "{combos:?}");
    for vehicle in ["truck", "sedan"] {
        for road in ["flat", "steep"] {
            for n in [50, 100] {
                let sel = common::select(vehicle, road, n);
                assert!(sel.len() >= 28, "{vehicle} {road} N={n}: {} problems", sel.len());
                for kind in ["even", "stop", "gap", if road == "flat" { "braking" } else { "hill" }] {
                    assert!(sel.iter().any(|f| f.kind == kind), "{vehicle} {road} N={n}: no `{kind}` problem");
                }
                for cycle in ["NYCC", "HWFET"] {
                    assert!(sel.iter().any(|f| f.cycle == cycle), "{vehicle} {road} N={n}: nothing from {cycle}");
                }
            }
        }
    }
    // Near stops and on hills, as promised.
    assert!(
        all.iter().any(|f| f.problem.leader_v.last() == Some(&0.0) && f.problem.v0 > 0.5),
        "no problem before a stop"
    );
    assert!(all.iter().any(|f| f.problem.grade.iter().any(|g| g.abs() > 0.07)), "no problem on a steep grade");
}

#[test]
fn fixtures_are_valid_problems_of_the_sqp_preset() {
    let sqp = settings::preset("sqp").unwrap();
    for f in common::horizon_problems() {
        let p = &f.problem;
        p.validate().unwrap_or_else(|e| panic!("{}: {e}", f.label()));
        assert_eq!(p.weights, sqp.weights, "{}", f.label());
        assert_eq!(p.weights.w3, 10.0);
        assert_eq!(p.band, sqp.band, "{}", f.label());
        assert_eq!((p.a_min, p.a_max), (sqp.a_min, sqp.a_max), "{}", f.label());
        assert_eq!(p.dt, 0.1);
        let vehicle = Vehicle::preset(&f.vehicle).unwrap();
        assert_eq!(p.vehicle, VehicleModel::from(&vehicle), "{}", f.label());
        if f.road == "flat" {
            assert!(p.grade.iter().all(|&g| g == 0.0));
        } else {
            let (lo, hi) = (0.02 - 0.08, 0.02 + 0.08);
            // Within the steep profile's range theta0 +- sum |a_k|.
            assert!(p.grade.iter().all(|&g| (lo..=hi).contains(&g)), "{}", f.label());
        }
        // The leader prediction never reverses (leader_stops = true).
        assert!(p.leader_v.iter().all(|&v| v >= 0.0), "{}", f.label());
        assert!(p.leader_s.windows(2).all(|w| w[1] >= w[0]), "{}", f.label());
    }
}

#[test]
fn qp_solves_every_fixture_within_the_constraints() {
    let mut planner = planner::by_name("qp").unwrap();
    let mut plan = Plan::default();
    let tol = 1e-6;
    let mut worst = 0.0f64;
    for f in common::horizon_problems() {
        let p = &f.problem;
        let n = p.stages();
        planner.plan(p, &mut plan).unwrap_or_else(|e| panic!("{}: {e}", f.label()));
        let tag = f.label();
        assert_eq!(plan.status, PlanStatus::Converged, "{tag}");
        assert_eq!(plan.stages(), n, "{tag}");
        assert_eq!((plan.s[0], plan.v[0]), (p.s0, p.v0), "{tag}");
        let mut err = 0.0f64;
        for i in 0..n {
            err = err.max((p.a_min - plan.a[i]).max(0.0)).max((plan.a[i] - p.a_max).max(0.0));
            err = err.max((-plan.v[i]).max(0.0)).max((plan.v[i] - p.vehicle.v_max).max(0.0));
            if i + 1 < n {
                let s_next = plan.s[i] + plan.v[i] * p.dt + 0.5 * plan.a[i] * p.dt * p.dt;
                err = err.max((plan.s[i + 1] - s_next).abs()).max((plan.v[i + 1] - plan.v[i] - plan.a[i] * p.dt).abs());
            }
            if i >= 1 {
                let term = p.gap_term(i, plan.s[i], plan.v[i]);
                err = err.max(p.band.below(term)).max(p.band.above(term));
            }
            let need = plan.a[i] + p.vehicle.resistance(plan.v[i], p.grade[i]);
            assert!((plan.u[i] - plan.b[i] - need).abs() < 1e-9, "{tag}: dynamics at {i}");
        }
        assert!(err <= tol, "{tag}: constraint violation {err:.3e}");
        assert!(plan.objective.is_finite());
        worst = worst.max(err);
    }
    eprintln!("{} fixtures solved by the QP; worst constraint violation {worst:.2e}", common::horizon_problems().len());
}
