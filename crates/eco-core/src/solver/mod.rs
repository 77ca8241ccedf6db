//! The SQP engine under the SQP planner (`planner::sqp`) and the whole-window optimum
//! (`optimum`), and the active-set machinery the QP planner shares. A model (the variables,
//! rows, objective and derivatives of one problem) sits behind [`sqp::SqpModel`]; nothing here
//! knows which problem it solves.
//!
//! One plan, as the engine runs it (`sqp::SqpCore::run`):
//!
//! ```text
//! evaluate f, grad f, c(x) at the warm start x (the previous plan shifted one stage)
//! if the caller has a guessed active set (warm_start::shift_active_set):
//!     newton_steps on it                          # often the whole plan: no QP at all
//!     if KKT <= tol: return converged
//! while iterations < max_iterations:
//!     qp_step: the QP in the step with the convexified Hessian (band::convexify), Clarabel
//!     line_search: backtrack on the exact penalty f + nu ||c(x)+||_1
//!     accept_step: move, multipliers a step-length of the way to the QP's
//!     if the full step was taken: newton_phase on the QP's active set
//!     if KKT <= tol: return converged
//!     if stall_iterations QP steps in a row promised a negligible merit decrease
//!         near a solution (KKT <= stall_kkt): return max_iterations (stalled)
//! return max_iterations (the last accepted iterate)
//!
//! newton_steps: repeat while each step cuts the KKT residual tenfold
//!     solve the equality-constrained QP on the active set with the exact Hessian
//!         (eqp::EqpSolver, factored stage by stage: stage_kkt), correcting the set one row
//!         each way a pass where a multiplier turns negative or a bound is crossed
//!     chord steps first, on the last step's factors, while they are the current set's
//!     a refused step gets a second-order correction (one chord step) before it is dropped
//! ```
//!
//! Every knob of the engine is a field of [`settings::SqpSettings`] (its linear algebra's of
//! [`settings::KktSettings`]), documented with its default and checked by `validate`.
//!
//! The heuristics, and why each is there:
//! - **Newton first from the shifted active set**: in closed loop the active set barely moves
//!   from one plan to the next, so one sparse factorisation replaces an interior-point QP.
//!   Its correction may take as many passes as the planner's last QP took interior-point
//!   iterations (`warm_start::correction_passes`; the planner keeps that count with its warm
//!   start), since a pass costs less than an iteration.
//! - **Newton phase after a full QP step**: the QP's Hessian is convexified and its
//!   linearisation leaves the nonlinear rows off; exact Newton steps on its active set
//!   converge quadratically where further QPs would creep.
//! - **Passes per changed row** (`SqpSettings::newton_passes_per_change`): a cold QP far from
//!   the solution changes tens of rows and the correction moves about one a pass.
//! - **Second-order correction** of a refused Newton step: the rows' curvature times the
//!   step squared (the Maratos effect) can leave active rows off their bounds, which with the
//!   band's large multipliers outweighs what the step gained.
//! - **Chord steps**: after a Newton step the nonlinear rows are off by the step squared; a
//!   few triangular solves on the same factors remove most of it.
//! - **A stalled plan stops** (`SqpSettings::stall_iterations`): at a degenerate solution the
//!   exact-Hessian Newton step can be refused or alternate one weakly active row in and out,
//!   and the convexified QPs alone then creep by 1e-7 to 1e-5 of the merit an iteration.
//! - **Dependent working sets lose a row** (`eqp`): where a traction limit meets a_max both
//!   rows fix the same acceleration, and the regularised factors would give a compromise that
//!   is no KKT point.

pub(crate) mod band;
pub(crate) mod eqp;
pub(crate) mod settings;
pub(crate) mod sqp;
mod stage_kkt;
pub(crate) mod stage_rows;
pub(crate) mod status;
pub(crate) mod warm_start;

/// Whether the solvers log their iterations and active-set passes to stderr: the
/// `ECOTRAJ_SQP_TRACE` environment variable, read when a solver is set up, never per solve.
pub(crate) fn trace_from_env() -> bool {
    std::env::var_os("ECOTRAJ_SQP_TRACE").is_some()
}
