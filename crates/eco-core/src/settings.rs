//! Controller settings shared by every planner, and the named presets of DESIGN.md.

use serde::{Deserialize, Serialize};

use crate::error::{positive, EcoError, Result};
use crate::problem::{GapBand, Weights};

/// What the closed loop asks of every planner: weights, gap band, comfort limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerSettings {
    pub weights: Weights,
    /// Gap band, [d_min, d_max] on SL - (S + t_h V) (m). Default 10..110 m, t_h = 1.5 s.
    pub band: GapBand,
    /// Apparent-acceleration comfort bounds (m/s^2). Default -3 and 2.
    pub a_min: f64,
    pub a_max: f64,
    /// Jerk limit on the executed acceleration (m/s^3). Default 1.
    pub jerk_max: f64,
}

/// A named preset: `qp`, `sqp`, `nlp` (the NLP's settings) or `paper-sqp`.
pub fn preset(name: &str) -> Result<ControllerSettings> {
    let band = |d_max| GapBand { d_min: 10.0, d_max, time_headway: 1.5 };
    let (w, b) = match name {
        "qp" => (Weights { w1: 0.1, w2: 2.0, w3: 0.0 }, band(110.0)),
        "sqp" | "nlp" => (Weights { w1: 0.1, w2: 5.0, w3: 10.0 }, band(110.0)),
        "paper-sqp" => (Weights { w1: 0.1, w2: 5.0, w3: 2.0 }, band(210.0)),
        _ => {
            return Err(EcoError::UnknownName {
                kind: "preset",
                name: name.into(),
                known: "qp, sqp, nlp, paper-sqp".into(),
            })
        }
    };
    Ok(ControllerSettings { weights: w, band: b, a_min: -3.0, a_max: 2.0, jerk_max: 1.0 })
}

impl Default for ControllerSettings {
    fn default() -> Self {
        preset("sqp").expect("the sqp preset exists")
    }
}

impl ControllerSettings {
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [("w1", self.weights.w1), ("w2", self.weights.w2), ("w3", self.weights.w3)] {
            crate::error::non_negative(name, w)?;
        }
        self.band.validate()?;
        if !(self.a_min < 0.0 && self.a_max > 0.0) {
            return Err(EcoError::param(
                "a_min",
                format!("need a_min < 0 < a_max, got {} and {}", self.a_min, self.a_max),
            ));
        }
        positive("jerk_max", self.jerk_max)
    }
}
