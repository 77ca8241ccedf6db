//! The SQP planner on recorded horizon problems and in closed loop.
//!
//! On the recorded problems (truck and sedan, flat and steep, N = 50 and 100) each plan must
//! be fully converged: the planner's KKT residual at most 1e-6, and the constraints of the
//! horizon problem checked here independently, from the returned trajectory, to 1e-6. In
//! closed loop the SQP must keep the band, never fail, and use less fuel than the QP.

mod common;

use eco_core::*;

const TOL: f64 = 1e-6;

/// Worst violation of the horizon problem's constraints by a plan (m, m/s, m/s^2).
fn worst_violation(p: &HorizonProblem, plan: &Plan) -> (f64, &'static str) {
    let n = p.stages();
    let dt = p.dt;
    let mut worst = (0.0f64, "none");
    let mut check = |value: f64, what: &'static str| {
        if value > worst.0 {
            worst = (value, what);
        }
    };
    check((plan.s[0] - p.s0).abs(), "initial position");
    check((plan.v[0] - p.v0).abs(), "initial speed");
    for i in 0..n {
        if i + 1 < n {
            check(
                (plan.s[i + 1] - plan.s[i] - plan.v[i] * dt - 0.5 * plan.a[i] * dt * dt).abs(),
                "position kinematics",
            );
            check((plan.v[i + 1] - plan.v[i] - plan.a[i] * dt).abs(), "speed kinematics");
        }
        let r = p.vehicle.resistance(plan.v[i], p.grade[i]);
        check((plan.u[i] - plan.b[i] - r - plan.a[i]).abs(), "dynamics");
        check(-plan.v[i], "v >= 0");
        check(plan.v[i] - p.vehicle.v_max, "v <= v_max");
        check(p.a_min - plan.a[i], "a >= a_min");
        check(plan.a[i] - p.a_max, "a <= a_max");
        check(-plan.u[i], "u >= 0");
        check(plan.u[i] - p.vehicle.u_max, "u <= u_max");
        check(-plan.b[i], "b >= 0");
        check(plan.b[i] - p.vehicle.b_max, "b <= b_max");
        if i > 0 {
            let term = p.gap_term(i, plan.s[i], plan.v[i]);
            check(p.band.below(term), "gap above d_min");
            check(p.band.above(term), "gap below d_max");
        }
    }
    worst
}

#[test]
fn sqp_converges_on_every_recorded_problem() {
    let fixtures = common::horizon_problems();
    assert!(fixtures.len() >= 200, "only {} fixtures", fixtures.len());
    let mut worst_kkt = 0.0f64;
    let mut iterations = 0u32;
    for f in fixtures {
        // Cold, as a planner meeting this problem first: the hardest case for the SQP.
        let mut planner = SqpPlanner::new(SqpSettings::default()).unwrap();
        let mut plan = Plan::default();
        planner.plan(&f.problem, &mut plan).unwrap();
        let tag = f.label();
        assert!(
            matches!(plan.status, PlanStatus::Converged | PlanStatus::InfeasibleSoftened),
            "{tag}: status {:?} after {} iterations, KKT {:.2e}",
            plan.status,
            plan.iterations,
            plan.kkt_residual
        );
        assert!(plan.kkt_residual <= TOL, "{tag}: KKT residual {:.3e}", plan.kkt_residual);
        let (v, what) = worst_violation(&f.problem, &plan);
        if plan.status == PlanStatus::Converged {
            assert!(v <= TOL, "{tag}: {what} violated by {v:.3e}");
        } else {
            // Softened: only the gap band may be violated, and it is reported.
            assert!(what.starts_with("gap") || v <= TOL, "{tag}: {what} violated by {v:.3e}");
            assert!(
                (plan.gap_violation.max(plan.gap_excess) - v).abs() <= TOL || v <= TOL,
                "{tag}: violation misreported"
            );
        }
        worst_kkt = worst_kkt.max(plan.kkt_residual);
        iterations += plan.iterations;
    }
    eprintln!(
        "{} problems: worst KKT {worst_kkt:.2e}, {:.2} SQP iterations a problem (cold)",
        fixtures.len(),
        iterations as f64 / fixtures.len() as f64
    );
}

#[test]
fn sqp_plan_is_no_worse_than_the_qp_plan_on_the_same_problem() {
    // The QP's plan, completed with the dynamics, is a feasible point of the SQP's problem
    // whenever its traction and brake stay within bounds: the SQP optimum can only be lower.
    let mut compared = 0;
    for f in common::horizon_problems().iter().step_by(7) {
        let p = &f.problem;
        let mut sqp = SqpPlanner::new(SqpSettings::default()).unwrap();
        let mut qp = QpPlanner::new(QpSettings::default()).unwrap();
        let (mut a, mut b) = (Plan::default(), Plan::default());
        sqp.plan(p, &mut a).unwrap();
        qp.plan(p, &mut b).unwrap();
        let feasible = worst_violation(p, &b).0 <= TOL;
        if feasible && a.status == PlanStatus::Converged {
            assert!(
                a.objective <= b.objective + 1e-6 * b.objective.abs(),
                "{}: sqp {} > qp {}",
                f.label(),
                a.objective,
                b.objective
            );
            compared += 1;
        }
    }
    assert!(compared >= 10, "only {compared} comparable problems");
}

fn closed_loop(vehicle: &Vehicle, road: &Road, cycle: &str, window: (f64, f64), planner: &str) -> SimResult {
    let cycle = Cycle::standard(cycle).unwrap();
    let preset = if planner == "qp" { "qp" } else { "sqp" };
    let cfg = SimConfig { controller: settings::preset(preset).unwrap(), window: Some(window), ..Default::default() };
    let mut p = planner::by_name(planner).unwrap();
    simulate(vehicle, road, &cycle, &cfg, p.as_mut()).unwrap()
}

#[test]
fn sqp_closed_loop_keeps_the_band_and_saves_fuel_over_the_qp() {
    for (vehicle, road, cycle, window) in [
        (Vehicle::truck(), Road::steep(), "HWFET", (300.0, 390.0)),
        (Vehicle::sedan(), Road::rolling(), "NYCC", (100.0, 190.0)),
    ] {
        let sqp = closed_loop(&vehicle, &road, cycle, window, "sqp");
        let qp = closed_loop(&vehicle, &road, cycle, window, "qp");
        let tag = format!("{} {} {}", vehicle.name, road.name(), cycle);
        let m = &sqp.ego;
        assert_eq!(m.planner_failures, 0, "{tag}: failures");
        assert_eq!(m.acc_violations, 0, "{tag}: {} violations, worst {} m", m.acc_violations, m.max_acc_violation_m);
        assert_eq!(m.iteration_limit_plans, 0, "{tag}: plans at the iteration limit");
        assert!(m.kkt_residual_max <= TOL, "{tag}: KKT {:.2e}", m.kkt_residual_max);
        assert!(m.max_jerk_m_s3 <= 1.0 + 1e-9, "{tag}: jerk {}", m.max_jerk_m_s3);
        assert!(
            m.travel.l_per_100km < qp.ego.travel.l_per_100km,
            "{tag}: sqp {:.4} L/100km, qp {:.4}",
            m.travel.l_per_100km,
            qp.ego.travel.l_per_100km
        );
        eprintln!(
            "{tag}: sqp {:.4} L/100km, qp {:.4}, leader {:.4}; {:.2} QPs a step",
            m.travel.l_per_100km, qp.ego.travel.l_per_100km, sqp.leader.travel.l_per_100km, m.iterations_mean
        );
    }
}

/// Solves a closed loop's problems in order with one warm SQP planner (as in the loop: most
/// plans end in active-set Newton steps from the previous plan's active set) and each again
/// with a fresh one (cold: QPs from a constant-speed guess). The two must reach the same
/// optimum (status, objective within 1e-6 relative, speeds within 1e-4 m/s), or the warm path
/// stopped short or at another point (as it once did on coasting stages, with traction and
/// brake both 1e-5 above zero); `check` sees each step's warm and cold plans.
fn warm_plans_reach_the_cold_optimum(problems: &[HorizonProblem], mut check: impl FnMut(usize, &Plan, &Plan)) {
    let mut warm = SqpPlanner::new(SqpSettings::default()).unwrap();
    let (mut a, mut b) = (Plan::default(), Plan::default());
    let (mut worst, mut worst_v) = (0.0f64, 0.0f64);
    for (k, p) in problems.iter().enumerate() {
        warm.plan(p, &mut a).unwrap();
        SqpPlanner::new(SqpSettings::default()).unwrap().plan(p, &mut b).unwrap();
        assert_eq!(a.status, b.status, "step {k}");
        let rel = (a.objective - b.objective).abs() / b.objective.abs();
        assert!(rel <= 1e-6, "step {k}: warm {} cold {} ({rel:.2e})", a.objective, b.objective);
        let dv = a.v.iter().zip(&b.v).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(dv <= 1e-4, "step {k}: warm and cold speeds differ by {dv:.2e} m/s");
        check(k, &a, &b);
        (worst, worst_v) = (worst.max(rel), worst_v.max(dv));
    }
    eprintln!("{} steps: objectives within {worst:.2e}, speeds within {worst_v:.2e} m/s", problems.len());
}

#[test]
fn warm_started_plans_reach_the_cold_optimum() {
    // Cruising, climbs and coasting descents: every plan converged.
    warm_plans_reach_the_cold_optimum(&common::warm_start_loop("hwfet-steep"), |k, a, b| {
        assert_eq!(a.status, PlanStatus::Converged, "step {k}");
        assert!(b.qp_solves >= 1, "step {k}: a cold plan starts with a QP");
    });
}

#[test]
fn a_leader_pulling_away_is_planned_softened_from_the_previous_softened_plan() {
    // From about 20 s every plan is softened. After the first, each warm plan starts on the
    // softened problem with the previous plan's active set (how many need no QP is counted by
    // benches/warm_start.rs); it must reach the optimum of a cold planner, which first proves
    // the hard problem infeasible and then solves the softened one by QPs.
    let mut softened = 0;
    warm_plans_reach_the_cold_optimum(&common::warm_start_loop("pulling-away"), |k, a, b| {
        if a.status == PlanStatus::InfeasibleSoftened {
            assert!(b.qp_solves >= 2, "step {k}: a cold softened plan proves infeasibility first");
            softened += 1;
        }
    });
    assert!(softened >= 50, "only {softened} softened plans");
}

#[test]
fn a_coasting_tail_at_the_end_of_a_long_horizon_is_planned_warm_to_the_cold_optimum() {
    // Every plan ends by coasting over its last ~70 stages (no terminal cost), a tail that
    // stays at the end of the horizon from plan to plan instead of moving one stage earlier
    // with the rest. The warm plans start from the previous active set with that tail kept in
    // place and finish the traction rows' k1 V^2 remainder with chord steps. (On the default
    // preset the terminal stopping condition shapes the tail instead.)
    let problems = common::warm_start_loop("coasting-tail");
    assert_eq!(problems[0].stages(), 200);
    warm_plans_reach_the_cold_optimum(&problems, |k, a, _| {
        assert_eq!(a.status, PlanStatus::Converged, "step {k}");
        assert!(a.kkt_residual <= 1e-6, "step {k}: KKT {:.2e}", a.kkt_residual);
        let coasting = a.u.iter().rev().take_while(|&&u| u <= 1e-9).count();
        assert!(coasting >= 40, "step {k}: the plan coasts over its last {coasting} stages only");
    });
}

/// Counts the plans a closed loop asks for.
struct Counting(SqpPlanner, usize);

impl Planner for Counting {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn plan(&mut self, problem: &HorizonProblem, out: &mut Plan) -> eco_core::Result<()> {
        self.1 += 1;
        self.0.plan(problem, out)
    }
    fn reset(&mut self) {
        self.0.reset()
    }
}

#[test]
fn a_plan_cutting_d_min_far_ahead_without_braking_is_not_planned_again() {
    // The truck on HWFET from 12 s with a 100 s horizon: the leader's constant-acceleration
    // forecast runs away, and the softened plans cut d_min by metres some 20-40 s ahead while
    // braking at 0.7 m/s^2 at most. The comfort floor (-3 m/s^2) is not what breaks d_min, so
    // an emergency re-plan with the physical brake limit would return the same plan: the
    // closed loop must not ask for it (it did every step, and the planner then started the
    // next step warm from the emergency problem instead of the one executed).
    let cycle = Cycle::standard("HWFET").unwrap();
    let cfg = SimConfig {
        window: Some((12.0, 13.0)),
        horizon: 100.0,
        record_problems_every: 1,
        controller: settings::preset("sqp").unwrap(),
        ..Default::default()
    };
    let mut planner = Counting(SqpPlanner::new(SqpSettings::default()).unwrap(), 0);
    let r = simulate(&Vehicle::truck(), &Road::steep(), &cycle, &cfg, &mut planner).unwrap();
    let steps = r.trajectory.time.len();
    // The premise: the plans do cut d_min, off the floor.
    let mut fresh = SqpPlanner::new(SqpSettings::default()).unwrap();
    let mut out = Plan::default();
    let mut cutting = 0;
    for p in &r.problems {
        fresh.plan(p, &mut out).unwrap();
        assert!(out.a.iter().all(|&a| a > p.a_min + 1.0), "a plan brakes near the floor");
        cutting += usize::from(out.gap_violation > 1e-3);
    }
    assert!(cutting * 2 > steps, "only {cutting} of {steps} plans cut d_min");
    assert_eq!(planner.1, steps, "{} plans for {steps} steps", planner.1);
    assert_eq!(r.ego.emergency_steps, 0);
}
