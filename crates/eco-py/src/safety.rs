//! The safety scenario library (`eco_core::scenarios`) for any planner: a Rust planner by name
//! or a Python planner, run in the Rust closed loop and checked against each scenario's
//! expectation.

use eco_core::scenarios::safety_scenarios;
use eco_core::{simulate_interruptible, EcoError as CoreError, Road, SimConfig};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;
use crate::objects::PyVehicle;
use crate::planner::AnyPlanner;
use crate::sim::{guard, python_interrupt, resolve_settings, take_interrupt, to_py_value};

/// The names of the library's scenarios, in order.
#[pyfunction]
pub fn safety_scenario_names() -> Vec<&'static str> {
    safety_scenarios().iter().map(|s| s.name).collect()
}

/// Runs one scenario of the library on a flat road and checks it; returns a dict with
/// `scenario`, `within_comfort`, `preset`, `forecast`, `terminal_cost`, `tracking_fade`,
/// `failures` (a list of the broken expectations, empty when the run passes) and `ego` (the
/// run's metrics). `forecast`, `terminal_cost` (names as in `simulate`) and `tracking_fade`
/// (s) override the preset's.
#[pyfunction]
#[pyo3(signature = (vehicle, scenario, planner, *, horizon=5.0, preset=None, forecast=None, terminal_cost=None,
                    tracking_fade=None))]
#[allow(clippy::too_many_arguments)]
pub fn run_safety_scenario<'py>(
    py: Python<'py>,
    vehicle: PyRef<'py, PyVehicle>,
    scenario: &str,
    planner: &Bound<'py, PyAny>,
    horizon: f64,
    preset: Option<String>,
    forecast: Option<String>,
    terminal_cost: Option<String>,
    tracking_fade: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let library = safety_scenarios();
    let Some(sc) = library.iter().find(|s| s.name == scenario) else {
        let known = library.iter().map(|s| s.name).collect::<Vec<_>>().join(", ");
        return Err(to_py(CoreError::UnknownName { kind: "safety scenario", name: scenario.to_string(), known }));
    };
    let mut planner = AnyPlanner::from_py(planner)?;
    let overrides = PyDict::new(py);
    overrides.set_item("forecast", forecast)?;
    overrides.set_item("terminal_cost", terminal_cost)?;
    overrides.set_item("tracking_fade", tracking_fade)?;
    let (preset_name, controller) = resolve_settings(&planner.name(), preset.as_deref(), Some(&overrides))?;
    let (forecast_label, cost_label, fade) = (
        controller.forecast.label(),
        eco_core::terminal_cost::terminal_cost_label(&controller.terminal_cost),
        controller.tracking_fade,
    );
    let config = SimConfig { horizon, d_init: sc.d_init, controller, ..Default::default() };
    let v = vehicle.inner.clone();
    let (stop, signal) = python_interrupt();
    let outcome = {
        let planner = &mut planner;
        py.detach(move || {
            guard(|| {
                simulate_interruptible(&v, &Road::flat(), &sc.cycle, &config, planner.as_dyn(), &mut |_, _| true, &stop)
            })
        })
    };
    if let Some(e) = take_interrupt(&signal).or_else(|| planner.take_error()) {
        return Err(e);
    }
    let run = outcome?;
    let out = PyDict::new(py);
    out.set_item("scenario", sc.name)?;
    out.set_item("within_comfort", sc.within_comfort)?;
    out.set_item("planner", &run.planner)?;
    out.set_item("preset", &preset_name)?;
    out.set_item("horizon_s", horizon)?;
    out.set_item("forecast", forecast_label)?;
    out.set_item("terminal_cost", cost_label)?;
    out.set_item("tracking_fade", fade)?;
    out.set_item("failures", sc.failures(&run))?;
    out.set_item("ego", to_py_value(py, serde_json::to_value(&run.ego))?)?;
    Ok(out)
}
