//! Scoring a driven trace with an energy model the planner did not optimise.
//!
//! A [`Trace`] (time, speed, apparent acceleration, grade) goes in; a [`Score`] comes out:
//! the fuel rate of every step, its operating mode, the steps outside the model's range
//! (flagged and counted), the totals and the wheel work. The traction and brake of a step
//! follow from the vehicle's dynamics, u = max(0, a + R(v, theta)), as in the simulator.
//!
//! Scorers: [`PolynomialScorer`] (the planners' own fitted polynomial, floored at idle: the
//! simulator's accounting) and [`EngineMapScorer`] (BSFC map, full-load curve and gearbox,
//! with fuel cut-off on overrun, idle at standstill and a slipping clutch at launch). FASTSim
//! and SUMO's emission models are Python adapters (`ecotraj.scoring`) that return the same
//! per-step rates.

mod engine_map;
mod polynomial;
mod trace;

pub use engine_map::{EngineMapScorer, EngineMapSettings, GearChoice};
pub use polynomial::PolynomialScorer;
pub use trace::Trace;

use serde::{Deserialize, Serialize};

use crate::error::{EcoError, Result};
use crate::vehicle::Vehicle;

/// The scorers computed in Rust, by name.
pub const RUST_SCORERS: [&str; 2] = ["polynomial", "engine-map"];

/// What the engine does in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StepMode {
    /// The engine delivers the traction in a gear, within its map and full-load curve.
    Traction,
    /// The traction is delivered in the lowest gear with the clutch slipping (below the speed
    /// at which that gear turns the engine at its launch speed).
    ClutchSlip,
    /// No traction (wheel power <= 0) with the engine engaged: the engine map cuts the fuel.
    Overrun,
    /// No traction at standstill or with the clutch open: the engine idles.
    Idle,
    /// The traction asked for is above the engine's full-load torque in every gear (flagged).
    AboveFullLoad,
    /// The operating point lies outside the model's range (flagged).
    OutsideRange,
}

impl StepMode {
    /// Whether the step is flagged (the model was evaluated outside what it describes).
    pub fn is_flagged(self) -> bool {
        matches!(self, StepMode::AboveFullLoad | StepMode::OutsideRange)
    }
}

/// How many steps of a trace were in each [`StepMode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ModeCounts {
    /// Steps in [`StepMode::Traction`].
    pub traction: usize,
    /// Steps in [`StepMode::ClutchSlip`].
    pub clutch_slip: usize,
    /// Steps in [`StepMode::Overrun`].
    pub overrun: usize,
    /// Steps in [`StepMode::Idle`].
    pub idle: usize,
    /// Steps in [`StepMode::AboveFullLoad`] (flagged).
    pub above_full_load: usize,
    /// Steps in [`StepMode::OutsideRange`] (flagged).
    pub outside_range: usize,
}

impl ModeCounts {
    fn count(modes: &[StepMode]) -> Self {
        let mut c = ModeCounts::default();
        for m in modes {
            match m {
                StepMode::Traction => c.traction += 1,
                StepMode::ClutchSlip => c.clutch_slip += 1,
                StepMode::Overrun => c.overrun += 1,
                StepMode::Idle => c.idle += 1,
                StepMode::AboveFullLoad => c.above_full_load += 1,
                StepMode::OutsideRange => c.outside_range += 1,
            }
        }
        c
    }
}

/// A trace scored by one scorer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// The scorer's name.
    pub scorer: String,
    /// Fuel rate in each step (ml/s).
    pub rate_ml_s: Vec<f64>,
    /// Operating mode of each step.
    pub mode: Vec<StepMode>,
    /// Gear of each step, 1 = lowest; 0 where the scorer has no gear or none is engaged.
    pub gear: Vec<u8>,
    /// Fuel over the trace (ml): the sum of rate x step duration.
    pub fuel_ml: f64,
    /// Distance covered (m), the trace's.
    pub distance_m: f64,
    /// 100 fuel_ml / distance_m (L/100km).
    pub l_per_100km: f64,
    /// Steps whose mode is flagged.
    pub flagged_steps: usize,
    /// How many steps were in each mode.
    pub modes: ModeCounts,
    /// Work of the traction force at the wheels, sum of M u v dt (J).
    pub traction_work_j: f64,
    /// Work of the brakes, sum of M b v dt (J).
    pub brake_work_j: f64,
}

impl Score {
    /// Totals of per-step rates, modes and gears over `trace` driven by `vehicle`.
    pub fn from_steps(
        scorer: &str,
        vehicle: &Vehicle,
        trace: &Trace,
        rate_ml_s: Vec<f64>,
        mode: Vec<StepMode>,
        gear: Vec<u8>,
    ) -> Self {
        let (mut fuel, mut traction, mut brake) = (0.0, 0.0, 0.0);
        for (k, dt) in trace.durations().enumerate() {
            fuel += rate_ml_s[k] * dt;
            let (u, b) = vehicle.actuation(trace.v[k], trace.a[k], trace.grade[k]);
            traction += vehicle.mass * u * trace.v[k] * dt;
            brake += vehicle.mass * b * trace.v[k] * dt;
        }
        let modes = ModeCounts::count(&mode);
        Score {
            scorer: scorer.to_string(),
            flagged_steps: mode.iter().filter(|m| m.is_flagged()).count(),
            rate_ml_s,
            mode,
            gear,
            fuel_ml: fuel,
            distance_m: trace.distance_m,
            l_per_100km: 100.0 * fuel / trace.distance_m,
            modes,
            traction_work_j: traction,
            brake_work_j: brake,
        }
    }
}

/// An energy model that scores a trace.
pub trait Scorer {
    /// The scorer's name (`polynomial`, `engine-map`).
    fn name(&self) -> &str;
    /// The fuel of every step of `trace` and the totals.
    fn score(&self, trace: &Trace) -> Result<Score>;
}

/// A built-in scorer by name for `vehicle`: `polynomial`, or `engine-map` with the engine
/// ecotraj ships for it (the truck's; no other vehicle has one, see [`EngineMapScorer::for_vehicle`]).
pub fn scorer(name: &str, vehicle: &Vehicle, engine: &EngineMapSettings) -> Result<Box<dyn Scorer>> {
    vehicle.validate()?;
    match name {
        "polynomial" => Ok(Box::new(PolynomialScorer::new(vehicle))),
        "engine-map" => Ok(Box::new(EngineMapScorer::for_vehicle(vehicle, engine.clone())?)),
        _ => Err(EcoError::UnknownName { kind: "scorer", name: name.into(), known: RUST_SCORERS.join(", ") }),
    }
}

#[cfg(test)]
mod tests;
