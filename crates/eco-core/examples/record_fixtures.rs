//! Records horizon problems from QP closed loops into `tests/fixtures/horizon_problems.json`,
//! the fixtures on which the planners (SQP, the NLP reference) are tested and benchmarked.
//!
//! Runs: truck and sedan x flat and steep x N = 50 and 100 (H = 5 s, 10 s) x two windows,
//! NYCC 70..290 s (stop and go) and HWFET 100..320 s (highway speeds over the hills). The
//! problems carry the `sqp` preset's weights and band (w = 0.1, 5, 10; 10..110 m), so that
//! fuel is in their objective; the QP planner drives the loop (it ignores w3). Every step is
//! recorded and 16 problems a run are kept, deterministically: 4 evenly spaced, 4 nearest a
//! stop (lowest current or final predicted leader speed), 4 on the steepest grades (on a flat
//! road: the hardest leader braking), 4 where the gap term is nearest d_min.
//!
//!     cargo run --release -p eco-core --example record_fixtures [-- OUT.json]
//!
//! With `--softened [OUT.json]` it records `tests/fixtures/softened_long_horizon.json`
//! instead: the problems of SQP closed loops at long horizons on which the SQP failed when
//! Clarabel stopped at 100 iterations a QP (the leader, extrapolated at its acceleration,
//! pulls away far beyond v_max and the softened band is hundreds of metres over d_max).

use std::collections::BTreeSet;

use eco_core::*;
use serde::Serialize;

/// One recorded problem with where it came from.
#[derive(Serialize)]
struct Fixture {
    vehicle: String,
    road: String,
    cycle: String,
    /// Closed-loop step (0-based from the window start) and its cycle time (s).
    step: usize,
    time_s: f64,
    /// Why it was picked: `even`, `stop`, `hill`, `braking` or `gap`.
    kind: &'static str,
    problem: HorizonProblem,
}

#[derive(Serialize)]
struct FixtureFile {
    about: &'static str,
    generator: &'static str,
    settings_preset: &'static str,
    driving_planner: &'static str,
    problems: Vec<Fixture>,
}

const PER_KIND: usize = 4;
/// Picked problems are at least this many steps apart within a run.
const MIN_SEPARATION: usize = 50;

/// Picks up to `PER_KIND` steps in the order of `score` (highest first), away from `taken`.
fn pick(scores: &[f64], taken: &mut BTreeSet<usize>) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let mut out = Vec::new();
    for k in order {
        if out.len() == PER_KIND {
            break;
        }
        if taken.iter().all(|&t| t.abs_diff(k) >= MIN_SEPARATION) {
            taken.insert(k);
            out.push(k);
        }
    }
    out
}

fn record(vehicle: &Vehicle, road: &Road, cycle: &str, window: (f64, f64), horizon: f64) -> Vec<Fixture> {
    let cyc = Cycle::standard(cycle).unwrap();
    let cfg = SimConfig {
        controller: settings::preset("sqp").unwrap(),
        horizon,
        window: Some(window),
        record_problems_every: 1,
        ..Default::default()
    };
    let mut planner = planner::by_name("qp").unwrap();
    let r = simulate(vehicle, road, &cyc, &cfg, planner.as_mut()).unwrap();
    assert_eq!(r.ego.planner_failures, 0);
    let probs = &r.problems;
    let steps = probs.len();
    let mut taken = BTreeSet::new();
    let mut chosen: Vec<(usize, &'static str)> = Vec::new();

    // Evenly spaced, starting a little into the run.
    for j in 0..PER_KIND {
        let k = (steps * (2 * j + 1)) / (2 * PER_KIND);
        taken.insert(k);
        chosen.push((k, "even"));
    }
    // Near a stop: the leader slow now or predicted to stop within the horizon, the ego moving.
    let stop: Vec<f64> = probs
        .iter()
        .map(|p| {
            let vl_end = *p.leader_v.last().unwrap();
            if p.v0 < 0.05 && p.leader_v[0] < 0.05 {
                f64::NEG_INFINITY // standing: nothing to plan
            } else {
                -(p.leader_v[0].min(vl_end) + 0.1 * p.v0)
            }
        })
        .collect();
    chosen.extend(pick(&stop, &mut taken).into_iter().map(|k| (k, "stop")));
    // Hills (the largest grade over the horizon) or, on a flat road, the hardest braking.
    let flat = probs.iter().all(|p| p.grade.iter().all(|&g| g == 0.0));
    if flat {
        let braking: Vec<f64> = probs.iter().map(|p| p.leader_v[0] - p.leader_v[1]).collect();
        chosen.extend(pick(&braking, &mut taken).into_iter().map(|k| (k, "braking")));
    } else {
        let hill: Vec<f64> = probs.iter().map(|p| p.grade.iter().map(|g| g.abs()).fold(0.0, f64::max)).collect();
        chosen.extend(pick(&hill, &mut taken).into_iter().map(|k| (k, "hill")));
    }
    // The gap term nearest d_min at the current state.
    let gap: Vec<f64> = probs.iter().map(|p| -(p.gap_term(0, p.s0, p.v0) - p.band.d_min).abs()).collect();
    chosen.extend(pick(&gap, &mut taken).into_iter().map(|k| (k, "gap")));

    chosen.sort();
    chosen
        .into_iter()
        .map(|(k, kind)| Fixture {
            vehicle: vehicle.name.clone(),
            road: road.name().to_string(),
            cycle: cycle.to_string(),
            step: k,
            time_s: r.trajectory.time[k],
            kind,
            problem: probs[k].clone(),
        })
        .collect()
}

/// (vehicle, cycle, horizon s, cycle time s): the first plan of each steep-road SQP closed
/// loop (the cycle's paper window) that failed with Clarabel's old 100-iteration limit.
const SOFTENED: [(&str, &str, f64, f64); 3] =
    [("truck", "NYCC", 20.0, 196.1), ("sedan", "NYCC", 50.0, 146.1), ("truck", "MANHATTAN", 50.0, 244.1)];

/// The SQP closed loop's problem at `time`: the loop runs from the window's start to it.
fn record_softened(vehicle: &str, cycle: &str, horizon: f64, time: f64) -> Fixture {
    let cyc = Cycle::standard(cycle).unwrap();
    let start = Cycle::paper_window(cycle).unwrap().0;
    let cfg = SimConfig {
        controller: settings::preset("sqp").unwrap(),
        horizon,
        window: Some((start, time + 0.05)),
        ..Default::default()
    };
    let steps = ((time - start) / cfg.dt).round() as usize;
    let cfg = SimConfig { record_problems_every: steps, ..cfg };
    let mut planner = planner::by_name("sqp").unwrap();
    let r = simulate(&Vehicle::preset(vehicle).unwrap(), &Road::steep(), &cyc, &cfg, planner.as_mut()).unwrap();
    assert!((r.trajectory.time[steps] - time).abs() < 1e-6, "step {steps} is at {}", r.trajectory.time[steps]);
    Fixture {
        vehicle: vehicle.to_string(),
        road: "steep".to_string(),
        cycle: cycle.to_string(),
        step: steps,
        time_s: time,
        kind: "softened",
        problem: r.problems.last().unwrap().clone(),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--softened") {
        let out = args.get(1).cloned().unwrap_or_else(|| {
            concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/softened_long_horizon.json").to_string()
        });
        let file = FixtureFile {
            about: "Softened long-horizon problems recorded from SQP closed loops on the steep road \
                    (see crates/eco-core/examples/record_fixtures.rs)",
            generator: "cargo run --release -p eco-core --example record_fixtures -- --softened",
            settings_preset: "sqp",
            driving_planner: "sqp",
            problems: SOFTENED.iter().map(|&(v, c, h, t)| record_softened(v, c, h, t)).collect(),
        };
        let json = serde_json::to_string(&file).unwrap();
        std::fs::write(&out, &json).unwrap_or_else(|e| panic!("{out}: {e}"));
        eprintln!("{} problems, {} bytes -> {out}", file.problems.len(), json.len());
        return;
    }
    let out = args.first().cloned().unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/horizon_problems.json").to_string()
    });
    let mut problems = Vec::new();
    for vehicle in [Vehicle::truck(), Vehicle::sedan()] {
        for road in [Road::flat(), Road::steep()] {
            for horizon in [5.0, 10.0] {
                let before = problems.len();
                for (cycle, window) in [("NYCC", (70.0, 290.0)), ("HWFET", (100.0, 320.0))] {
                    problems.extend(record(&vehicle, &road, cycle, window, horizon));
                }
                eprintln!(
                    "{} {} N = {}: {} problems",
                    vehicle.name,
                    road.name(),
                    (horizon / 0.1f64).round(),
                    problems.len() - before
                );
            }
        }
    }
    let file = FixtureFile {
        about: "Horizon problems recorded from QP closed loops (see crates/eco-core/examples/record_fixtures.rs)",
        generator: "cargo run --release -p eco-core --example record_fixtures",
        settings_preset: "sqp",
        driving_planner: "qp",
        problems,
    };
    let json = serde_json::to_string(&file).unwrap();
    std::fs::write(&out, &json).unwrap_or_else(|e| panic!("{out}: {e}"));
    eprintln!("{} problems, {} bytes -> {out}", file.problems.len(), json.len());
}
