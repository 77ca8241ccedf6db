//! The settings of the SQP engine ([`SqpSettings`]) and of the active-set solver under it
//! ([`KktSettings`], which the QP planner's warm start shares): every knob, with its default
//! and the reason for it, validated.

use crate::error::{non_negative, positive, EcoError, Result};
use crate::sparse::ClarabelSettings;

/// Settings of the SQP: the receding-horizon planner's defaults (the whole-window optimum
/// starts from them, `optimum::OptimumSettings::sqp`). Every knob of the engine is here.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SqpSettings {
    /// SQP iteration limit per plan. Default 30.
    pub max_iterations: u32,
    /// Stop when the KKT residual is at most this. Default 1e-6. The residual is the largest
    /// of: stationarity ||grad f + J^T z||_inf / (1 + ||grad f||_inf) (trajectory variables),
    /// the worst constraint violation (m, m/s, m/s^2), and complementarity max |z_j s_j|
    /// (unscaled: scaled by the gradient it let a coasting stage keep traction and brake both
    /// 1e-5 above zero, 1.5e-6 above the optimum).
    pub kkt_tolerance: f64,
    /// A slack above this (m) marks the plan as `InfeasibleSoftened`. Default 1e-6.
    pub violation_tolerance: f64,
    /// Armijo constant of the merit line search. Default 1e-4.
    pub armijo: f64,
    /// Smallest step length tried before the iteration is declared stalled. Default 1e-3.
    pub min_step: f64,
    /// QP iterations in a row whose step promises less than `stall_decrease` of the merit,
    /// with the KKT residual at most `stall_kkt`, end the plan as stalled (`MaxIterations`,
    /// the iterate kept). Default 3; 0 never stops early (the whole-window optimum). Near a
    /// degenerate solution (behind a leader that stops within a long horizon, with a small
    /// tracking weight and the concave energy credit) the exact-Hessian Newton step is
    /// refused or alternates one row in and out, and the convexified QPs then creep, each
    /// gaining 1e-7 to 1e-5 of the merit: without this stop such a plan runs to the
    /// iteration limit, 30 QPs and well over a second at N = 500.
    #[serde(default = "default_stall_iterations")]
    pub stall_iterations: u32,
    /// The predicted decrease of the merit along a QP step, relative to 1 + |merit|, below
    /// which the step counts towards `stall_iterations`. Default 1e-4: a plan that gains
    /// less than that a QP is not worth the QP's time in a 0.1 s control step (tens of ms at
    /// N = 500); with it, the `v2v` preset's closed loops at 20-50 s moved their fuel by at
    /// most 1.3e-4 (relative), in either direction.
    #[serde(default = "default_stall_decrease")]
    pub stall_decrease: f64,
    /// Only a QP step that leaves a KKT residual of at most this counts towards
    /// `stall_iterations`: the stop is for plans near a solution. Default 1e-3: a cold start
    /// far from the solution (a band that cannot be kept, its merit dominated by the
    /// penalty) can gain less than `stall_decrease` a QP for several QPs at a residual of
    /// 1e-2 and still converge.
    #[serde(default = "default_stall_kkt")]
    pub stall_kkt: f64,
    /// Newton steps on a known active set (one sparse LDL^T each) before and after the QPs:
    /// from the previous plan's active set shifted one stage, and after a full QP step.
    /// Default true; false solves every iteration as a QP (the plain SQP, for comparison).
    #[serde(default = "enabled")]
    pub active_set_newton: bool,
    /// Active-set passes a Newton step may take after a QP, per row that QP changed, on top
    /// of a fixed 8 (at most 400 in all); it gives up early once more rows are off than the
    /// passes left could move. Default 3. A cold QP far from the solution changes tens of
    /// rows, and the correction moves about one a pass: with the fixed 8 alone the Newton
    /// step rarely took over and the SQP crept at the QPs' linear rate to its iteration
    /// limit. 0 gives the fixed 8.
    #[serde(default = "default_passes_per_change")]
    pub newton_passes_per_change: usize,
    /// The QP solver. Default: Clarabel at tolerance 1e-9 without iterative refinement (half
    /// the work of Clarabel's defaults: `examples/sqp_profile.rs` under callgrind). At 1e-8
    /// the interior point leaves weakly active bounds (coasting: U = B = 0) a few 1e-7 off,
    /// which moved the objective 6.4e-7 from IPOPT's on one recorded problem; 1e-9 keeps the
    /// parity margin for 4 % more work.
    pub clarabel: ClarabelSettings,
    /// Cap on one Newton step's active-set passes, however many the QP's changes ask for
    /// (each pass costs about one interior-point iteration). Default 400: the whole-window
    /// optimum's hardest windows need a few hundred.
    #[serde(default = "default_max_newton_passes")]
    pub max_newton_passes: usize,
    /// After a Newton step, try simplified-Newton (chord) steps on its factors first. Default
    /// true. The whole-window optimum turns them off: a chord step stops at the tolerance
    /// where a Newton step goes on to round-off, and the optimum's fuel is checked against its
    /// objective to 1e-6 ml.
    #[serde(default = "enabled")]
    pub chord_steps: bool,
    /// How far a Newton step's linear solves refine, as a share of `kkt_tolerance` in the
    /// KKT measure's units. Default 0.1: accurate enough for the KKT check that follows, and
    /// long horizons' first solves skip a refinement step. 0 refines to round-off (the
    /// whole-window optimum).
    #[serde(default = "default_linear_solve_accuracy")]
    pub linear_solve_accuracy: f64,
    /// The active-set Newton steps' linear algebra.
    #[serde(default)]
    pub kkt: KktSettings,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 30,
            kkt_tolerance: 1e-6,
            violation_tolerance: 1e-6,
            armijo: 1e-4,
            min_step: 1e-3,
            stall_iterations: default_stall_iterations(),
            stall_decrease: default_stall_decrease(),
            stall_kkt: default_stall_kkt(),
            active_set_newton: true,
            newton_passes_per_change: default_passes_per_change(),
            clarabel: ClarabelSettings { tolerance: 1e-9, iterative_refinement: false, ..ClarabelSettings::default() },
            max_newton_passes: default_max_newton_passes(),
            chord_steps: true,
            linear_solve_accuracy: default_linear_solve_accuracy(),
            kkt: KktSettings::default(),
        }
    }
}

fn enabled() -> bool {
    true
}

fn default_stall_iterations() -> u32 {
    3
}

fn default_stall_decrease() -> f64 {
    1e-4
}

fn default_stall_kkt() -> f64 {
    1e-3
}

fn default_passes_per_change() -> usize {
    3
}

fn default_max_newton_passes() -> usize {
    400
}

fn default_linear_solve_accuracy() -> f64 {
    0.1
}

impl SqpSettings {
    /// Checks every setting: at least 1 iteration, tolerances finite and > 0,
    /// `armijo` in (0, 0.5), `min_step` in (0, 1), `stall_decrease` finite and >= 0,
    /// `stall_kkt` finite and > 0, at least one Newton pass, the solve accuracy in [0, 1],
    /// the Clarabel and the KKT settings.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<()> {
        at_least_one("max_iterations", self.max_iterations as usize)?;
        positive("kkt_tolerance", self.kkt_tolerance)?;
        positive("violation_tolerance", self.violation_tolerance)?;
        if !(self.armijo > 0.0 && self.armijo < 0.5) {
            return Err(EcoError::param("armijo", format!("must lie in (0, 0.5), got {}", self.armijo)));
        }
        if !(self.min_step > 0.0 && self.min_step < 1.0) {
            return Err(EcoError::param("min_step", format!("must lie in (0, 1), got {}", self.min_step)));
        }
        non_negative("stall_decrease", self.stall_decrease)?;
        positive("stall_kkt", self.stall_kkt)?;
        at_least_one("max_newton_passes", self.max_newton_passes)?;
        if !(0.0..=1.0).contains(&self.linear_solve_accuracy) {
            return Err(EcoError::param(
                "linear_solve_accuracy",
                format!("must lie in [0, 1], got {}", self.linear_solve_accuracy),
            ));
        }
        self.kkt.validate()?;
        self.clarabel.validate()
    }
}

/// The active-set solver's linear algebra (`solver/eqp.rs`, `solver/stage_kkt.rs`): the
/// sparse LDL^T's regularisation and refinement, the repair of a dependent working set, and
/// the stage-wise factorisation's pivoting.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct KktSettings {
    /// Passes of the active-set correction before it gives up to the interior-point QP,
    /// unless the caller asks for more. Default 8.
    pub active_set_passes: usize,
    /// Static regularisation of the sparse LDL^T's diagonal (+ on variables, - on active
    /// rows). Default 1e-9.
    pub regularisation: f64,
    /// Refinement steps on the exact system, at most. Default 3.
    pub refinement_steps: usize,
    /// Refinement stops at this residual relative to the right-hand side, or when a step no
    /// longer halves the residual. Default 1e-14 (round-off is about 3e-16 of it).
    pub refinement_tolerance: f64,
    /// An active row further than this from its bound after a solve marks a dependent
    /// working set. Default 1e-9 (exact solves leave ~1e-15).
    pub dependent_row_tolerance: f64,
    /// Dependent rows tried one by one; more mean a set too far off to repair. Default 4.
    pub max_dependent_rows: usize,
    /// The stage-wise factorisation takes a pivot as zero below this, relative to the
    /// largest entry of its front. Default 1e-9.
    pub pivot_floor: f64,
    /// Unknowns a front may pass on beyond its ports before the stage-wise factorisation
    /// gives up (to the sparse LDL^T). Default 8.
    pub max_delayed_pivots: usize,
    /// When more rows are flagged than single moves could correct in all the passes, move
    /// every flagged row at once, for as long as that reduces their number. Default false;
    /// the QP planner's warm start: true (its QP is linear, so a bulk move cannot overshoot
    /// into a worse linearisation).
    pub bulk_moves: bool,
}

impl Default for KktSettings {
    fn default() -> Self {
        KktSettings {
            active_set_passes: 8,
            regularisation: 1e-9,
            refinement_steps: 3,
            refinement_tolerance: 1e-14,
            dependent_row_tolerance: 1e-9,
            max_dependent_rows: 4,
            pivot_floor: 1e-9,
            max_delayed_pivots: 8,
            bulk_moves: false,
        }
    }
}

impl KktSettings {
    /// Checks every setting: at least one pass, the tolerances and the regularisation
    /// finite and > 0.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<()> {
        at_least_one("kkt.active_set_passes", self.active_set_passes)?;
        [
            ("kkt.regularisation", self.regularisation),
            ("kkt.refinement_tolerance", self.refinement_tolerance),
            ("kkt.dependent_row_tolerance", self.dependent_row_tolerance),
            ("kkt.pivot_floor", self.pivot_floor),
        ]
        .into_iter()
        .try_for_each(|(name, x)| positive(name, x))
    }
}

/// A count that must be at least 1, else an error naming it.
fn at_least_one(name: &str, n: usize) -> Result<()> {
    if n == 0 {
        return Err(EcoError::param(name, "must be at least 1"));
    }
    Ok(())
}
