//! The horizon problem a planner solves at each closed-loop step:
//!
//! minimise  sum_i w1_i (V_i - VL_i)^2 + w2 A_i^2 + w2 B_i^2 + w3 F(V_i, U_i)
//! s.t.      kinematics, A_i = U_i - B_i - R(V_i, G_i), S_0 = s0, V_0 = v0,
//!           d_min <= SL_i - (S_i + t_h V_i) <= d_max, and bounds;
//! optionally the jerk rows |A_0 - a_prev| <= j dt, |A_{i+1} - A_i| <= j dt, the
//! terminal safe-stopping condition of [`crate::safety`] and a terminal cost T(s_N, v_N) on
//! the end state ([`crate::terminal_cost`]) added to the objective.
//!
//! The speed-tracking weight w1_i is w1 on every stage, or with a forecast fade tau
//! ([`HorizonProblem::tracking_fade`]) w1 exp(-i dt / tau): the forecast's speed is trusted
//! less the further ahead it lies. The band's rows, the terminal condition and the other
//! terms keep their weights on every stage.

use serde::{Deserialize, Serialize};

use crate::error::{finite, non_negative, positive, EcoError, Result};
use crate::ev::EvModel;
use crate::fuel::FuelModel;
use crate::safety::{release_jerk, stopping_distance, StoppingDistance, TerminalStop};
use crate::terminal_cost::TerminalCost;
use crate::vehicle::Vehicle;

/// Objective weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Speed tracking w1 (per (m/s)^2).
    pub w1: f64,
    /// Apparent acceleration and brake w2 (per (m/s^2)^2).
    pub w2: f64,
    /// Energy weight w3: per ml/s of fuel, or per kW of battery power for a battery-electric
    /// vehicle; the QP planner ignores it.
    pub w3: f64,
}

/// The ACC gap band on the headway term SL - (S + t_h V), and the exact L1 penalties under
/// which every planner (and the whole-window optimum) softens it: large enough that the
/// hard-constrained plan comes back whenever one exists.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GapBand {
    /// Lower side d_min (m): safety.
    pub d_min: f64,
    /// Upper side d_max (m): consistency with the leader.
    pub d_max: f64,
    /// Time headway t_h (s).
    pub time_headway: f64,
    /// Penalty per metre of the headway term below d_min (the safety side). Default 1e4.
    #[serde(default = "default_penalty_below")]
    pub penalty_below: f64,
    /// Penalty per metre of the headway term above d_max (the consistency side). Default
    /// 1e3: large enough that the band's upper side holds whenever it can (1e2 let fuel
    /// savings buy lag).
    #[serde(default = "default_penalty_above")]
    pub penalty_above: f64,
}

fn default_penalty_below() -> f64 {
    1e4
}

fn default_penalty_above() -> f64 {
    1e3
}

impl GapBand {
    /// The band [d_min, d_max] (m) with time headway t_h (s) and the default penalties.
    pub fn new(d_min: f64, d_max: f64, time_headway: f64) -> Self {
        GapBand {
            d_min,
            d_max,
            time_headway,
            penalty_below: default_penalty_below(),
            penalty_above: default_penalty_above(),
        }
    }

    /// Checks the band: d_min finite and > 0, d_max finite and above d_min, time_headway finite
    /// and >= 0, the penalties finite and > 0.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the first field that is out of range.
    pub fn validate(&self) -> Result<()> {
        // d_min is the safety margin: at d_min <= 0 the "band" lets the ego drive into the leader.
        positive("d_min", self.d_min)?;
        finite("d_max", self.d_max)?;
        non_negative("time_headway", self.time_headway)?;
        if self.d_min >= self.d_max {
            return Err(EcoError::param("d_min", format!("must be below d_max ({} >= {})", self.d_min, self.d_max)));
        }
        positive("penalty_below", self.penalty_below)?;
        positive("penalty_above", self.penalty_above)
    }

    /// The penalties (below d_min, above d_max) per metre.
    #[inline]
    pub fn penalties(&self) -> (f64, f64) {
        (self.penalty_below, self.penalty_above)
    }

    /// How far the headway term `term` lies below d_min (>= 0).
    #[inline]
    pub fn below(&self, term: f64) -> f64 {
        (self.d_min - term).max(0.0)
    }

    /// How far the headway term lies above d_max (>= 0).
    #[inline]
    pub fn above(&self, term: f64) -> f64 {
        (term - self.d_max).max(0.0)
    }
}

/// The speed-tracking weight at stage time `t` (s) under the forecast fade `fade` (s):
/// w1 exp(-t / fade), or w1 without a fade: the one definition, which every planner reads
/// through [`HorizonProblem::tracking_weight`] (`nlp.py` writes the same expression).
#[inline]
pub fn tracking_weight(w1: f64, fade: Option<f64>, t: f64) -> f64 {
    match fade {
        Some(tau) => w1 * (-t / tau).exp(),
        None => w1,
    }
}

/// Checks a forecast fade: None, or finite and > 0 s.
///
/// Errors: [`EcoError::InvalidParameter`] naming `tracking_fade`.
pub fn validate_tracking_fade(fade: Option<f64>) -> Result<()> {
    match fade {
        Some(tau) if !(tau.is_finite() && tau > 0.0) => {
            Err(EcoError::param("tracking_fade", format!("must be finite and > 0 s, got {tau}")))
        }
        _ => Ok(()),
    }
}

/// The numbers of a vehicle a planner needs (a plain copyable block).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleModel {
    /// Aerodynamic coefficient k1 = C_d rho A_v / (2 M) (1/m).
    pub k1: f64,
    /// Rolling coefficient k2 = mu g (m/s^2).
    pub k2: f64,
    /// Grade coefficient k3 = g (m/s^2).
    pub k3: f64,
    /// Speed limit (m/s).
    pub v_max: f64,
    /// Traction acceleration limit (m/s^2).
    pub u_max: f64,
    /// Brake deceleration limit (m/s^2).
    pub b_max: f64,
    /// The fuel-rate polynomial F(v, u) the planners optimise.
    pub fuel: FuelModel,
    /// A battery-electric vehicle's powertrain: its battery power replaces the fuel rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub electric: Option<EvModel>,
}

/// The objective's energy rate and its derivatives at (v, u): the fuel rate F (ml/s) of a
/// combustion vehicle, the battery power P_b (kW) of a battery-electric one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyEval {
    /// The rate (ml/s or kW).
    pub f: f64,
    /// d/dv.
    pub f_v: f64,
    /// d/du.
    pub f_u: f64,
    /// d2/dv2.
    pub f_vv: f64,
    /// d2/dv du.
    pub f_vu: f64,
    /// d2/du2: 0 for the fuel polynomial, > 0 for an EV (copper losses).
    pub f_uu: f64,
}

impl VehicleModel {
    /// Resistance R(v, theta) = k1 v^2 + k2 cos(theta) + k3 sin(theta) (m/s^2) at speed `v` (m/s)
    /// on grade `theta` (rad): the one definition every planner, the optimum and the
    /// simulator use.
    #[inline]
    pub fn resistance(&self, v: f64, theta: f64) -> f64 {
        self.k1 * v * v + self.k2 * theta.cos() + self.k3 * theta.sin()
    }

    /// The objective's energy rate at speed `v` (m/s) and traction `u` (m/s^2): ml/s, or kW
    /// for a battery-electric vehicle (where u < 0 is regen).
    #[inline]
    pub fn energy_rate(&self, v: f64, u: f64) -> f64 {
        match &self.electric {
            Some(ev) => ev.battery_power(v, u) * 1e-3,
            None => self.fuel.rate(v, u),
        }
    }

    /// The energy rate and its derivatives (see [`EnergyEval`]).
    #[inline]
    pub fn energy(&self, v: f64, u: f64) -> EnergyEval {
        match &self.electric {
            Some(ev) => {
                let d = ev.power_derivatives(v, u);
                EnergyEval {
                    f: d.p * 1e-3,
                    f_v: d.dv * 1e-3,
                    f_u: d.du * 1e-3,
                    f_vv: d.vv * 1e-3,
                    f_vu: d.vu * 1e-3,
                    f_uu: d.uu * 1e-3,
                }
            }
            None => {
                let (g, h) = (self.fuel.gradient(v, u), self.fuel.hessian(v, u));
                EnergyEval { f: self.fuel.rate(v, u), f_v: g.dv, f_u: g.du, f_vv: h.vv, f_vu: h.vu, f_uu: h.uu }
            }
        }
    }

    /// What a unit of specific wheel work (J/kg) is worth in the energy term at the margin:
    /// the fuel polynomial's traction coefficient c1 (ml per J/kg), or for a battery-electric
    /// vehicle the wheel work itself, M / 1000 (kJ per J/kg).
    #[inline]
    pub fn traction_work_value(&self) -> f64 {
        match &self.electric {
            Some(ev) => ev.mass * 1e-3,
            None => self.fuel.c[1],
        }
    }

    /// The grade part k2 cos(theta) + k3 sin(theta) of the resistance (m/s^2).
    #[inline]
    pub fn grade_resistance(&self, theta: f64) -> f64 {
        self.k2 * theta.cos() + self.k3 * theta.sin()
    }

    /// The resistance's first and second derivatives in the grade (m/s^2 per rad, per rad^2):
    /// k3 cos(theta) - k2 sin(theta) and -(k2 cos(theta) + k3 sin(theta)).
    #[inline]
    pub fn resistance_grade_derivatives(&self, theta: f64) -> (f64, f64) {
        let (sin, cos) = theta.sin_cos();
        (self.k3 * cos - self.k2 * sin, -(self.k2 * cos + self.k3 * sin))
    }
}

impl From<&Vehicle> for VehicleModel {
    fn from(v: &Vehicle) -> Self {
        VehicleModel {
            k1: v.k1(),
            k2: v.k2(),
            k3: v.k3(),
            v_max: v.v_max,
            u_max: v.u_max,
            b_max: v.b_max,
            fuel: v.fuel,
            electric: v.ev_model(),
        }
    }
}

/// One horizon problem: N stages of dt from the current state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HorizonProblem {
    /// Stage length (s).
    pub dt: f64,
    /// Current position (m): stage 0, fixed.
    pub s0: f64,
    /// Current speed (m/s), >= 0: stage 0, fixed.
    pub v0: f64,
    /// The apparent acceleration executed in the previous step (m/s^2).
    pub a_prev: f64,
    /// Predicted leader position per stage (m); its length is the number of stages N.
    pub leader_s: Vec<f64>,
    /// Predicted leader speed per stage (m/s).
    pub leader_v: Vec<f64>,
    /// Grade per stage G_i (rad).
    pub grade: Vec<f64>,
    /// The objective's weights.
    pub weights: Weights,
    /// The gap band every stage's headway term must keep (softened with an L1 penalty).
    pub band: GapBand,
    /// Lower apparent-acceleration bound (m/s^2); negative if there is a terminal condition.
    pub a_min: f64,
    /// Upper apparent-acceleration bound (m/s^2), above `a_min`.
    pub a_max: f64,
    /// The vehicle's model numbers.
    pub vehicle: VehicleModel,
    /// Jerk limit of the plan (m/s^3): |A_0 - a_prev| <= j dt and |A_{i+1} - A_i| <= j dt.
    /// None: no jerk rows (the paper's problem).
    #[serde(default)]
    pub jerk_max: Option<f64>,
    /// The terminal safe-stopping condition at the last stage. None: none (the paper's).
    #[serde(default)]
    pub terminal: Option<TerminalStop>,
    /// The terminal cost on the end state, in the objective. None: none (the paper's).
    #[serde(default)]
    pub terminal_cost: Option<TerminalCost>,
    /// The forecast fade tau (s), > 0: stage i's speed-tracking weight is w1 exp(-i dt / tau)
    /// ([`HorizonProblem::tracking_weight`]). None: w1 on every stage (the paper's).
    #[serde(default)]
    pub tracking_fade: Option<f64>,
}

impl HorizonProblem {
    /// Number of stages N.
    #[inline]
    pub fn stages(&self) -> usize {
        self.leader_s.len()
    }

    /// Checks sizes and values; planners call this before touching the data.
    pub fn validate(&self) -> Result<()> {
        let n = self.stages();
        if n < 2 {
            return Err(EcoError::param("horizon", format!("needs at least 2 stages, got {n}")));
        }
        if self.leader_v.len() != n || self.grade.len() != n {
            return Err(EcoError::param(
                "horizon",
                format!(
                    "leader_s, leader_v and grade differ in length ({n}, {}, {})",
                    self.leader_v.len(),
                    self.grade.len()
                ),
            ));
        }
        positive("dt", self.dt)?;
        finite("s0", self.s0)?;
        non_negative("v0", self.v0)?;
        finite("a_prev", self.a_prev)?;
        if self.leader_s.iter().chain(&self.leader_v).chain(&self.grade).any(|x| !x.is_finite()) {
            return Err(EcoError::param("horizon", "leader prediction or grade holds a non-finite value"));
        }
        self.band.validate()?;
        if self.a_min >= self.a_max || !self.a_min.is_finite() || !self.a_max.is_finite() {
            return Err(EcoError::param("a_min", format!("must be below a_max ({} vs {})", self.a_min, self.a_max)));
        }
        if let Some(j) = self.jerk_max {
            positive("jerk_max", j)?;
        }
        if let Some(t) = &self.terminal {
            t.validate()?;
            if self.a_min >= 0.0 {
                return Err(EcoError::param("a_min", "the terminal stop brakes at a_min: it must be negative"));
            }
        }
        if let Some(c) = &self.terminal_cost {
            c.validate()?;
        }
        validate_tracking_fade(self.tracking_fade)
    }

    /// The speed-tracking weight of stage i: w1 exp(-i dt / tau) with the forecast fade tau,
    /// w1 without one.
    #[inline]
    pub fn tracking_weight(&self, i: usize) -> f64 {
        tracking_weight(self.weights.w1, self.tracking_fade, i as f64 * self.dt)
    }

    /// The apparent-acceleration bounds of stage i. With a plan jerk limit they widen to what
    /// the limit allows from a_prev, so that a plan started outside the comfort range (after
    /// emergency braking) ramps back into it at the jerk limit instead of being infeasible.
    #[inline]
    pub fn accel_bounds(&self, i: usize) -> (f64, f64) {
        match self.jerk_steps() {
            None => (self.a_min, self.a_max),
            Some((down, up)) => {
                let k = (i + 1) as f64;
                (self.a_min.min(self.a_prev + k * up), self.a_max.max(self.a_prev - k * down))
            }
        }
    }

    /// The plan's largest change of acceleration in a step, (down, up), if it has a jerk
    /// limit: j dt, but a release of braking that the comfort limit could not finish before
    /// standstill may go faster (`safety::release_jerk`).
    #[inline]
    pub fn jerk_steps(&self) -> Option<(f64, f64)> {
        self.jerk_max.map(|j| (j * self.dt, release_jerk(j, self.a_prev, self.v0, self.dt) * self.dt))
    }

    /// The terminal condition's bound on S_{N-1} + D(V_{N-1}, A_{N-1}): the leader's stop
    /// from its predicted last state, less d_min and the margin that keeps the band's lower
    /// side during the ego's stop, b t_h^2 / 2 (`safety`).
    pub fn terminal_bound(&self) -> Option<f64> {
        let n = self.stages();
        let margin = self.band.d_min - 0.5 * self.a_min * self.band.time_headway.powi(2);
        self.terminal.map(|t| t.leader_stop(self.leader_s[n - 1], self.leader_v[n - 1]) - margin)
    }

    /// The ego's stopping distance from (v, a) with the plan's braking: to a_min at the plan's
    /// jerk limit, then a_min held.
    #[inline]
    pub fn stopping_distance(&self, v: f64, a: f64) -> StoppingDistance {
        stopping_distance(v, a, -self.a_min, self.jerk_max)
    }

    /// How far a trajectory's last stage lies beyond the terminal condition (m, >= 0).
    pub fn terminal_shortfall(&self, s: f64, v: f64, a: f64) -> f64 {
        match self.terminal_bound() {
            Some(bound) => (s + self.stopping_distance(v, a).d - bound).max(0.0),
            None => 0.0,
        }
    }

    /// The headway term SL_i - (S_i + t_h V_i) of a trajectory at stage i.
    #[inline]
    pub fn gap_term(&self, i: usize, s: f64, v: f64) -> f64 {
        self.leader_s[i] - (s + self.band.time_headway * v)
    }

    /// The full objective (the module docs) at a trajectory (A, B, U, V per stage), the
    /// terminal cost included.
    pub fn objective(&self, v: &[f64], a: &[f64], u: &[f64], b: &[f64]) -> f64 {
        let w = self.weights;
        let stages: f64 = (0..self.stages())
            .map(|i| {
                let dv = v[i] - self.leader_v[i];
                self.tracking_weight(i) * dv * dv
                    + w.w2 * (a[i] * a[i] + b[i] * b[i])
                    + w.w3 * self.vehicle.energy_rate(v[i], u[i])
            })
            .sum();
        stages + self.terminal_cost_at(v, a)
    }

    /// The end state (s_N, v_N) after the last stage of a trajectory that keeps the
    /// kinematics from (s0, v0) (speeds and apparent accelerations per stage).
    pub fn end_state(&self, v: &[f64], a: &[f64]) -> (f64, f64) {
        let dt = self.dt;
        let s = self.s0 + v.iter().zip(a).map(|(vi, ai)| vi * dt + 0.5 * ai * dt * dt).sum::<f64>();
        let last = self.stages() - 1;
        (s, v[last] + a[last] * dt)
    }

    /// The terminal cost of a trajectory (0 without one).
    pub fn terminal_cost_at(&self, v: &[f64], a: &[f64]) -> f64 {
        match &self.terminal_cost {
            Some(c) => {
                let (s, ve) = self.end_state(v, a);
                c.evaluate(self, s, ve).value
            }
            None => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tracking_weight_fades_with_the_stage_time() {
        // Hand values: w1 = 0.1, tau = 2 s; exp(-0.5) = 0.60653066, exp(-5) = 0.00673795.
        assert_eq!(tracking_weight(0.1, Some(2.0), 0.0), 0.1);
        assert!((tracking_weight(0.1, Some(2.0), 1.0) - 0.060653066).abs() < 1e-9);
        assert!((tracking_weight(0.1, Some(2.0), 10.0) - 0.000673795).abs() < 1e-9);
        assert_eq!(tracking_weight(0.1, None, 10.0), 0.1);
    }

    #[test]
    fn a_fade_that_is_not_a_positive_time_is_an_error_naming_it() {
        assert!(validate_tracking_fade(None).is_ok() && validate_tracking_fade(Some(0.5)).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            match validate_tracking_fade(Some(bad)) {
                Err(EcoError::InvalidParameter { name, .. }) => assert_eq!(name, "tracking_fade"),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }
}
