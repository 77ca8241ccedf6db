//! Solve a recorded closed-loop sequence of horizon problems with SQP variants, side by side.
//! cargo run --release --example sqp_profile -- [truck|sedan] [N]
use eco_core::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let veh = Vehicle::preset(args.get(1).map(String::as_str).unwrap_or("truck")).unwrap();
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let cycle = Cycle::standard("HWFET").unwrap();
    let cfg = SimConfig {
        window: Some((100.0, 100.0 + std::env::var("SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60.0))),
        horizon: n as f64 * 0.1,
        record_problems_every: 1,
        controller: settings::preset("sqp").unwrap(),
        ..Default::default()
    };
    let mut rec = SqpPlanner::new(SqpSettings::default()).unwrap();
    let problems = simulate(&veh, &Road::steep(), &cycle, &cfg, &mut rec).unwrap().problems;
    let variants: Vec<(&str, SqpSettings)> = vec![
        ("default", SqpSettings::default()),
        ("qp only", SqpSettings { active_set_newton: false, ..Default::default() }),
        (
            "tol1e-8",
            SqpSettings { clarabel: ClarabelSettings { tolerance: 1e-8, ..Default::default() }, ..Default::default() },
        ),
        (
            "tol1e-8 noref",
            SqpSettings {
                clarabel: ClarabelSettings { tolerance: 1e-8, iterative_refinement: false, ..Default::default() },
                ..Default::default()
            },
        ),
        (
            "tol1e-9 noref",
            SqpSettings {
                clarabel: ClarabelSettings { tolerance: 1e-9, iterative_refinement: false, ..Default::default() },
                ..Default::default()
            },
        ),
    ];
    if let Ok(only) = std::env::var("VARIANT") {
        let (_, st) = variants.iter().find(|(n, _)| *n == only).expect("unknown variant");
        let (qps, ipm) = solve_sequence(&problems, *st);
        println!("{only}: {qps} QPs, {ipm} IPM iterations over {} problems", problems.len());
        return;
    }
    for round in 0..2 {
        for (name, st) in &variants {
            let mut p = SqpPlanner::new(*st).unwrap();
            let mut plan = Plan::default();
            let mut times = Vec::new();
            let (mut its, mut qps, mut ipm, mut worst_kkt, mut notconv) = (0u32, 0u32, 0u32, 0.0f64, 0);
            for prob in &problems {
                let t = Instant::now();
                p.plan(prob, &mut plan).unwrap();
                times.push(t.elapsed().as_secs_f64() * 1e3);
                its += plan.iterations;
                qps += plan.qp_solves;
                ipm += plan.qp_iterations;
                worst_kkt = worst_kkt.max(plan.kkt_residual);
                if plan.status != PlanStatus::Converged {
                    notconv += 1;
                }
            }
            let s = SolveStats::from_samples(&times[1..]);
            println!("round {round} {name:>16}: p50 {:.3} ms p99 {:.3} max {:.3} | {:.2} iterations/plan, {:.2} QPs/plan, {:.1} IPM it/QP, worst kkt {:.1e}, not converged {notconv}",
                s.p50, s.p99, s.max, its as f64 / problems.len() as f64, qps as f64 / problems.len() as f64,
                ipm as f64 / qps.max(1) as f64, worst_kkt);
        }
    }
}

#[inline(never)]
fn solve_sequence(problems: &[HorizonProblem], st: SqpSettings) -> (u32, u32) {
    let mut p = SqpPlanner::new(st).unwrap();
    let mut plan = Plan::default();
    let (mut qps, mut ipm) = (0, 0);
    for prob in problems {
        p.plan(prob, &mut plan).unwrap();
        qps += plan.qp_solves;
        ipm += plan.qp_iterations;
    }
    (qps, ipm)
}
