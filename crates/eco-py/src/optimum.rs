//! `optimum`: the clairvoyant whole-window optimum in Rust with the GIL released; the result
//! as plain Python data (a summary dict, numpy arrays, and the problem's data for an
//! independent solver).

use eco_core::{optimum_interruptible, OptimumObjective, OptimumSettings, OptimumStatus, SimConfig, WindowProblem};
use numpy::PyArray1;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;
use crate::objects::{default_window, PyCycle, PyRoad, PyVehicle};
use crate::schema;
use crate::sim::{guard, python_interrupt, resolve_settings, take_interrupt, to_py_value};

/// The closed loop's conventions for a window: the preset's limits and band, overridden.
fn config(
    cycle: &PyCycle,
    dt: f64,
    start: Option<f64>,
    end: Option<f64>,
    preset_name: &str,
    overrides: Option<&Bound<'_, PyDict>>,
    d_init: f64,
) -> PyResult<SimConfig> {
    let (_, c) = resolve_settings("sqp", Some(preset_name), overrides)?;
    let (ws, we) = default_window(cycle);
    Ok(SimConfig {
        dt,
        window: Some((start.unwrap_or(ws), end.unwrap_or(we))),
        d_init,
        controller: c,
        ..Default::default()
    })
}

/// The whole-window optimum. See `ecotraj.optimum` for the front end.
#[pyfunction]
#[pyo3(signature = (vehicle, cycle, road, *, objective="fuel", dt=0.1, start=None, end=None, preset="sqp",
                    d_init=50.0, regularisation=1e-2, max_iterations=200, problem_only=false, **settings))]
pub fn optimum<'py>(
    py: Python<'py>,
    vehicle: PyRef<'py, PyVehicle>,
    cycle: PyRef<'py, PyCycle>,
    road: PyRef<'py, PyRoad>,
    objective: &str,
    dt: f64,
    start: Option<f64>,
    end: Option<f64>,
    preset: &str,
    d_init: f64,
    regularisation: f64,
    max_iterations: u32,
    problem_only: bool,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let objective = OptimumObjective::parse(objective).map_err(to_py)?;
    let cfg = config(&cycle, dt, start, end, preset, settings, d_init)?;
    let mut settings = OptimumSettings { objective, regularisation, ..Default::default() };
    settings.sqp.max_iterations = max_iterations;
    let (v, c, r) = (vehicle.inner.clone(), cycle.inner.clone(), road.inner.clone());
    let out = PyDict::new(py);
    let (problem, _, _) = WindowProblem::new(&v, &r, &c, &cfg, &settings).map_err(to_py)?;
    out.set_item("problem", to_py_value(py, serde_json::to_value(&problem))?)?;
    if problem_only {
        return Ok(out);
    }
    let (stop, signal) = python_interrupt();
    let outcome = py.detach(|| guard(|| optimum_interruptible(&v, &r, &c, &cfg, &settings, &stop)));
    // A signal that arrived after the last poll is taken now, before numpy is touched (a
    // pending KeyboardInterrupt made numpy's import fail: a panic, exit 1).
    let interrupted = take_interrupt(&signal).or_else(|| py.check_signals().err());
    let result = match (outcome, interrupted) {
        (Ok(result), interrupted) => (result, interrupted),
        (Err(_), Some(e)) => return Err(e),
        (Err(e), None) => return Err(e.into()),
    };
    let (result, interrupted) = result;
    if result.status == OptimumStatus::Interrupted && interrupted.is_none() {
        return Err(PyKeyboardInterrupt::new_err("the optimum was interrupted"));
    }
    // The summary is eco-core's OptimumResult in its serde form but for the trajectory (the
    // arrays below), the ego's headline figures at the top and the run's names; the metrics
    // as in `simulate` (JSON semantics: an undefined figure is None).
    let summary = schema::to_py(py, &result)?.cast_into::<PyDict>()?;
    for key in ["trajectory", "window", "ego", "leader"] {
        summary.del_item(key)?;
    }
    let ego = schema::to_py(py, &result.ego)?;
    for key in ["fuel_ml", "distance_m", "l_per_100km", "mean_speed_m_s"] {
        summary.set_item(key, ego.get_item(key)?)?;
    }
    summary.set_item("vehicle", &v.name)?;
    summary.set_item("cycle", &c.name)?;
    summary.set_item("road", r.name())?;
    summary.set_item("window_s", vec![result.window.0, result.window.1])?;
    summary.set_item("dt_s", dt)?;
    summary.set_item("steps", result.trajectory.time.len())?;
    summary.set_item("ego", to_py_value(py, serde_json::to_value(&result.ego))?)?;
    summary.set_item("leader", to_py_value(py, serde_json::to_value(&result.leader))?)?;
    // The trajectory's series of the closed loop's that a window has, as numpy arrays.
    let series = schema::to_py(py, &result.trajectory)?;
    let traj = PyDict::new(py);
    let keys = "time s v a u b fuel_rate gap headway_term leader_s leader_v grade elevation";
    for key in keys.split(' ') {
        traj.set_item(key, PyArray1::from_vec(py, series.get_item(key)?.extract::<Vec<f64>>()?))?;
    }
    out.set_item("summary", summary)?;
    out.set_item("trajectory", traj)?;
    // Ctrl-C raises KeyboardInterrupt; what the solve reached (the last accepted iterate, or
    // the whole result if the signal came as it ended) rides on it as `.result`.
    if let Some(e) = interrupted {
        e.value(py).setattr("result", &out)?;
        return Err(e);
    }
    Ok(out)
}
