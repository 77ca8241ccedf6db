//! Scoring traces (`eco_core::score`): a trace's columns in, the scorer's per-step rates,
//! modes, gears and totals out as a dict (every field of eco-core's `Score`).

use eco_core::score::{scorer, EngineMapSettings, GearChoice, Trace, RUST_SCORERS};
use pyo3::prelude::*;

use crate::errors::to_py;
use crate::objects::{PyCycle, PyRoad, PyVehicle};
use crate::sim::{guard, to_py_value};

/// Scores one trace with a Rust scorer (`polynomial`, `engine-map`). `distance_m` replaces
/// the trace's integrated distance; `upshift_rad_s` makes the engine map shift on engine
/// speed instead of taking the most efficient gear; `cut_off` cuts the fuel on overrun.
#[pyfunction]
#[pyo3(signature = (vehicle, scorer_name, time, v, a, grade, *, distance_m=None, upshift_rad_s=None, cut_off=true))]
pub fn score_trace<'py>(
    py: Python<'py>,
    vehicle: PyRef<'py, PyVehicle>,
    scorer_name: &str,
    time: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    grade: Vec<f64>,
    distance_m: Option<f64>,
    upshift_rad_s: Option<f64>,
    cut_off: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let gear_choice = match upshift_rad_s {
        Some(w) => GearChoice::ShiftSchedule { upshift_rad_s: w },
        None => GearChoice::BestEfficiency,
    };
    let settings = EngineMapSettings { gear_choice, cut_off };
    let veh = vehicle.inner.clone();
    let name = scorer_name.to_string();
    let score = py
        .detach(move || {
            guard(|| {
                let mut trace = Trace::new(time, v, a, grade)?;
                if let Some(d) = distance_m {
                    trace = trace.with_distance(d)?;
                }
                scorer(&name, &veh, &settings)?.score(&trace)
            })
        })
        .map_err(PyErr::from)?;
    to_py_value(py, serde_json::to_value(&score))
}

/// The leader's trace over a window of `cycle` on `road` at step `dt`, as the simulator
/// accounts for its fuel: a dict of `time`, `v`, `a`, `grade` (lists) and `distance_m`.
#[pyfunction]
#[pyo3(signature = (cycle, road, dt, start, end))]
pub fn leader_trace<'py>(
    py: Python<'py>,
    cycle: PyRef<'py, PyCycle>,
    road: PyRef<'py, PyRoad>,
    dt: f64,
    start: f64,
    end: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let trace = Trace::leader(&cycle.inner, &road.inner, dt, Some((start, end))).map_err(to_py)?;
    to_py_value(py, serde_json::to_value(&trace))
}

/// Checks a trace's columns (the errors of `Trace::new`) without scoring it: the Python
/// scorers' traces go through the same checks as the Rust ones'.
#[pyfunction]
pub fn check_trace(time: Vec<f64>, v: Vec<f64>, a: Vec<f64>, grade: Vec<f64>) -> PyResult<()> {
    Trace::new(time, v, a, grade).map(|_| ()).map_err(to_py)
}

/// The names of the scorers computed in Rust.
#[pyfunction]
pub fn rust_scorer_names() -> Vec<&'static str> {
    RUST_SCORERS.to_vec()
}
