//! Time per stage against the horizon: record the SQP closed loop's problems at each N (truck
//! or sedan, HWFET from START, steep road; its step time is printed too), solve them with
//! each planner warm as in the closed loop, print the median per plan and per stage, the
//! iterations, QPs, statuses and the plans' KKT residuals (median and largest).
//! cargo run --release --example horizon_scaling -- [truck|sedan] [START] [STEPS] [N,N,...]
//! PLANNERS=qp,sqp selects the planners (qp-ipm, sqp-ipm: every QP on Clarabel), REPEAT=k times each problem k times (least kept), TERMINAL_COST=none (or another name) replaces the sqp
//! preset's terminal cost in the recorded problems; with ECOTRAJ_SQP_TRACE=1 the SQP logs every plan
//! and every active-set correction pass. Instructions, repeatable on a loaded machine:
//! valgrind --tool=callgrind --toggle-collect='*warm_plans*' target/release/examples/horizon_scaling ...
//! (the warm plans alone: the first, cold one is left out)
use eco_core::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let veh = Vehicle::preset(args.get(1).map(String::as_str).unwrap_or("truck")).unwrap();
    let start: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(12.0);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(30);
    let horizons: Vec<usize> = args
        .get(4)
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|| vec![20, 50, 100, 200, 500, 1000]);
    let terminal_cost = match std::env::var("TERMINAL_COST") {
        Ok(name) => eco_core::terminal_cost::parse_terminal_cost(&name).unwrap(),
        Err(_) => settings::preset("sqp").unwrap().terminal_cost,
    };
    let cycle = Cycle::standard("HWFET").unwrap();
    for &n in &horizons {
        let cfg = SimConfig {
            window: Some((start, start + steps as f64 * 0.1)),
            horizon: n as f64 * 0.1,
            record_problems_every: 1,
            controller: settings::ControllerSettings { terminal_cost, ..settings::preset("sqp").unwrap() },
            ..Default::default()
        };
        let mut rec = SqpPlanner::new(SqpSettings::default()).unwrap();
        let run = simulate(&veh, &Road::steep(), &cycle, &cfg, &mut rec).unwrap();
        // The recording run is the SQP's own closed loop: its step times (the plan, and any
        // emergency re-plan) next to the planners' times on its problems below.
        let steps = SolveStats::from_samples(&run.trajectory.solve_ms);
        println!("N {n:>5} closed loop (sqp, recording): step p50 {:.3} ms", steps.p50);
        let problems = run.problems;
        let only = std::env::var("PLANNERS").unwrap_or_else(|_| "qp,sqp".into());
        for name in only.split(',') {
            if std::env::var_os("ECOTRAJ_SQP_TRACE").is_some() {
                eprintln!("=== solving with {name}");
            }
            // Each problem's time is its least over REPEAT passes of the whole sequence (a
            // fresh planner each, so every pass is warm-started alike): on a shared machine
            // the least time is the one without preemption.
            let repeat: usize = std::env::var("REPEAT").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
            let mut times = vec![f64::INFINITY; problems.len()];
            let (mut its, mut qps, mut ipm, mut with_qp) = (0u32, 0u32, 0u32, 0u32);
            let mut kkts = Vec::with_capacity(problems.len());
            let mut statuses = std::collections::BTreeMap::new();
            for pass in 0..repeat {
                let plans = solve_sequence(name, &problems, &mut times);
                if pass == 0 {
                    for plan in plans {
                        its += plan.iterations;
                        qps += plan.qp_solves;
                        with_qp += u32::from(plan.qp_solves > 0);
                        ipm += plan.qp_iterations;
                        kkts.push(plan.kkt_residual);
                        *statuses.entry(format!("{:?}", plan.status)).or_insert(0) += 1;
                    }
                }
            }
            let s = SolveStats::from_samples(&times);
            let kkt = SolveStats::from_samples(&kkts);
            let (kkt_p50, kkt_max) = (kkt.p50, kkt.max);
            let k = problems.len() as f64;
            println!(
                "N {n:>5} {name:>4}: p50 {:8.3} ms  {:6.2} us/stage (mean {:.3}, p95 {:.3} ms) | {:.2} it/plan {:.2} QPs/plan ({with_qp} plans) {:.1} IPM/QP | KKT p50 {kkt_p50:.1e} max {kkt_max:.1e} | {:?}",
                s.p50,
                s.p50 * 1e3 / n as f64,
                s.mean,
                s.p95,
                its as f64 / k,
                qps as f64 / k,
                ipm as f64 / qps.max(1) as f64,
                statuses
            );
        }
    }
}

/// Solves the sequence with a fresh planner, warm from plan to plan; keeps each problem's
/// least time in `times`. The first, cold plan is solved in `cold_plan`, so that `valgrind
/// --tool=callgrind --toggle-collect='*warm_plans*'` counts the warm plans alone.
fn solve_sequence(name: &str, problems: &[HorizonProblem], times: &mut [f64]) -> Vec<Plan> {
    let mut p = make_planner(name);
    let mut plan = Plan::default();
    let mut plans = Vec::with_capacity(problems.len());
    cold_plan(p.as_mut(), &problems[0], &mut plan, &mut times[0]);
    plans.push(plan.clone());
    warm_plans(p.as_mut(), &problems[1..], &mut plan, &mut times[1..], &mut plans);
    plans
}

/// `qp` and `sqp` as the closed loop runs them; `qp-ipm` and `sqp-ipm` solve every QP on
/// Clarabel (no active-set warm start, no Newton steps), to show what Clarabel's growing
/// iteration count costs.
fn make_planner(name: &str) -> Box<dyn Planner> {
    match name {
        "qp-ipm" => {
            Box::new(QpPlanner::new(QpSettings { active_set_warm_start: false, ..Default::default() }).unwrap())
        }
        "sqp-ipm" => Box::new(SqpPlanner::new(SqpSettings { active_set_newton: false, ..Default::default() }).unwrap()),
        _ => planner::by_name(name).unwrap(),
    }
}

#[inline(never)]
fn cold_plan(p: &mut dyn Planner, prob: &HorizonProblem, plan: &mut Plan, time: &mut f64) {
    let t = Instant::now();
    p.plan(prob, plan).unwrap();
    *time = time.min(t.elapsed().as_secs_f64() * 1e3);
}

#[inline(never)]
fn warm_plans(
    p: &mut dyn Planner,
    problems: &[HorizonProblem],
    plan: &mut Plan,
    times: &mut [f64],
    plans: &mut Vec<Plan>,
) {
    for (k, prob) in problems.iter().enumerate() {
        let t = Instant::now();
        p.plan(prob, plan).unwrap();
        times[k] = times[k].min(t.elapsed().as_secs_f64() * 1e3);
        plans.push(plan.clone());
    }
}
