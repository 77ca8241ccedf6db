//! `simulate`: one closed-loop run in Rust with the GIL released, Ctrl-C honoured, and the
//! result as plain Python data (a summary dict and numpy arrays).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use eco_core::settings::{preset, ControllerSettings};
use eco_core::{simulate_interruptible, EcoError as CoreError, Interrupt, SimConfig, SimResult};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{invalid, to_py, InternalError};
use crate::objects::{default_window, PyCycle, PyRoad, PyVehicle};
use crate::planner::{problem_to_dict, AnyPlanner};
use crate::schema;

/// Time between two progress reports (the last step is always reported).
const PROGRESS_PERIOD: Duration = Duration::from_millis(200);

/// A stop request that checks Python's signals (Ctrl-C), re-attaching to the interpreter at
/// most once per `eco_core::interrupt::POLL_PERIOD`; the exception a signal handler raised
/// (KeyboardInterrupt) is kept in the returned slot, to be raised once the Rust work returns.
pub fn python_interrupt() -> (Interrupt, Arc<Mutex<Option<PyErr>>>) {
    let slot: Arc<Mutex<Option<PyErr>>> = Arc::new(Mutex::new(None));
    let kept = slot.clone();
    let interrupt = Interrupt::new(move || {
        Python::attach(|py| match py.check_signals() {
            Ok(()) => false,
            Err(e) => {
                *kept.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                true
            }
        })
    });
    (interrupt, slot)
}

/// The exception kept by [`python_interrupt`], if any.
pub fn take_interrupt(slot: &Mutex<Option<PyErr>>) -> Option<PyErr> {
    slot.lock().unwrap_or_else(|p| p.into_inner()).take()
}

/// Why Rust work did not return a value.
pub enum Failure {
    Core(CoreError),
    Panic(String),
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> PyErr {
        match f {
            Failure::Core(e) => to_py(e),
            Failure::Panic(m) => PyErr::new::<InternalError, _>(format!("internal error (please report): {m}")),
        }
    }
}

/// Runs `f`, turning a panic into a `Failure` so that nothing unwinds across the FFI boundary.
pub fn guard<T>(f: impl FnOnce() -> eco_core::Result<T>) -> Result<T, Failure> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(x)) => Ok(x),
        Ok(Err(e)) => Err(Failure::Core(e)),
        Err(payload) => Err(Failure::Panic(eco_core::error::panic_message(payload.as_ref()))),
    }
}

/// The flat settings dict's template (`schema`, the keys of `preset_settings`): every
/// optional field present (the terminal condition and cost, the forecast fade); the forecast and the terminal
/// cost may also be set by name.
static SETTINGS: schema::Template = schema::Template::with_named(
    |py| {
        let terminal_cost = Some(eco_core::TerminalCost::EndSpeed { weight: 1.0 });
        let tracking_fade = Some(1.0);
        schema::to_py(
            py,
            &ControllerSettings { terminal_cost, tracking_fade, ..preset("sqp").expect("the sqp preset exists") },
        )
    },
    &[
        schema::NamedField { key: "forecast", parse: |py, name| schema::to_py(py, &parse_forecast(name)?) },
        schema::NamedField { key: "terminal_cost", parse: |py, name| schema::to_py(py, &parse_terminal_cost(name)?) },
    ],
);

fn parse_forecast(name: &str) -> PyResult<eco_core::Forecast> {
    name.parse().map_err(to_py)
}

fn parse_terminal_cost(name: &str) -> PyResult<Option<eco_core::TerminalCost>> {
    eco_core::terminal_cost::parse_terminal_cost(name).map_err(to_py)
}

/// The settings a planner runs with, resolved here once for every binding: the preset
/// `preset` (default: the planner's, `eco_core::settings::default_preset`) with the keyword
/// overrides `overrides` laid over it, validated. The overrides are keys of
/// `preset_settings` (None: not given; `forecast` and `terminal_cost` also by name);
/// `UnknownNameError` for any other key.
pub fn resolve_settings(
    planner: &str,
    preset: Option<&str>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<(String, ControllerSettings)> {
    let name = preset.map_or_else(|| eco_core::settings::default_preset(planner, false).to_string(), str::to_string);
    let mut settings = self::preset(&name).map_err(to_py)?;
    if let Some(over) = overrides {
        if let Some((name, known)) = schema::unknown_key(over, &SETTINGS)? {
            return Err(to_py(CoreError::UnknownName { kind: "setting", name, known }));
        }
        let flat = schema::overlay(&schema::to_flat(over.py(), &settings, &SETTINGS)?, over, &SETTINGS)?;
        settings = schema::from_flat("", &flat, &SETTINGS)?;
    }
    settings.validate().map_err(to_py)?;
    Ok((name, settings))
}

/// Runs one closed loop. See `ecotraj.simulate` for the friendly front end.
#[pyfunction]
#[pyo3(signature = (vehicle, cycle, road, planner, *, horizon=5.0, dt=0.1, slope_prediction=true,
                    start=None, end=None, preset=None, d_init=50.0, leader_stops=true,
                    emergency_braking=true, record_problems_every=0, progress=None, **settings))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    vehicle: PyRef<'py, PyVehicle>,
    cycle: PyRef<'py, PyCycle>,
    road: PyRef<'py, PyRoad>,
    planner: &Bound<'py, PyAny>,
    horizon: f64,
    dt: f64,
    slope_prediction: bool,
    start: Option<f64>,
    end: Option<f64>,
    preset: Option<String>,
    d_init: f64,
    leader_stops: bool,
    emergency_braking: bool,
    record_problems_every: usize,
    progress: Option<Py<PyAny>>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut planner = AnyPlanner::from_py(planner)?;
    let (preset_name, controller) = resolve_settings(&planner.name(), preset.as_deref(), settings)?;
    let (ws, we) = default_window(&cycle);
    let window = (start.unwrap_or(ws), end.unwrap_or(we));
    let config = SimConfig {
        dt,
        horizon,
        window: Some(window),
        d_init,
        slope_prediction,
        leader_stops,
        emergency_braking,
        controller,
        record_problems_every,
    };
    let (v, c, r) = (vehicle.inner.clone(), cycle.inner.clone(), road.inner.clone());

    if let Some(cb) = &progress {
        if !cb.bind(py).is_callable() {
            return Err(invalid("progress", "must be a callable progress(step, steps) or None"));
        }
    }
    let (stop, signal) = python_interrupt();
    let mut progress_error: Option<PyErr> = None;
    let outcome = {
        let progress_error = &mut progress_error;
        let progress = &progress;
        let planner = &mut planner;
        py.detach(move || {
            let mut last_report = Instant::now();
            let mut observer = |step: usize, steps: usize| -> bool {
                let Some(cb) = progress else { return true };
                if step != steps && last_report.elapsed() < PROGRESS_PERIOD {
                    return true;
                }
                last_report = Instant::now();
                Python::attach(|py| match cb.call1(py, (step, steps)) {
                    Ok(_) => true,
                    Err(e) => {
                        *progress_error = Some(e);
                        false
                    }
                })
            };
            guard(|| simulate_interruptible(&v, &r, &c, &config, planner.as_dyn(), &mut observer, &stop))
        })
    };
    // A Python error (Ctrl-C, a progress callback's or planner's exception, a protocol
    // violation) wins over the Rust error it caused.
    if let Some(e) = take_interrupt(&signal).or(progress_error).or_else(|| planner.take_error()) {
        return Err(e);
    }
    let result = outcome?;
    result_to_dict(py, &result, &preset_name)
}

pub(crate) fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_u64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let items = a.iter().map(|x| json_to_py(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

pub(crate) fn to_py_value<'py>(
    py: Python<'py>,
    v: serde_json::Result<serde_json::Value>,
) -> PyResult<Bound<'py, PyAny>> {
    let v = v.map_err(|e| PyErr::new::<InternalError, _>(e.to_string()))?;
    json_to_py(py, &v)
}

fn result_to_dict<'py>(py: Python<'py>, r: &SimResult, preset_name: &str) -> PyResult<Bound<'py, PyDict>> {
    let cfg = &r.config;
    let ctl = &cfg.controller;
    let summary = PyDict::new(py);
    summary.set_item("vehicle", &r.vehicle)?;
    summary.set_item("cycle", &r.cycle)?;
    summary.set_item("road", &r.road)?;
    summary.set_item("planner", &r.planner)?;
    summary.set_item("horizon_s", cfg.horizon)?;
    summary.set_item("slope_prediction", cfg.slope_prediction)?;
    summary.set_item("ego", to_py_value(py, serde_json::to_value(&r.ego))?)?;
    summary.set_item("leader", to_py_value(py, serde_json::to_value(&r.leader))?)?;
    summary.set_item("window_s", vec![r.window.0, r.window.1])?;
    // The leader does not move in the window: L/100km (and the improvement) are undefined.
    summary.set_item("no_distance", r.leader.travel.distance_m <= 0.0)?;
    summary.set_item("dt_s", cfg.dt)?;
    summary.set_item("stages", cfg.stages())?;
    let settings = PyDict::new(py);
    settings.set_item("preset", preset_name)?;
    settings.update(settings_to_dict(py, ctl)?.as_mapping())?;
    settings.set_item("band", "d_min <= SL - (S + t_h V) <= d_max")?;
    settings.set_item("d_init", cfg.d_init)?;
    settings.set_item("leader_stops", cfg.leader_stops)?;
    // A result names its forecast and terminal cost (the settings' serde form has them as data).
    settings.set_item("forecast", ctl.forecast.label())?;
    settings.set_item("terminal_cost", eco_core::terminal_cost::terminal_cost_label(&ctl.terminal_cost))?;
    // `preview` reads the recorded leader's future: a result says so wherever it goes.
    settings.set_item("forecast_causal", ctl.forecast.is_causal())?;
    if let eco_core::Forecast::Learned { model: Some(m) } = ctl.forecast {
        settings.set_item("forecast_coefficients", m.coefficients.to_vec())?;
    }
    settings.set_item("emergency_braking", cfg.emergency_braking)?;
    summary.set_item("settings", settings)?;

    let t = &r.trajectory;
    let traj = PyDict::new(py);
    let f = |name: &str, x: &Vec<f64>| traj.set_item(name, PyArray1::from_slice(py, x));
    f("time", &t.time)?;
    f("s", &t.s)?;
    f("v", &t.v)?;
    f("a", &t.a)?;
    f("u", &t.u)?;
    f("b", &t.b)?;
    f("fuel_rate", &t.fuel_rate)?;
    f("battery_power_kw", &t.battery_power_kw)?;
    f("soc", &t.soc)?;
    f("gap", &t.gap)?;
    f("headway_term", &t.headway_term)?;
    f("leader_s", &t.leader_s)?;
    f("leader_v", &t.leader_v)?;
    f("grade", &t.grade)?;
    f("elevation", &t.elevation)?;
    f("solve_ms", &t.solve_ms)?;
    traj.set_item("status", t.status.iter().map(|s| s.as_str()).collect::<Vec<_>>())?;
    traj.set_item("iterations", PyArray1::from_vec(py, t.iterations.iter().map(|&i| i as i64).collect()))?;
    traj.set_item("qp_solves", PyArray1::from_vec(py, t.qp_solves.iter().map(|&i| i as i64).collect()))?;
    f("kkt_residual", &t.kkt_residual)?;
    traj.set_item("emergency", PyArray1::from_slice(py, &t.emergency))?;
    traj.set_item("clamped", PyArray1::from_slice(py, &t.clamped))?;

    let problems = PyList::empty(py);
    for p in &r.problems {
        problems.append(problem_to_dict(py, p)?)?;
    }
    let out = PyDict::new(py);
    out.set_item("summary", summary)?;
    out.set_item("trajectory", traj)?;
    out.set_item("problems", problems)?;
    Ok(out)
}

/// The settings of a named preset (`eco_core::settings::PRESET_NAMES`) as a dict: eco-core's
/// `ControllerSettings` in its flat serde form (each key documented on its field there),
/// the keys every settings keyword of the bindings takes. Raises `UnknownNameError` for any
/// other name.
#[pyfunction]
pub fn preset_settings<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    settings_to_dict(py, &preset(name).map_err(to_py)?)
}

/// Controller settings as a dict (the keys of `preset_settings`): eco-core's
/// `ControllerSettings` in its flat serde form.
pub fn settings_to_dict<'py>(py: Python<'py>, s: &ControllerSettings) -> PyResult<Bound<'py, PyDict>> {
    schema::to_flat(py, s, &SETTINGS)
}

/// A setting given by name (read by `parse`) or in its serde form (`preset_settings`'s);
/// a malformed form is an error naming `what`.
fn by_name_or_serde<T: serde::de::DeserializeOwned>(
    x: &Bound<'_, PyAny>,
    what: &str,
    parse: impl FnOnce(&str) -> PyResult<T>,
) -> PyResult<T> {
    match x.extract::<String>() {
        Ok(name) => parse(&name),
        Err(_) => pythonize::depythonize(x).map_err(|e| invalid(what, e.to_string())),
    }
}

/// The canonical name of a leader forecast (`eco_core::Forecast`) given by name or in its
/// serde form (`preset_settings`' `forecast`), checked: an unknown or malformed name or form
/// is an error naming what is known or wrong.
#[pyfunction]
pub fn forecast_label(forecast: &Bound<'_, PyAny>) -> PyResult<String> {
    let forecast = by_name_or_serde(forecast, "forecast", parse_forecast)?;
    forecast.validate().map_err(to_py)?;
    Ok(forecast.label())
}

/// The canonical name of a terminal cost (`eco_core::TerminalCost`, `none` for none) given
/// by name or in its serde form (`preset_settings`' `terminal_cost`, None for none), checked:
/// an unknown or malformed name or form is an error naming what is known or wrong.
#[pyfunction]
pub fn terminal_cost_label(cost: &Bound<'_, PyAny>) -> PyResult<String> {
    let cost = by_name_or_serde(cost, "terminal_cost", parse_terminal_cost)?;
    if let Some(c) = &cost {
        c.validate().map_err(to_py)?;
    }
    Ok(eco_core::terminal_cost::terminal_cost_label(&cost))
}

/// The preset a planner runs with unless told otherwise; with `paper`, the paper preset of
/// the same problem (`eco_core::settings::default_preset`).
#[pyfunction]
#[pyo3(signature = (planner, paper=false))]
pub fn default_preset(planner: &str, paper: bool) -> &'static str {
    eco_core::settings::default_preset(planner, paper)
}

/// The preset names, default presets first.
#[pyfunction]
pub fn preset_names() -> Vec<&'static str> {
    eco_core::settings::PRESET_NAMES.to_vec()
}
