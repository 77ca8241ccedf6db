//! Shared helpers of the integration tests: the recorded horizon-problem fixtures.
//!
//! `tests/fixtures/horizon_problems.json` holds problems recorded from QP closed loops by
//! `crates/eco-core/examples/record_fixtures.rs` (truck and sedan, flat and steep, N = 50 and
//! 100, the `sqp` preset's weights and band, so that w3 = 10). Use from a test file with
//! `mod common;` and e.g. `common::horizon_problems()` or `common::select("truck", "steep", 50)`.

#![allow(dead_code)]

use std::sync::OnceLock;

use eco_core::HorizonProblem;
use serde::Deserialize;

/// One recorded horizon problem and where it came from.
#[derive(Debug, Clone, Deserialize)]
pub struct Fixture {
    /// `truck` or `sedan`.
    pub vehicle: String,
    /// `flat` or `steep`.
    pub road: String,
    /// `NYCC` or `HWFET`.
    pub cycle: String,
    /// The closed-loop step (from the window start) and its cycle time (s).
    pub step: usize,
    pub time_s: f64,
    /// Why it was picked: `even`, `stop`, `hill`, `braking` or `gap`.
    pub kind: String,
    pub problem: HorizonProblem,
}

impl Fixture {
    /// Number of stages N.
    pub fn stages(&self) -> usize {
        self.problem.stages()
    }

    /// A short label for assertion messages.
    pub fn label(&self) -> String {
        format!("{} {} {} N={} step {} ({})", self.vehicle, self.road, self.cycle, self.stages(), self.step, self.kind)
    }
}

#[derive(Deserialize)]
struct FixtureFile {
    problems: Vec<Fixture>,
}

/// Path of the fixture file.
pub const HORIZON_PROBLEMS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/horizon_problems.json");

/// Every recorded problem, in file order (vehicle, road, N, cycle, step). Loaded once.
pub fn horizon_problems() -> &'static [Fixture] {
    static CACHE: OnceLock<Vec<Fixture>> = OnceLock::new();
    CACHE.get_or_init(|| {
        let text = std::fs::read_to_string(HORIZON_PROBLEMS).unwrap_or_else(|e| panic!("{HORIZON_PROBLEMS}: {e}"));
        let file: FixtureFile = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{HORIZON_PROBLEMS}: {e}"));
        file.problems
    })
}

/// The problems of one vehicle, road and horizon length N, in closed-loop order per cycle.
pub fn select(vehicle: &str, road: &str, stages: usize) -> Vec<&'static Fixture> {
    horizon_problems().iter().filter(|f| f.vehicle == vehicle && f.road == road && f.stages() == stages).collect()
}

/// The (vehicle, road, N) combinations in the file.
pub fn combinations() -> Vec<(String, String, usize)> {
    let mut out: Vec<(String, String, usize)> = Vec::new();
    for f in horizon_problems() {
        let key = (f.vehicle.clone(), f.road.clone(), f.stages());
        if !out.contains(&key) {
            out.push(key);
        }
    }
    out
}

/// The closed loops whose own problem sequences the SQP's warm start is judged on: solved
/// warm they must reach the cold optimum (tests/sqp.rs), and how many warm plans need no QP
/// is counted by `cargo bench -p eco-core --bench warm_start` (BENCHMARKS.md).
pub const WARM_START_LOOPS: &[&str] = &["hwfet-steep", "pulling-away", "coasting-tail"];

/// Every step's horizon problem of one of [`WARM_START_LOOPS`], recorded by an SQP loop:
/// - `hwfet-steep`: the truck on 30 s of HWFET (100..130 s) on the steep road, `sqp` preset:
///   cruising, climbs, coasting descents;
/// - `pulling-away`: the truck behind a leader that accelerates to 40 m/s (the truck's limit
///   is 27): from about 20 s the band cannot be kept and every plan is softened;
/// - `coasting-tail`: the truck at the start of HWFET (12..14 s) with a 20 s horizon (N = 200)
///   on the paper's problem (`paper-nlp`: no terminal condition), so that every plan ends by
///   coasting over its last ~70 stages.
pub fn warm_start_loop(name: &str) -> Vec<HorizonProblem> {
    use eco_core::{settings, simulate, Cycle, Road, SimConfig, SqpPlanner, SqpSettings, Vehicle};
    let (cycle, road, window, horizon, preset) = match name {
        "hwfet-steep" => (Cycle::standard("HWFET").unwrap(), Road::steep(), (100.0, 130.0), 5.0, "sqp"),
        "pulling-away" => (
            Cycle::new("pulling away", vec![0.0, 10.0, 17.0, 30.0], vec![26.0, 26.0, 40.0, 40.0]).unwrap(),
            Road::flat(),
            (0.0, 30.0),
            5.0,
            "sqp",
        ),
        "coasting-tail" => (Cycle::standard("HWFET").unwrap(), Road::steep(), (12.0, 14.0), 20.0, "paper-nlp"),
        _ => panic!("no warm-start loop `{name}` (known: {})", WARM_START_LOOPS.join(", ")),
    };
    let cfg = SimConfig {
        window: Some(window),
        horizon,
        record_problems_every: 1,
        controller: settings::preset(preset).unwrap(),
        ..Default::default()
    };
    let mut recorder = SqpPlanner::new(SqpSettings::default()).unwrap();
    simulate(&Vehicle::truck(), &road, &cycle, &cfg, &mut recorder).unwrap().problems
}
