//! The fuel fit (`eco_core::fit`): an engine map and a drivetrain in, the report and the
//! model file's text out, with the GIL released while Rust samples and solves.

use std::path::PathBuf;

use eco_core::fit::{fit, Drivetrain, EngineMap, FitSettings, LowSpeed, Sampling};
use eco_core::FuelModel;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{invalid, to_py};
use crate::sim::guard;

fn sampling_from(name: &str) -> PyResult<Sampling> {
    match name {
        "physical" => Ok(Sampling::Physical),
        "paper-code" | "paper_code" | "paper" => Ok(Sampling::PaperCode),
        other => Err(to_py(eco_core::EcoError::UnknownName {
            kind: "fit sampling",
            name: other.into(),
            known: "physical, paper-code".into(),
        })),
    }
}

fn low_speed_from(name: &str) -> PyResult<LowSpeed> {
    match name {
        "drop" => Ok(LowSpeed::Drop),
        "slip-clutch" | "slip_clutch" => Ok(LowSpeed::SlipClutch),
        other => Err(to_py(eco_core::EcoError::UnknownName {
            kind: "fit low-speed rule",
            name: other.into(),
            known: "drop, slip-clutch".into(),
        })),
    }
}

/// Fits F(v, u) from an engine map (Algorithm 1 and least squares).
///
/// `map` and `max_torque` are CSV paths (both or neither: neither is the shipped truck
/// engine); `drivetrain` a TOML path or `None` (the truck's). Returns the report as a dict
/// (every field of eco-core's `FitReport`, `gear_map` as lists) and the MODEL.json text.
#[pyfunction]
#[pyo3(signature = (map=None, max_torque=None, drivetrain=None, *, constrained=true,
                    sampling="physical", low_speed="drop", speed_range=None, speed_points=None,
                    accel_range=None, accel_points=None, rate_floor=None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_fuel_model<'py>(
    py: Python<'py>,
    map: Option<PathBuf>,
    max_torque: Option<PathBuf>,
    drivetrain: Option<PathBuf>,
    constrained: bool,
    sampling: &str,
    low_speed: &str,
    speed_range: Option<(f64, f64)>,
    speed_points: Option<usize>,
    accel_range: Option<(f64, f64)>,
    accel_points: Option<usize>,
    rate_floor: Option<f64>,
) -> PyResult<(Bound<'py, PyAny>, String)> {
    let d = FitSettings::default();
    let settings = FitSettings {
        constrained,
        sampling: sampling_from(sampling)?,
        low_speed: low_speed_from(low_speed)?,
        speed_range: speed_range.unwrap_or(d.speed_range),
        speed_points: speed_points.unwrap_or(d.speed_points),
        accel_range: accel_range.unwrap_or(d.accel_range),
        accel_points: accel_points.unwrap_or(d.accel_points),
        rate_floor,
        ..d
    };
    let (map, max_torque) = match (map, max_torque) {
        (Some(m), Some(t)) => (Some(m), Some(t)),
        (None, None) => (None, None),
        (Some(_), None) => {
            return Err(invalid("max_torque", "an engine map needs its full-load curve (max_torque CSV)"))
        }
        (None, Some(_)) => return Err(invalid("map", "a full-load curve was given without its engine map (map CSV)")),
    };
    let (report, model) = py.detach(|| {
        guard(|| {
            let engine = match (&map, &max_torque) {
                (Some(m), Some(t)) => EngineMap::from_files(m, t)?,
                _ => EngineMap::truck(),
            };
            let dt = match &drivetrain {
                Some(p) => Drivetrain::from_file(p)?,
                None => Drivetrain::truck(),
            };
            let r = fit(&engine, &dt, &settings)?;
            Ok((r.to_json(), r.to_model_json()))
        })
    })?;
    let dict = py.import("json")?.call_method1("loads", (report,))?;
    Ok((dict, model))
}

/// Reads a fitted-model file (MODEL.json, or any JSON object with `o`, `c`, `idle_rate`):
/// `{"o": [5], "c": [3], "idle_rate": float}`, validated.
#[pyfunction]
pub fn load_fuel_model<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let m = py.detach(|| FuelModel::load_json(&path)).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("o", m.o.to_vec())?;
    d.set_item("c", m.c.to_vec())?;
    d.set_item("idle_rate", m.idle_rate)?;
    Ok(d)
}

/// Fits the motor, inverter and reduction loss model k1..k5 (`eco_core::ev::MotorLoss`) to a
/// motor map CSV (`speed_rad_s,torque_nm` and `loss_w` or `efficiency`); returns the fit
/// (`loss`, `points`, `rms_error_w`, `max_error_w`, `max_loss_w`) as a dict.
#[pyfunction]
pub fn fit_motor_loss<'py>(py: Python<'py>, map: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let fit = py
        .detach(|| {
            let m = eco_core::ev::MotorMap::from_csv(&map)?;
            eco_core::ev::fit_motor_loss(&m, &map)
        })
        .map_err(to_py)?;
    crate::sim::to_py_value(py, serde_json::to_value(fit))
}

/// The truck's drivetrain TOML shipped with ecotraj: a template for `fit_fuel_model(drivetrain=...)`.
#[pyfunction]
pub fn truck_drivetrain_toml() -> &'static str {
    eco_core::fit::drivetrain::TRUCK_TOML
}
