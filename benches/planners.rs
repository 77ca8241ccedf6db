//! Solve-latency benchmarks (criterion): planner solves on horizon problems recorded from
//! closed loops at N = 20 .. 1000, the closed-loop step, and the fuel model.
//!
//!     cargo bench --bench planners                 # everything
//!     cargo bench --bench planners -- solve/qp     # one group
//!     cargo bench --bench planners -- --quick      # a fast smoke run
//!
//! Inputs are fixed: the problems are recorded in the set-up from SQP closed loops on HWFET
//! (from 100 s, steep road, truck and sedan) with the `sqp` preset's weights and band, so
//! that every planner sees the same problems and fuel is in their objective. Each planner
//! solves the recorded sequence in order with one planner object, warm as in the closed
//! loop (reset at the start of each pass over the sequence, outside the timing). The set-up
//! pass prints, per planner and N, the QPs a plan and Clarabel's interior-point iterations a
//! QP (on stderr), so that the time per stage can be read against the iteration count.
//!
//! Time: about 4 s a benchmark (1 s warm-up, 3 s measured), 10 samples from N = 500; the
//! whole run takes a few minutes on a 2-core machine.
//!
//! Adding a planner is one entry in `PLANNERS`: the two planners as shipped (`qp`, `sqp`, with
//! their active-set warm start and Newton steps) and each with every plan solved by Clarabel
//! (`qp-clarabel`, `sqp-qp-only`), so that the gain of the active-set path is measured here.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use eco_core::*;

/// How to build a planner to benchmark.
type MakePlanner = fn() -> Box<dyn Planner>;

/// The planners benchmarked: a name and how to build one.
const PLANNERS: &[(&str, MakePlanner)] = &[
    ("qp", || planner::by_name("qp").unwrap()),
    ("qp-clarabel", || {
        Box::new(QpPlanner::new(QpSettings { active_set_warm_start: false, ..Default::default() }).unwrap())
    }),
    ("sqp", || planner::by_name("sqp").unwrap()),
    ("sqp-qp-only", || {
        Box::new(SqpPlanner::new(SqpSettings { active_set_newton: false, ..Default::default() }).unwrap())
    }),
];

/// Horizon lengths N and how many consecutive closed-loop problems to record at each.
const HORIZONS: &[(usize, usize)] = &[(20, 200), (50, 200), (100, 200), (200, 150), (500, 60), (1000, 40)];

const DT: f64 = 0.1;
const START: f64 = 100.0;

fn vehicles() -> [Vehicle; 2] {
    [Vehicle::truck(), Vehicle::sedan()]
}

fn config(stages: usize, steps: usize, record: bool) -> SimConfig {
    SimConfig {
        controller: settings::preset("sqp").unwrap(),
        horizon: stages as f64 * DT,
        window: Some((START, START + steps as f64 * DT)),
        record_problems_every: usize::from(record),
        ..Default::default()
    }
}

/// `steps` consecutive horizon problems of N = `stages` from an SQP closed loop.
fn record(vehicle: &Vehicle, stages: usize, steps: usize) -> Vec<HorizonProblem> {
    let cycle = Cycle::standard("HWFET").unwrap();
    let mut sqp = planner::by_name("sqp").unwrap();
    let r = simulate(vehicle, &Road::steep(), &cycle, &config(stages, steps, true), sqp.as_mut()).unwrap();
    assert_eq!(r.problems.len(), steps);
    assert!(r.problems.iter().all(|p| p.stages() == stages));
    r.problems
}

fn solves(c: &mut Criterion) {
    let recorded: Vec<(String, usize, Vec<HorizonProblem>)> = vehicles()
        .iter()
        .flat_map(|v| HORIZONS.iter().map(move |&(n, steps)| (v.name.clone(), n, record(v, n, steps))))
        .collect();
    for &(name, make) in PLANNERS {
        let mut group = c.benchmark_group(format!("solve/{name}"));
        group.throughput(Throughput::Elements(1));
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(3));
        for (vehicle, n, problems) in &recorded {
            group.sample_size(if *n >= 500 { 10 } else { 30 });
            // One pass outside the timing builds the solver, checks the plans and counts the
            // iterations (criterion calls the routine below once per sample: keep it lean).
            let mut planner = make();
            let mut plan = Plan::with_stages(*n);
            let (mut outer, mut qps, mut ipm) = (0u64, 0u64, 0u64);
            for p in problems {
                planner.plan(p, &mut plan).unwrap();
                assert!(plan.status.is_usable(), "{name} failed on a recorded problem");
                outer += u64::from(plan.iterations);
                qps += u64::from(plan.qp_solves);
                ipm += u64::from(plan.qp_iterations);
            }
            let k = problems.len() as f64;
            eprintln!(
                "solve/{name}/{vehicle}/{n}: {:.2} iterations, {:.2} QPs a plan, {:.1} Clarabel iterations a QP over {k} problems",
                outer as f64 / k,
                qps as f64 / k,
                ipm as f64 / qps.max(1) as f64,
            );
            planner.reset();
            let mut k = 0;
            group.bench_with_input(BenchmarkId::new(vehicle.as_str(), n), problems, |b, problems| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        if k == problems.len() {
                            k = 0;
                            planner.reset();
                        }
                        let started = Instant::now();
                        planner.plan(black_box(&problems[k]), &mut plan).unwrap();
                        total += started.elapsed();
                        black_box(plan.a[0]);
                        k += 1;
                    }
                    total
                });
            });
        }
        group.finish();
    }
}

/// The closed-loop step: predict, set the grade, plan, execute, account (100 steps a run).
fn closed_loop(c: &mut Criterion) {
    const STEPS: usize = 100;
    let cycle = Cycle::standard("HWFET").unwrap();
    let road = Road::steep();
    for &(name, make) in PLANNERS {
        let mut group = c.benchmark_group(format!("closed_loop/{name}"));
        group.throughput(Throughput::Elements(STEPS as u64));
        group.sample_size(10);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(4));
        for vehicle in vehicles() {
            for n in [50, 100] {
                let cfg = config(n, STEPS, false);
                let mut planner = make();
                group.bench_function(BenchmarkId::new(format!("{}/100-steps", vehicle.name), n), |b| {
                    b.iter(|| {
                        simulate(&vehicle, &road, &cycle, black_box(&cfg), planner.as_mut()).unwrap().ego.travel.fuel_ml
                    })
                });
            }
        }
        group.finish();
    }
}

/// The fuel polynomial, its gradient and Hessian over a fixed grid of 1000 (v, u) points.
fn fuel_model(c: &mut Criterion) {
    let points: Vec<(f64, f64)> = (0..1000).map(|k| (0.03 * k as f64, (k % 37) as f64 * 0.05)).collect();
    let mut group = c.benchmark_group("fuel");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    for vehicle in vehicles() {
        let m = vehicle.fuel;
        group.bench_function(BenchmarkId::new("rate", &vehicle.name), |b| {
            b.iter(|| black_box(&points).iter().map(|&(v, u)| m.rate(v, u)).sum::<f64>())
        });
        group.bench_function(BenchmarkId::new("floored_rate", &vehicle.name), |b| {
            b.iter(|| black_box(&points).iter().map(|&(v, u)| m.floored_rate(v, u)).sum::<f64>())
        });
        group.bench_function(BenchmarkId::new("gradient", &vehicle.name), |b| {
            b.iter(|| {
                black_box(&points).iter().fold(0.0, |acc, &(v, u)| {
                    let g = m.gradient(v, u);
                    acc + g.dv + g.du
                })
            })
        });
        group.bench_function(BenchmarkId::new("hessian", &vehicle.name), |b| {
            b.iter(|| {
                black_box(&points).iter().fold(0.0, |acc, &(v, u)| {
                    let h = m.hessian(v, u);
                    acc + h.vv + h.vu + h.uu
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, solves, closed_loop, fuel_model);
criterion_main!(benches);
