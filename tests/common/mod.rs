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
