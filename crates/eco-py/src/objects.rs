//! Vehicle, Road and Cycle: thin Python classes around the eco-core values.

use eco_core::ev::ElectricDrive;
use eco_core::{Cycle, FuelModel, Road, Vehicle};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::errors::{invalid, to_py};

/// `f` at a float (a float back) or at each value of a 1-D array (an array back), as the
/// grade/elevation helpers take.
fn map_values<'py>(name: &str, x: &Bound<'py, PyAny>, f: impl Fn(f64) -> f64) -> PyResult<Bound<'py, PyAny>> {
    let py = x.py();
    let ndim: usize = py.import("numpy")?.call_method1("ndim", (x,))?.extract()?;
    if ndim == 0 {
        let v: f64 = x.extract().map_err(|_| invalid(name, "must be a number or a 1-D array of numbers"))?;
        return Ok(f(v).into_pyobject(py)?.into_any());
    }
    let out: Vec<f64> = vec_from(name, x)?.into_iter().map(f).collect();
    Ok(PyArray1::from_vec(py, out).into_any())
}

/// A number (int or float, not a bool: `"mass": true` is no 1 kg vehicle), else an
/// `InvalidParameterError` naming `name`.
pub fn number(name: &str, x: &Bound<'_, PyAny>) -> PyResult<f64> {
    if x.is_instance_of::<PyBool>() {
        return Err(invalid(name, format!("must be a number, got the boolean {x}")));
    }
    x.extract::<f64>().map_err(|_| {
        let ty = x.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        invalid(name, format!("must be a number, got {ty} {}", x.repr().map(|r| r.to_string()).unwrap_or_default()))
    })
}

/// A string, else an `InvalidParameterError` naming `name`.
pub fn text(name: &str, x: &Bound<'_, PyAny>) -> PyResult<String> {
    x.extract::<String>().map_err(|_| invalid(name, "must be a string"))
}

fn vec_from(name: &str, a: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    crate::arrays::f64_vec(a)?.map_err(|reason| invalid(name, reason))
}

// ---------------------------------------------------------------------------------------------

/// A vehicle: body, resistance, actuator limits and fuel model (SI units).
///
/// `Vehicle(...)` builds a custom vehicle from every parameter; `Vehicle.preset("truck",
/// mass=...)` starts from a preset; `v.replace(...)` changes some parameters. Every
/// construction is validated.
///
/// Parameters (keyword only): `mass` (kg), `frontal_area` (m^2), `drag_coefficient` (-),
/// `rolling_resistance` (-), `v_max` (m/s), `u_max` (traction acceleration limit, m/s^2),
/// `fuel_o` (o0..o4 of the fuel polynomial, ml/s per (m/s)^k), `fuel_c` (c0..c2, ml/s per
/// m/s^2 per (m/s)^k), `idle_rate` (ml/s); optional `b_max` (brake deceleration limit,
/// m/s^2, default 5), `air_density` (kg/m^3, default 1.184), `gravity` (m/s^2, default
/// 9.81), `name` (default `custom`). The read-only attributes carry the same names, and
/// `k1` (1/m), `k2`, `k3` (m/s^2) of the resistance R(v, theta).
///
/// Raises `InvalidParameterError` naming a parameter that is missing, not a number, or out
/// of its physical range; `UnknownNameError` for an unknown preset or parameter name.
#[pyclass(name = "Vehicle", module = "ecotraj._core", frozen)]
#[derive(Clone)]
pub struct PyVehicle {
    pub inner: Vehicle,
}

const VEHICLE_KEYS: &[&str] = &[
    "name",
    "mass",
    "frontal_area",
    "air_density",
    "drag_coefficient",
    "rolling_resistance",
    "gravity",
    "v_max",
    "u_max",
    "b_max",
    "fuel_o",
    "fuel_c",
    "idle_rate",
    "electric",
];

/// The vehicle's `electric` block with the keys of `val` (a dict, or None for a combustion
/// vehicle) laid over it: a partial block changes those fields of an EV preset's.
fn electric_from(current: Option<ElectricDrive>, val: &Bound<'_, PyAny>) -> PyResult<Option<ElectricDrive>> {
    let py = val.py();
    let given: String = py
        .import("json")?
        .call_method1("dumps", (val,))
        .map_err(|e| invalid("vehicle.electric", e.to_string()))?
        .extract()?;
    let given: serde_json::Value =
        serde_json::from_str(&given).map_err(|e| invalid("vehicle.electric", e.to_string()))?;
    let serde_json::Value::Object(fields) = given else {
        return Err(invalid("vehicle.electric", "must be a dict of the electric powertrain's parameters"));
    };
    let mut merged = match current {
        Some(e) => serde_json::to_value(e).map_err(|e| invalid("vehicle.electric", e.to_string()))?,
        None => serde_json::Value::Object(Default::default()),
    };
    for (k, x) in fields {
        match (merged.get_mut(&k), x) {
            (Some(serde_json::Value::Object(inner)), serde_json::Value::Object(update)) => inner.extend(update),
            (_, x) => {
                merged[k] = x;
            }
        }
    }
    serde_json::from_value(merged).map(Some).map_err(|e| invalid("vehicle.electric", e.to_string()))
}

fn apply_overrides(mut v: Vehicle, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vehicle> {
    let Some(kw) = overrides else { return Ok(v) };
    for (k, val) in kw.iter() {
        let key: String = k.extract()?;
        if val.is_none() {
            continue;
        }
        let num = |name: &str| -> PyResult<f64> { number(&format!("vehicle.{name}"), &val) };
        match key.as_str() {
            "name" => v.name = text("vehicle.name", &val)?,
            "mass" => v.mass = num("mass")?,
            "frontal_area" => v.frontal_area = num("frontal_area")?,
            "air_density" => v.air_density = num("air_density")?,
            "drag_coefficient" => v.drag_coefficient = num("drag_coefficient")?,
            "rolling_resistance" => v.rolling_resistance = num("rolling_resistance")?,
            "gravity" => v.gravity = num("gravity")?,
            "v_max" => v.v_max = num("v_max")?,
            "u_max" => v.u_max = num("u_max")?,
            "b_max" => v.b_max = num("b_max")?,
            "idle_rate" => v.fuel.idle_rate = num("idle_rate")?,
            "electric" => v.electric = electric_from(v.electric, &val)?,
            "fuel_o" => {
                let o = vec_from("vehicle.fuel_o", &val)?;
                v.fuel.o = o.try_into().map_err(|o: Vec<f64>| {
                    invalid("vehicle.fuel_o", format!("needs 5 coefficients o0..o4, got {}", o.len()))
                })?;
            }
            "fuel_c" => {
                let c = vec_from("vehicle.fuel_c", &val)?;
                v.fuel.c = c.try_into().map_err(|c: Vec<f64>| {
                    invalid("vehicle.fuel_c", format!("needs 3 coefficients c0..c2, got {}", c.len()))
                })?;
            }
            other => {
                return Err(to_py(eco_core::EcoError::UnknownName {
                    kind: "vehicle parameter",
                    name: other.into(),
                    known: VEHICLE_KEYS.join(", "),
                }))
            }
        }
    }
    Ok(v)
}

#[pymethods]
impl PyVehicle {
    #[new]
    #[pyo3(signature = (*, mass=None, frontal_area=None, drag_coefficient=None, rolling_resistance=None,
                        v_max=None, u_max=None, fuel_o=None, fuel_c=None, idle_rate=None, b_max=None,
                        air_density=None, gravity=None, name=None, electric=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        mass: Option<&Bound<'_, PyAny>>,
        frontal_area: Option<&Bound<'_, PyAny>>,
        drag_coefficient: Option<&Bound<'_, PyAny>>,
        rolling_resistance: Option<&Bound<'_, PyAny>>,
        v_max: Option<&Bound<'_, PyAny>>,
        u_max: Option<&Bound<'_, PyAny>>,
        fuel_o: Option<&Bound<'_, PyAny>>,
        fuel_c: Option<&Bound<'_, PyAny>>,
        idle_rate: Option<&Bound<'_, PyAny>>,
        b_max: Option<&Bound<'_, PyAny>>,
        air_density: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
        name: Option<&Bound<'_, PyAny>>,
        electric: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        // Every parameter is checked here (not by the signature) so that a missing or
        // mistyped one is an InvalidParameterError naming it, never a TypeError.
        let electric = match electric {
            Some(e) if !e.is_none() => electric_from(None, e)?,
            _ => None,
        };
        let mut required = vec![
            ("mass", mass),
            ("frontal_area", frontal_area),
            ("drag_coefficient", drag_coefficient),
            ("rolling_resistance", rolling_resistance),
            ("v_max", v_max),
            ("u_max", u_max),
        ];
        // A battery-electric vehicle has no fuel model.
        if electric.is_none() {
            required.extend([("fuel_o", fuel_o), ("fuel_c", fuel_c), ("idle_rate", idle_rate)]);
        }
        let missing: Vec<&str> = required.iter().filter(|(_, x)| x.is_none()).map(|(n, _)| *n).collect();
        if !missing.is_empty() {
            return Err(invalid(
                "vehicle",
                format!(
                    "missing {} (a custom vehicle needs every one of {}; or start from a preset)",
                    missing.join(", "),
                    required.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                ),
            ));
        }
        let req = |k: &str, x: Option<&Bound<'_, PyAny>>| number(&format!("vehicle.{k}"), x.expect("checked above"));
        let opt = |k: &str, x: Option<&Bound<'_, PyAny>>, default: f64| match x {
            Some(x) if !x.is_none() => number(&format!("vehicle.{k}"), x),
            _ => Ok(default),
        };
        let fuel = match (&electric, fuel_o, fuel_c, idle_rate) {
            (None, Some(fuel_o), Some(fuel_c), Some(idle_rate)) => {
                let o = vec_from("vehicle.fuel_o", fuel_o)?;
                let c = vec_from("vehicle.fuel_c", fuel_c)?;
                let o: [f64; 5] = o.try_into().map_err(|o: Vec<f64>| {
                    invalid("vehicle.fuel_o", format!("needs 5 coefficients o0..o4, got {}", o.len()))
                })?;
                let c: [f64; 3] = c.try_into().map_err(|c: Vec<f64>| {
                    invalid("vehicle.fuel_c", format!("needs 3 coefficients c0..c2, got {}", c.len()))
                })?;
                FuelModel { o, c, idle_rate: number("vehicle.idle_rate", idle_rate)? }
            }
            _ => FuelModel::none(),
        };
        let inner = Vehicle {
            name: match name {
                Some(n) if !n.is_none() => text("vehicle.name", n)?,
                _ => "custom".to_string(),
            },
            mass: req("mass", mass)?,
            frontal_area: req("frontal_area", frontal_area)?,
            air_density: opt("air_density", air_density, 1.184)?,
            drag_coefficient: req("drag_coefficient", drag_coefficient)?,
            rolling_resistance: req("rolling_resistance", rolling_resistance)?,
            gravity: opt("gravity", gravity, 9.81)?,
            v_max: req("v_max", v_max)?,
            u_max: req("u_max", u_max)?,
            b_max: opt("b_max", b_max, 5.0)?,
            fuel,
            electric,
        };
        inner.validate().map_err(to_py)?;
        Ok(PyVehicle { inner })
    }

    /// A preset (`sedan` or `truck`), optionally with some parameters changed (the keywords of
    /// `Vehicle(...)`); `UnknownNameError` for an unknown preset or parameter,
    /// `InvalidParameterError` for a value out of range.
    #[staticmethod]
    #[pyo3(signature = (name, **overrides))]
    fn preset(name: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let v = apply_overrides(Vehicle::preset(name).map_err(to_py)?, overrides)?;
        v.validate().map_err(to_py)?;
        Ok(PyVehicle { inner: v })
    }

    /// The paper's sedan.
    #[staticmethod]
    fn sedan() -> Self {
        PyVehicle { inner: Vehicle::sedan() }
    }

    /// The paper's truck.
    #[staticmethod]
    fn truck() -> Self {
        PyVehicle { inner: Vehicle::truck() }
    }

    /// A copy with some parameters changed (the keywords of `Vehicle(...)`, validated);
    /// `UnknownNameError` for an unknown parameter, `InvalidParameterError` for a value out of
    /// range.
    #[pyo3(signature = (**overrides))]
    fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let v = apply_overrides(self.inner.clone(), overrides)?;
        v.validate().map_err(to_py)?;
        Ok(PyVehicle { inner: v })
    }

    /// Every parameter as a dict (the keys `Vehicle(...)` and `replace` take).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let v = &self.inner;
        let d = PyDict::new(py);
        d.set_item("name", &v.name)?;
        d.set_item("mass", v.mass)?;
        d.set_item("frontal_area", v.frontal_area)?;
        d.set_item("air_density", v.air_density)?;
        d.set_item("drag_coefficient", v.drag_coefficient)?;
        d.set_item("rolling_resistance", v.rolling_resistance)?;
        d.set_item("gravity", v.gravity)?;
        d.set_item("v_max", v.v_max)?;
        d.set_item("u_max", v.u_max)?;
        d.set_item("b_max", v.b_max)?;
        d.set_item("fuel_o", v.fuel.o.to_vec())?;
        d.set_item("fuel_c", v.fuel.c.to_vec())?;
        d.set_item("idle_rate", v.fuel.idle_rate)?;
        if let Some(e) = &v.electric {
            d.set_item("electric", crate::sim::to_py_value(py, serde_json::to_value(e))?)?;
        }
        Ok(d)
    }

    /// Name shown in results.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }
    /// Mass (kg).
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass
    }
    /// Frontal area (m^2).
    #[getter]
    fn frontal_area(&self) -> f64 {
        self.inner.frontal_area
    }
    /// Air density (kg/m^3).
    #[getter]
    fn air_density(&self) -> f64 {
        self.inner.air_density
    }
    /// Drag coefficient (-).
    #[getter]
    fn drag_coefficient(&self) -> f64 {
        self.inner.drag_coefficient
    }
    /// Rolling-resistance coefficient (-).
    #[getter]
    fn rolling_resistance(&self) -> f64 {
        self.inner.rolling_resistance
    }
    /// Gravitational acceleration (m/s^2).
    #[getter]
    fn gravity(&self) -> f64 {
        self.inner.gravity
    }
    /// Speed limit (m/s).
    #[getter]
    fn v_max(&self) -> f64 {
        self.inner.v_max
    }
    /// Traction acceleration limit (m/s^2).
    #[getter]
    fn u_max(&self) -> f64 {
        self.inner.u_max
    }
    /// Brake deceleration limit (m/s^2).
    #[getter]
    fn b_max(&self) -> f64 {
        self.inner.b_max
    }
    /// Fuel polynomial's speed coefficients o0..o4 (ml/s per (m/s)^k).
    #[getter]
    fn fuel_o(&self) -> Vec<f64> {
        self.inner.fuel.o.to_vec()
    }
    /// Fuel polynomial's traction coefficients c0..c2 (ml/s per m/s^2 per (m/s)^k).
    #[getter]
    fn fuel_c(&self) -> Vec<f64> {
        self.inner.fuel.c.to_vec()
    }
    /// Idle fuel rate (ml/s), the floor of the simulated rate.
    #[getter]
    fn idle_rate(&self) -> f64 {
        self.inner.fuel.idle_rate
    }
    /// Aerodynamic coefficient k1 = C_d rho A_v / (2 M) (1/m).
    #[getter]
    fn k1(&self) -> f64 {
        self.inner.k1()
    }
    /// Rolling coefficient k2 = mu g (m/s^2).
    #[getter]
    fn k2(&self) -> f64 {
        self.inner.k2()
    }
    /// Grade coefficient k3 = g (m/s^2).
    #[getter]
    fn k3(&self) -> f64 {
        self.inner.k3()
    }

    /// Resistance acceleration R(v, theta) (m/s^2) at speed `v` (m/s) on grade `theta` (rad).
    fn resistance(&self, v: f64, theta: f64) -> f64 {
        self.inner.resistance(v, theta)
    }

    /// The simulated fuel rate max(F(v, u), idle) (ml/s) at speed `v` (m/s) and traction
    /// acceleration `u` (m/s^2).
    fn fuel_rate(&self, v: f64, u: f64) -> f64 {
        self.inner.fuel.floored_rate(v, u)
    }

    /// The battery-electric powertrain as a dict (see `eco_core::ev::ElectricDrive`), or None
    /// for a combustion vehicle.
    #[getter]
    fn electric<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner.electric.map(|e| crate::sim::to_py_value(py, serde_json::to_value(e))).transpose()
    }

    /// A battery-electric vehicle's battery power (W) at speed `v` (m/s) and motor specific
    /// force `u` (m/s^2, negative in regen); `InvalidParameterError` for a combustion vehicle.
    fn battery_power(&self, v: f64, u: f64) -> PyResult<f64> {
        let ev = self
            .inner
            .ev_model()
            .ok_or_else(|| invalid("vehicle", format!("`{}` is not battery-electric", self.inner.name)))?;
        Ok(ev.battery_power(v, u))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        let v = &self.inner;
        format!(
            "Vehicle(name={:?}, mass={}, frontal_area={}, drag_coefficient={}, rolling_resistance={}, v_max={}, u_max={}, b_max={})",
            v.name, v.mass, v.frontal_area, v.drag_coefficient, v.rolling_resistance, v.v_max, v.u_max, v.b_max
        )
    }
}

// ---------------------------------------------------------------------------------------------

/// A road grade profile theta(s) (rad) along the road coordinate s (m).
#[pyclass(name = "Road", module = "ecotraj._core", frozen)]
#[derive(Clone)]
pub struct PyRoad {
    pub inner: Road,
}

#[pymethods]
impl PyRoad {
    /// `flat`, `rolling` or `steep` (the paper's profiles); `UnknownNameError` for another name.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        Ok(PyRoad { inner: Road::preset(name).map_err(to_py)? })
    }
    /// The flat road, theta = 0.
    #[staticmethod]
    fn flat() -> Self {
        PyRoad { inner: Road::flat() }
    }
    /// The paper's rolling road.
    #[staticmethod]
    fn rolling() -> Self {
        PyRoad { inner: Road::rolling() }
    }
    /// The paper's steep road.
    #[staticmethod]
    fn steep() -> Self {
        PyRoad { inner: Road::steep() }
    }

    /// theta(s) = theta0 + sum_k a_k sin(2 pi s / l_k); theta0 and amplitudes (rad),
    /// wavelengths (m, > 0), `name` default `sines`. `InvalidParameterError` for lengths that
    /// differ, a value that is not finite or a wavelength <= 0.
    #[staticmethod]
    #[pyo3(signature = (theta0, amplitudes, wavelengths, name=None))]
    fn sines(
        theta0: &Bound<'_, PyAny>,
        amplitudes: &Bound<'_, PyAny>,
        wavelengths: &Bound<'_, PyAny>,
        name: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let theta0 = number("road.theta0", theta0)?;
        let a = vec_from("road.amplitudes", amplitudes)?;
        let l = vec_from("road.wavelengths", wavelengths)?;
        let name = name.map(|n| text("road.name", n)).transpose()?.unwrap_or_else(|| "sines".into());
        Ok(PyRoad { inner: Road::sines(&name, theta0, a, l).map_err(to_py)? })
    }

    /// A tabulated profile from a CSV file with `distance_m` and `grade_rad` or `elevation_m`;
    /// `DataError` naming the file and line if it cannot be read or has bad content.
    #[staticmethod]
    fn from_csv(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let r = py.detach(|| Road::from_csv(&path)).map_err(to_py)?;
        Ok(PyRoad { inner: r })
    }

    /// A tabulated profile from arrays: distance (m, strictly increasing), grade (rad);
    /// `InvalidParameterError` naming the array that is wrong.
    #[staticmethod]
    #[pyo3(signature = (distance, grade, name=None))]
    fn from_grade(
        distance: &Bound<'_, PyAny>,
        grade: &Bound<'_, PyAny>,
        name: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let name = name.map(|n| text("road.name", n)).transpose()?.unwrap_or_else(|| "table".into());
        let d = vec_from("road.distance", distance)?;
        let g = vec_from("road.grade", grade)?;
        Ok(PyRoad { inner: Road::from_grade_table(&name, d, g).map_err(to_py)? })
    }

    /// A tabulated profile from arrays: distance (m, strictly increasing), elevation (m);
    /// `InvalidParameterError` naming the array that is wrong.
    #[staticmethod]
    #[pyo3(signature = (distance, elevation, name=None))]
    fn from_elevation(
        distance: &Bound<'_, PyAny>,
        elevation: &Bound<'_, PyAny>,
        name: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let name = name.map(|n| text("road.name", n)).transpose()?.unwrap_or_else(|| "table".into());
        let d = vec_from("road.distance", distance)?;
        let h = vec_from("road.elevation", elevation)?;
        Ok(PyRoad { inner: Road::from_elevation_table(&name, d, h).map_err(to_py)? })
    }

    /// The profile's name.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// Grade (rad) at s (m): a float or a numpy array.
    fn grade<'py>(&self, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        map_values("s", s, |x| self.inner.grade(x))
    }

    /// Elevation (m) at s (m): a float or a numpy array.
    fn elevation<'py>(&self, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        map_values("s", s, |x| self.inner.elevation(x))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            Road::Sines { name, theta0, amplitudes, wavelengths } => {
                format!("Road.sines(theta0={theta0}, amplitudes={amplitudes:?}, wavelengths={wavelengths:?}, name={name:?})")
            }
            Road::Table { name, distance, .. } => {
                format!("Road(name={name:?}, table of {} points)", distance.len())
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------

/// A driving cycle: the leader's speed (m/s) over time (s).
#[pyclass(name = "Cycle", module = "ecotraj._core", frozen)]
#[derive(Clone)]
pub struct PyCycle {
    pub inner: Cycle,
    /// One of the bundled cycles (its default window is the paper's).
    pub standard: bool,
}

#[pymethods]
impl PyCycle {
    /// A cycle from arrays: time (s, strictly increasing) and speed (m/s, >= 0);
    /// `InvalidParameterError` naming the array that is wrong.
    #[new]
    #[pyo3(signature = (time, speed, name=None))]
    fn new(time: &Bound<'_, PyAny>, speed: &Bound<'_, PyAny>, name: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let name = name.map(|n| text("cycle.name", n)).transpose()?.unwrap_or_else(|| "cycle".into());
        let t = vec_from("cycle.time", time)?;
        let v = vec_from("cycle.speed", speed)?;
        Ok(PyCycle { inner: Cycle::new(&name, t, v).map_err(to_py)?, standard: false })
    }

    /// One of the bundled cycles by name (case-insensitive); `UnknownNameError` for another.
    #[staticmethod]
    fn standard(name: &str) -> PyResult<Self> {
        Ok(PyCycle { inner: Cycle::standard(name).map_err(to_py)?, standard: true })
    }

    /// The names of the bundled cycles.
    #[staticmethod]
    fn standard_names() -> Vec<&'static str> {
        eco_core::cycle::STANDARD_CYCLES.iter().map(|(n, _, _)| *n).collect()
    }

    /// A cycle from a CSV file with `time_s` and `speed_mph` or `speed_m_s`; `DataError`
    /// naming the file and line if it cannot be read or has bad content.
    #[staticmethod]
    fn from_csv(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let c = py.detach(|| Cycle::from_csv(&path)).map_err(to_py)?;
        Ok(PyCycle { inner: c, standard: false })
    }

    /// The cycle's name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }
    /// Sample times (s), a numpy array.
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.time)
    }
    /// The leader's speed at each time (m/s), a numpy array.
    #[getter]
    fn speed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.speed)
    }
    /// Duration from the first to the last point (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }
    /// Whether this is a bundled cycle (its default window is then the paper's).
    #[getter]
    fn is_standard(&self) -> bool {
        self.standard
    }
    /// The window a run uses by default: the paper's ts..te for a bundled cycle, else the
    /// whole cycle (s).
    #[getter]
    fn default_window(&self) -> (f64, f64) {
        default_window(self)
    }

    fn __len__(&self) -> usize {
        self.inner.time.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Cycle(name={:?}, points={}, duration={} s)",
            self.inner.name,
            self.inner.time.len(),
            self.inner.duration()
        )
    }
}

pub fn default_window(c: &PyCycle) -> (f64, f64) {
    let full = (c.inner.time[0], c.inner.time[c.inner.time.len() - 1]);
    if c.standard {
        Cycle::paper_window(&c.inner.name).unwrap_or(full)
    } else {
        full
    }
}
