//! The engine map as a scorer: BSFC map, full-load curve and gearbox (the fit's
//! [`EngineMap`], [`Drivetrain`] and gear choice), evaluated at each step's own operating
//! point instead of through the fitted polynomial.
//!
//! Per step, with u the traction acceleration of the step (u = max(0, a + R(v, theta))):
//! - u > 0: the gear of [`GearChoice`]; the engine turns at w = v i_t / r and delivers
//!   T = M u r / (i_t eta); fuel = BSFC(w, T) T w / 3.6e6 / density (ml/s). Below the
//!   lowest gear's launch speed the clutch slips ([`LowSpeed::SlipClutch`]). A demand above
//!   the full-load torque in every gear is [`StepMode::AboveFullLoad`]: it is charged its
//!   power at the BSFC of the full-load point of the gear with the most torque to spare, and
//!   flagged. An engine speed outside the map in every gear is [`StepMode::OutsideRange`]
//!   (BSFC at the map's nearest edge, flagged).
//! - u = 0 with the lowest gear turning the engine at least at idle: overrun, fuel cut
//!   ([`EngineMapSettings::cut_off`]; without cut-off the engine burns its idle rate).
//! - u = 0 at standstill or slower (the clutch is open): the engine idles at the
//!   drivetrain's idle fuel rate. A vehicle at rest that does not accelerate needs no
//!   traction (the resistance at rest is static), so it idles too.

use serde::{Deserialize, Serialize};

use super::{Score, Scorer, StepMode, Trace};
use crate::error::{positive, EcoError, Result};
use crate::fit::{best_gear, gears::gear_point, Drivetrain, EngineMap, LowSpeed, OperatingPoint};
use crate::vehicle::Vehicle;

/// Which gear serves a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GearChoice {
    /// The feasible gear with the lowest fuel rate (the fit's Algorithm 1). Default.
    BestEfficiency,
    /// A shift schedule on engine speed: the highest gear that turns the engine at least at
    /// `upshift_rad_s`, shifted down while the engine cannot deliver the torque.
    ShiftSchedule {
        /// Engine speed at which the schedule shifts up (rad/s), > 0.
        upshift_rad_s: f64,
    },
}

/// Settings of the engine-map scorer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineMapSettings {
    /// Gear choice. Default [`GearChoice::BestEfficiency`].
    pub gear_choice: GearChoice,
    /// Cut the fuel on overrun (no traction with the engine engaged). Default true.
    pub cut_off: bool,
}

impl Default for EngineMapSettings {
    fn default() -> Self {
        EngineMapSettings { gear_choice: GearChoice::BestEfficiency, cut_off: true }
    }
}

impl EngineMapSettings {
    /// Checks that a shift schedule's upshift speed is finite and > 0.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming `engine_map.upshift_rad_s`.
    pub fn validate(&self) -> Result<()> {
        if let GearChoice::ShiftSchedule { upshift_rad_s } = self.gear_choice {
            positive("engine_map.upshift_rad_s", upshift_rad_s)?;
        }
        Ok(())
    }
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct EngineMapScorer {
    vehicle: Vehicle,
    map: EngineMap,
    drivetrain: Drivetrain,
    settings: EngineMapSettings,
}

impl EngineMapScorer {
    /// A scorer for `vehicle` with an engine map and a drivetrain. The drivetrain's gearbox,
    /// engine limits, fuel density and idle rate are used; mass and road load are the
    /// vehicle's (the trace's traction comes from its dynamics).
    pub fn new(vehicle: &Vehicle, map: EngineMap, drivetrain: Drivetrain, settings: EngineMapSettings) -> Result<Self> {
        vehicle.validate()?;
        drivetrain.validate()?;
        settings.validate()?;
        let drivetrain = Drivetrain { mass: vehicle.mass, k1: vehicle.k1(), k2: vehicle.k2(), ..drivetrain };
        Ok(EngineMapScorer { vehicle: vehicle.clone(), map, drivetrain, settings })
    }

    /// The engine ecotraj ships for `vehicle`: the truck's map and drivetrain (the crate's
    /// `data/engines/`) for a vehicle named `truck`. Any other vehicle is refused with an error that says what is
    /// missing: ecotraj ships no engine map for the sedan, and none is made up.
    pub fn for_vehicle(vehicle: &Vehicle, settings: EngineMapSettings) -> Result<Self> {
        if vehicle.name.eq_ignore_ascii_case("truck") {
            return Self::new(vehicle, EngineMap::truck(), Drivetrain::truck(), settings);
        }
        Err(EcoError::param(
            "scorer.engine-map",
            format!(
                "vehicle `{}` has no engine map: ecotraj ships the truck's only; score it with \
                 polynomial, fastsim or sumo-emissions, or build an EngineMapScorer from its own BSFC map, \
                 full-load curve and drivetrain",
                vehicle.name
            ),
        ))
    }

    /// The drivetrain the scorer uses: the one given, with the vehicle's mass and road load.
    pub fn drivetrain(&self) -> &Drivetrain {
        &self.drivetrain
    }

    /// The scorer's settings.
    pub fn settings(&self) -> &EngineMapSettings {
        &self.settings
    }

    /// Rate (ml/s), mode and gear (1 = lowest, 0 none) of one step at speed `v` with traction `u`.
    pub fn step(&self, v: f64, u: f64) -> (f64, StepMode, u8) {
        let dt = &self.drivetrain;
        if u <= 0.0 {
            let engaged = dt.engine_point(0, v, 0.0).0 >= dt.idle_speed;
            return if !engaged {
                (dt.idle_fuel_rate, StepMode::Idle, 0)
            } else if self.settings.cut_off {
                (0.0, StepMode::Overrun, 0)
            } else {
                (dt.idle_fuel_rate, StepMode::Overrun, 0)
            };
        }
        if let Some(p) = self.chosen_gear(v, u) {
            let mode = if p.slipping { StepMode::ClutchSlip } else { StepMode::Traction };
            return (p.rate, mode, p.gear as u8);
        }
        self.beyond_the_engine(v, u)
    }

    fn chosen_gear(&self, v: f64, u: f64) -> Option<OperatingPoint> {
        let (map, dt) = (&self.map, &self.drivetrain);
        match self.settings.gear_choice {
            GearChoice::BestEfficiency => best_gear(map, dt, v, u, LowSpeed::SlipClutch),
            GearChoice::ShiftSchedule { upshift_rad_s } => {
                let top = (0..dt.gear_ratios.len()).rev().find(|&g| dt.engine_point(g, v, u).0 >= upshift_rad_s);
                (0..=top.unwrap_or(0)).rev().find_map(|g| gear_point(map, dt, g, v, u, LowSpeed::SlipClutch))
            }
        }
    }

    /// No gear serves (v, u): above the full-load curve, or the engine speed off the map.
    fn beyond_the_engine(&self, v: f64, u: f64) -> (f64, StepMode, u8) {
        let (map, dt) = (&self.map, &self.drivetrain);
        let launch = dt.idle_speed.max(map.speeds()[0]);
        let mut best: Option<(f64, usize, f64, f64, f64)> = None; // (headroom, gear, w, T, T_max)
        for g in 0..dt.gear_ratios.len() {
            let (mut w, torque) = dt.engine_point(g, v, u);
            if g == 0 && w < launch {
                w = launch;
            }
            let Some(t_max) = map.max_torque(w).filter(|_| w >= dt.idle_speed && w <= dt.max_speed) else {
                continue;
            };
            if !map.covers(w, t_max) {
                continue;
            }
            let headroom = t_max / torque;
            if best.map_or(true, |b| headroom > b.0) {
                best = Some((headroom, g, w, torque, t_max));
            }
        }
        if let Some((_, g, w, torque, t_max)) = best {
            let bsfc = map.bsfc(w, t_max).expect("a covered point has a BSFC");
            return (dt.fuel_rate(bsfc, torque * w), StepMode::AboveFullLoad, g as u8 + 1);
        }
        let g = dt.gear_ratios.len() - 1;
        let (w, torque) = dt.engine_point(g, v, u);
        (dt.fuel_rate(map.bsfc_clamped(w, torque), torque * w), StepMode::OutsideRange, g as u8 + 1)
    }
}

impl Scorer for EngineMapScorer {
    fn name(&self) -> &str {
        "engine-map"
    }

    fn score(&self, trace: &Trace) -> Result<Score> {
        let n = trace.len();
        let (mut rates, mut modes, mut gears) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let (v, a) = (trace.v[k], trace.a[k]);
            // At rest the resistance is static: a vehicle standing (or held by its brakes)
            // needs no traction, and the engine idles.
            let u = if v <= 0.0 && a <= 0.0 { 0.0 } else { self.vehicle.actuation(v, a, trace.grade[k]).0 };
            let (rate, mode, gear) = self.step(v, u);
            rates.push(rate);
            modes.push(mode);
            gears.push(gear);
        }
        Ok(Score::from_steps(self.name(), &self.vehicle, trace, rates, modes, gears))
    }
}
