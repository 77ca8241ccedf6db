//! ecotraj's Python bindings (`ecotraj._core`): conversions, numpy arrays, errors mapped to
//! one exception hierarchy, the GIL released around the Rust closed loop, and a Python object
//! accepted as an eco-core `Planner`. Nothing here models or solves anything: that is eco-core.

use pyo3::prelude::*;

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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<objects::PyVehicle>()?;
    m.add_class::<objects::PyRoad>()?;
    m.add_class::<objects::PyCycle>()?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::preset_settings, m)?)?;
    m.add_function(wrap_pyfunction!(sim::default_preset, m)?)?;
    m.add_function(wrap_pyfunction!(sim::forecast_label, m)?)?;
    m.add_function(wrap_pyfunction!(sim::terminal_cost_label, m)?)?;
    m.add_function(wrap_pyfunction!(sim::preset_names, m)?)?;
    m.add_function(wrap_pyfunction!(optimum::optimum, m)?)?;
    m.add_function(wrap_pyfunction!(planner::planner_names, m)?)?;
    m.add_function(wrap_pyfunction!(planner::solve_horizon, m)?)?;
    m.add_function(wrap_pyfunction!(planner::protocol_problem, m)?)?;
    m.add_class::<handle::PyPlanner>()?;
    m.add_function(wrap_pyfunction!(handle::horizon_problem, m)?)?;
    m.add_function(wrap_pyfunction!(handle::run_metrics, m)?)?;
    fit::register(m)?;
    bench::register(m)?;
    score::register(m)?;
    safety::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
