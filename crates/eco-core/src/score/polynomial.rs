//! The planners' own model as a scorer: the fitted polynomial floored at the idle rate, the
//! simulator's accounting.

use super::{Score, Scorer, StepMode, Trace};
use crate::error::Result;
use crate::fit::FitSettings;
use crate::vehicle::Vehicle;

/// max(F(v, u), idle) per step. A step is flagged [`StepMode::OutsideRange`] beyond the fit's
/// sampling grid ([`FitSettings::default`]: v up to 30 m/s, apparent acceleration up to
/// 2 m/s^2 on the flat, i.e. u up to 2 + k1 v^2 + k2); its rate is still the polynomial's.
#[derive(Debug, Clone)]
pub struct PolynomialScorer {
    vehicle: Vehicle,
    v_max: f64,
    a_max: f64,
}

impl PolynomialScorer {
    /// The scorer of `vehicle`'s own fuel polynomial, with the default fit's sampling grid as
    /// its range.
    pub fn new(vehicle: &Vehicle) -> Self {
        let fit = FitSettings::default();
        PolynomialScorer { vehicle: vehicle.clone(), v_max: fit.speed_range.1, a_max: fit.accel_range.1 }
    }
}

impl Scorer for PolynomialScorer {
    fn name(&self) -> &str {
        "polynomial"
    }

    fn score(&self, trace: &Trace) -> Result<Score> {
        let veh = &self.vehicle;
        let (k1, k2) = (veh.k1(), veh.k2());
        let n = trace.len();
        let (mut rates, mut modes) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let v = trace.v[k];
            let (u, _) = veh.actuation(v, trace.a[k], trace.grade[k]);
            rates.push(veh.fuel.floored_rate(v, u));
            // The mode says what the vehicle does; the rate stays the simulator's (which charges
            // a vehicle at rest F(0, mu g): its rolling resistance as traction).
            modes.push(if v > self.v_max || u > self.a_max + k1 * v * v + k2 {
                StepMode::OutsideRange
            } else if v <= 0.0 && trace.a[k] <= 0.0 {
                StepMode::Idle
            } else if u > 0.0 {
                StepMode::Traction
            } else {
                StepMode::Overrun
            });
        }
        Ok(Score::from_steps(self.name(), veh, trace, rates, modes, vec![0; n]))
    }
}
