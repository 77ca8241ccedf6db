//! Planners: one trait, a plan with a status.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::problem::HorizonProblem;

pub mod qp;
pub mod sqp;

pub use crate::solver::status::PlanStatus;
pub use qp::{QpPlanner, QpSettings};
pub use sqp::{KktSettings, SqpPlanner, SqpSettings};

/// The planner names `by_name` knows.
pub const PLANNER_NAMES: &[&str] = &["qp", "sqp"];

/// A Rust planner by name, with its default settings.
pub fn by_name(name: &str) -> Result<Box<dyn Planner>> {
    match name {
        "qp" => Ok(Box::new(QpPlanner::new(QpSettings::default())?)),
        "sqp" => Ok(Box::new(SqpPlanner::new(SqpSettings::default())?)),
        _ => Err(crate::EcoError::UnknownName { kind: "planner", name: name.into(), known: PLANNER_NAMES.join(", ") }),
    }
}

/// A planned trajectory over the horizon, stage-wise, with how the solve went.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Plan {
    /// Planned position per stage (m); stage 0 is the current position.
    pub s: Vec<f64>,
    /// Planned speed per stage (m/s); stage 0 is the current speed.
    pub v: Vec<f64>,
    /// Planned apparent acceleration per stage (m/s^2); `a[0]` is what the closed loop executes.
    pub a: Vec<f64>,
    /// Planned traction acceleration per stage (m/s^2), >= 0.
    pub u: Vec<f64>,
    /// Planned brake deceleration per stage (m/s^2), >= 0.
    pub b: Vec<f64>,
    /// How the solve ended; the plan may be executed only if [`PlanStatus::is_usable`].
    pub status: PlanStatus,
    /// Outer iterations (SQP: linearisations, each a QP or an active-set Newton step; QP
    /// planner: its solves, 1 without a terminal condition, more where the condition is
    /// linearised again).
    pub iterations: u32,
    /// Of those, the QPs solved by the interior-point solver.
    #[serde(default)]
    pub qp_solves: u32,
    /// Interior-point iterations of the QP solver, summed.
    pub qp_iterations: u32,
    /// The problem's objective at the plan.
    pub objective: f64,
    /// KKT residual at the plan (NaN where the planner does not compute one).
    pub kkt_residual: f64,
    /// Worst shortfall below d_min over the horizon (m).
    pub gap_violation: f64,
    /// Worst excess above d_max over the horizon (m).
    pub gap_excess: f64,
    /// How far the last stage lies beyond the terminal safe-stopping condition (m; 0 where
    /// the problem has none).
    #[serde(default)]
    pub terminal_violation: f64,
}

impl Plan {
    /// A plan sized for `n` stages, all zero.
    pub fn with_stages(n: usize) -> Self {
        Plan {
            s: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            u: vec![0.0; n],
            b: vec![0.0; n],
            ..Default::default()
        }
    }

    /// Number of stages N.
    pub fn stages(&self) -> usize {
        self.s.len()
    }

    pub(crate) fn resize(&mut self, n: usize) {
        for x in [&mut self.s, &mut self.v, &mut self.a, &mut self.u, &mut self.b] {
            x.resize(n, 0.0);
        }
    }

    /// Fills U and B from A and V by the dynamics, the objective and the gap measures.
    pub fn complete(&mut self, p: &HorizonProblem) {
        for i in 0..p.stages() {
            let need = self.a[i] + p.vehicle.resistance(self.v[i], p.grade[i]);
            self.u[i] = need.max(0.0);
            self.b[i] = (-need).max(0.0);
        }
        self.measure(p);
    }

    /// Objective and gap measures of the plan as it stands.
    pub fn measure(&mut self, p: &HorizonProblem) {
        self.objective = p.objective(&self.v, &self.a, &self.u, &self.b);
        let (mut below, mut above) = (0.0f64, 0.0f64);
        for i in 1..p.stages() {
            let term = p.gap_term(i, self.s[i], self.v[i]);
            below = below.max(p.band.below(term));
            above = above.max(p.band.above(term));
        }
        self.gap_violation = below;
        self.gap_excess = above;
        let last = p.stages() - 1;
        self.terminal_violation = p.terminal_shortfall(self.s[last], self.v[last], self.a[last]);
    }

    /// Whether the plan keeps every softened row (band and terminal condition) within `tol`.
    pub fn keeps_the_band(&self, tol: f64) -> bool {
        self.gap_violation <= tol && self.gap_excess <= tol && self.terminal_violation <= tol
    }
}

/// A horizon planner. `plan` writes into `out` so that a planner can run without allocating.
pub trait Planner: Send {
    /// Short name used in results (`qp`, `sqp`, ...).
    fn name(&self) -> &str;

    /// Solves one horizon problem. An `Err` means the problem itself is malformed.
    fn plan(&mut self, problem: &HorizonProblem, out: &mut Plan) -> Result<()>;

    /// Forget any state carried from step to step (a new run starts).
    fn reset(&mut self) {}

    /// Poll `interrupt` inside long solves and end them early (a plan cut short is `Failed`
    /// or the best iterate; the closed loop stops right after it).
    fn set_interrupt(&mut self, _interrupt: crate::Interrupt) {}
}
