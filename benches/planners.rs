//! Solve-latency benchmarks (criterion): planner solves on horizon problems recorded from
//! closed loops at N = 20 .. 1000, the closed-loop step, and the fuel model.
//!
//!     cargo bench --bench planners                 # everything
//!     cargo bench --bench planners -- solve/qp     # one group
//!     cargo bench --bench planners -- --quick      # a fast smoke run
//!
//! Inputs are fixed: the problems are recorded in the set-up from QP closed loops on HWFET
//! (from 100 s, steep road, truck and sedan) with the `sqp` preset's weights and band, so
//! that every planner sees the same problems and fuel is in their objective. Each planner
//! solves the recorded sequence in order with one planner object, warm as in the closed
//! loop (reset at the start of each pass over the sequence, outside the timing).
//!
//! Adding a planner is one entry in `PLANNERS` (it comes from `eco_core::planner::by_name`).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use eco_core::*;

/// The planners benchmarked on the recorded problems, by `planner::by_name` name.
const PLANNERS: &[&str] = &["qp"];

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

/// `steps` consecutive horizon problems of N = `stages` from a QP closed loop.
fn record(vehicle: &Vehicle, stages: usize, steps: usize) -> Vec<HorizonProblem> {
    let cycle = Cycle::standard("HWFET").unwrap();
    let mut qp = planner::by_name("qp").unwrap();
    let r = simulate(vehicle, &Road::steep(), &cycle, &config(stages, steps, true), qp.as_mut()).unwrap();
    assert_eq!(r.problems.len(), steps);
    assert!(r.problems.iter().all(|p| p.stages() == stages));
    r.problems
}

fn solves(c: &mut Criterion) {
    let recorded: Vec<(String, usize, Vec<HorizonProblem>)> = vehicles()
        .iter()
        .flat_map(|v| HORIZONS.iter().map(move |&(n, steps)| (v.name.clone(), n, record(v, n, steps))))
        .collect();
    for &name in PLANNERS {
        let mut group = c.benchmark_group(format!("solve/{name}"));
        group.throughput(Throughput::Elements(1));
        for (vehicle, n, problems) in &recorded {
            if *n >= 500 {
                group.sample_size(10);
            } else {
                group.sample_size(30);
            }
            group.bench_with_input(BenchmarkId::new(vehicle.as_str(), n), problems, |b, problems| {
                let mut planner = planner::by_name(name).unwrap();
                let mut plan = Plan::with_stages(*n);
                // One pass outside the timing builds the solver and checks the plans.
                for p in problems {
                    planner.plan(p, &mut plan).unwrap();
                    assert!(plan.status.is_usable(), "{name} failed on a recorded problem");
                }
                planner.reset();
                let mut k = 0;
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
    for &name in PLANNERS {
        let mut group = c.benchmark_group(format!("closed_loop/{name}"));
        group.throughput(Throughput::Elements(STEPS as u64));
        group.sample_size(20);
        for vehicle in vehicles() {
            for n in [50, 100] {
                let cfg = config(n, STEPS, false);
                let mut planner = planner::by_name(name).unwrap();
                group.bench_function(BenchmarkId::new(format!("{}/100-steps", vehicle.name), n), |b| {
                    b.iter(|| simulate(&vehicle, &road, &cycle, black_box(&cfg), planner.as_mut()).unwrap().ego.fuel_ml)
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
