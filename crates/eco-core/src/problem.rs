//! The horizon problem a planner solves at each closed-loop step (DESIGN.md):
//!
//! minimise  sum_i w1 (V_i - VL_i)^2 + w2 A_i^2 + w2 B_i^2 + w3 F(V_i, U_i)
//! s.t.      kinematics, A_i = U_i - B_i - R(V_i, G_i), S_0 = s0, V_0 = v0,
//!           d_min <= SL_i - (S_i + t_h V_i) <= d_max, and bounds.

use serde::{Deserialize, Serialize};

use crate::error::{finite, non_negative, positive, EcoError, Result};
use crate::fuel::FuelModel;
use crate::vehicle::Vehicle;

/// Objective weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Speed tracking w1 (per (m/s)^2).
    pub w1: f64,
    /// Apparent acceleration and brake w2 (per (m/s^2)^2).
    pub w2: f64,
    /// Fuel rate w3 (per ml/s); the QP planner ignores it.
    pub w3: f64,
}

/// The ACC gap band on the headway term SL - (S + t_h V).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GapBand {
    /// Lower side d_min (m): safety.
    pub d_min: f64,
    /// Upper side d_max (m): consistency with the leader.
    pub d_max: f64,
    /// Time headway t_h (s).
    pub time_headway: f64,
}

impl GapBand {
    pub fn validate(&self) -> Result<()> {
        finite("d_min", self.d_min)?;
        finite("d_max", self.d_max)?;
        non_negative("time_headway", self.time_headway)?;
        if self.d_min >= self.d_max {
            return Err(EcoError::param("d_min", format!("must be below d_max ({} >= {})", self.d_min, self.d_max)));
        }
        Ok(())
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

/// The numbers of a vehicle a planner needs (a plain copyable block).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleModel {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub v_max: f64,
    pub u_max: f64,
    pub b_max: f64,
    pub fuel: FuelModel,
}

impl VehicleModel {
    #[inline]
    pub fn resistance(&self, v: f64, theta: f64) -> f64 {
        self.k1 * v * v + self.k2 * theta.cos() + self.k3 * theta.sin()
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
        }
    }
}

/// One horizon problem: N stages of dt from the current state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HorizonProblem {
    /// Stage length (s).
    pub dt: f64,
    /// Current position (m) and speed (m/s): stage 0, fixed.
    pub s0: f64,
    pub v0: f64,
    /// The apparent acceleration executed in the previous step (m/s^2).
    pub a_prev: f64,
    /// Predicted leader position and speed per stage.
    pub leader_s: Vec<f64>,
    pub leader_v: Vec<f64>,
    /// Grade per stage G_i (rad).
    pub grade: Vec<f64>,
    pub weights: Weights,
    pub band: GapBand,
    /// Apparent-acceleration bounds (m/s^2).
    pub a_min: f64,
    pub a_max: f64,
    pub vehicle: VehicleModel,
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
        Ok(())
    }

    /// The headway term SL_i - (S_i + t_h V_i) of a trajectory at stage i.
    #[inline]
    pub fn gap_term(&self, i: usize, s: f64, v: f64) -> f64 {
        self.leader_s[i] - (s + self.band.time_headway * v)
    }

    /// The full objective of DESIGN.md at a trajectory (A, B, U, V per stage).
    pub fn objective(&self, v: &[f64], a: &[f64], u: &[f64], b: &[f64]) -> f64 {
        let w = self.weights;
        (0..self.stages())
            .map(|i| {
                let dv = v[i] - self.leader_v[i];
                w.w1 * dv * dv + w.w2 * (a[i] * a[i] + b[i] * b[i]) + w.w3 * self.vehicle.fuel.rate(v[i], u[i])
            })
            .sum()
    }
}
