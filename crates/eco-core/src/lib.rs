//! ecotraj's core: energy-aware longitudinal trajectory planning for an automated vehicle
//! following a leader (eco-driving ACC). Pure Rust, f64 SI units throughout.
//!
//! - [`vehicle`], [`fuel`], [`ev`], [`road`], [`cycle`]: the model and its inputs;
//! - [`problem`]: the horizon problem; [`planner`]: the planners behind one trait;
//! - [`handle`]: a stateful planner for any host loop (SUMO, a vehicle stack);
//! - [`simulate`](mod@simulate): the closed loop; [`metrics`]: what a run is judged by;
//! - [`optimum`](mod@optimum): the clairvoyant whole-window optimum, the bound on any controller's fuel;
//! - [`score`](mod@score): scoring a driven trace with energy models the planner did not optimise.

// Every public item carries a doc comment; clippy's -D warnings (make lint) keeps it so.
#![warn(missing_docs)]

pub mod cycle;
pub mod error;
pub mod ev;
pub mod fit;
pub mod forecast;
pub mod fuel;
pub mod handle;
pub mod interrupt;
pub mod limits;
pub mod metrics;
pub mod optimum;
pub mod planner;
pub mod problem;
pub mod road;
pub mod safety;
pub mod scenarios;
pub mod score;
pub mod settings;
pub mod simulate;
mod solver;
pub mod sparse;
pub mod supervisor;
mod table;
pub mod terminal_cost;
pub mod vehicle;

pub use cycle::{Cycle, LeaderTrace};
pub use error::{EcoError, Result};
pub use forecast::Forecast;
pub use fuel::FuelModel;
pub use handle::PlannerHandle;
pub use interrupt::Interrupt;
pub use metrics::{ElectricMetrics, LeaderMetrics, RunMetrics, SolveStats, TravelMetrics};
pub use optimum::{
    optimum, optimum_from, optimum_interruptible, OptimumObjective, OptimumResult, OptimumSettings, OptimumStatus,
    WindowProblem,
};
pub use planner::{KktSettings, Plan, PlanStatus, Planner, QpPlanner, QpSettings, SqpPlanner, SqpSettings};
pub use problem::{GapBand, HorizonProblem, VehicleModel, Weights};
pub use road::Road;
pub use settings::ControllerSettings;
pub use simulate::{simulate, simulate_interruptible, simulate_observed, SimConfig, SimResult, Trajectory};
pub use sparse::ClarabelSettings;
pub use supervisor::{Command, Supervisor};
pub use terminal_cost::TerminalCost;
pub use vehicle::Vehicle;
