//! ecotraj's Python bindings (`ecotraj._core`): conversions, numpy arrays, errors mapped to
//! one exception hierarchy, the GIL released around the Rust closed loop, and a Python object
//! accepted as an eco-core `Planner`. Nothing here models or solves anything: that is eco-core.

mod arrays;
mod bench;
mod errors;
mod fit;
mod handle;
mod objects;
mod optimum;
mod planner;
mod safety;
mod schema;
mod score;
mod sim;

// The module's whole API in one place: the exceptions, the classes and the functions.
#[pyo3::pymodule]
mod _core {
    use pyo3::prelude::*;

    #[pymodule_export]
    use crate::bench::solve_sequence;
    #[pymodule_export]
    use crate::errors::{
        DataError, EcoError, InternalError, InvalidParameterError, PlannerError, SolverError, UnknownNameError,
    };
    #[pymodule_export]
    use crate::fit::{fit_fuel_model, fit_motor_loss, load_fuel_model, truck_drivetrain_toml};
    #[pymodule_export]
    use crate::handle::{horizon_problem, run_metrics, PyPlanner};
    #[pymodule_export]
    use crate::objects::{PyCycle, PyRoad, PyVehicle};
    #[pymodule_export]
    use crate::optimum::optimum;
    #[pymodule_export]
    use crate::planner::{planner_names, protocol_problem, solve_horizon};
    #[pymodule_export]
    use crate::safety::{run_safety_scenario, safety_scenario_names};
    #[pymodule_export]
    use crate::score::{check_trace, leader_trace, rust_scorer_names, score_trace};
    #[pymodule_export]
    use crate::sim::{default_preset, forecast_label, preset_names, preset_settings, simulate, terminal_cost_label};

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
