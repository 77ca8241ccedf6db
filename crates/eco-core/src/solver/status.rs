//! How a solve ended, as every planner and the whole-window optimum report it.

use serde::{Deserialize, Serialize};

/// How a solve ended. Not converging is an outcome, not an error. Its serde form is the
/// name [`PlanStatus::as_str`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum PlanStatus {
    /// Solved to tolerance with the gap band met.
    #[default]
    Converged,
    /// Solved to tolerance, but the gap band could not be met: the plan minimises the
    /// violation (exact L1 penalty) and `Plan::gap_violation` says by how much.
    InfeasibleSoftened,
    /// Iteration limit reached, or the iterates stalled short of the tolerance
    /// (`SqpSettings::stall_iterations`, a refused line search); the plan is the best iterate.
    MaxIterations,
    /// The solver failed; the plan must not be used (the simulator falls back).
    Failed,
}

impl PlanStatus {
    /// Whether the plan may be executed.
    pub fn is_usable(self) -> bool {
        !matches!(self, PlanStatus::Failed)
    }

    /// The status's name as results record it: `converged`, `infeasible_softened`,
    /// `max_iterations` or `failed`.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanStatus::Converged => "converged",
            PlanStatus::InfeasibleSoftened => "infeasible_softened",
            PlanStatus::MaxIterations => "max_iterations",
            PlanStatus::Failed => "failed",
        }
    }

    /// The status of a name written by [`PlanStatus::as_str`]; None for any other.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "converged" => PlanStatus::Converged,
            "infeasible_softened" => PlanStatus::InfeasibleSoftened,
            "max_iterations" => PlanStatus::MaxIterations,
            "failed" => PlanStatus::Failed,
            _ => return None,
        })
    }
}
