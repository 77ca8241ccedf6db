//! Vehicle, Road and Cycle: thin Python classes around the eco-core values.

use eco_core::{Cycle, Road, Vehicle};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::errors::{invalid, to_py};
use crate::schema;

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

/// The flat vehicle dict's template (`schema`): eco-core's `Vehicle` with every optional block
/// (the `electric` one); its keys are the parameters of `Vehicle(...)`.
static TEMPLATE: schema::Template = schema::Template::new(|py| {
    schema::to_py(py, &Vehicle { electric: Vehicle::bev_sedan().electric, ..Vehicle::truck() })
});

/// What a custom vehicle must give (the rest has defaults); a battery-electric one has no
/// fuel model (`FUEL`).
const REQUIRED: &[&str] = &["mass", "frontal_area", "drag_coefficient", "rolling_resistance", "v_max", "u_max"];
const FUEL: &[&str] = &["fuel_o", "fuel_c", "idle_rate"];

/// The vehicle a flat dict describes, validated; `UnknownNameError` for a key that is no
/// vehicle parameter.
fn vehicle_from_flat(flat: &Bound<'_, PyDict>) -> PyResult<Vehicle> {
    if let Some((name, known)) = schema::unknown_key(flat, &TEMPLATE)? {
        return Err(to_py(eco_core::EcoError::UnknownName { kind: "vehicle parameter", name, known }));
    }
    let v: Vehicle = schema::from_flat("vehicle.", flat, &TEMPLATE)?;
    v.validate().map_err(to_py)?;
    Ok(v)
}

/// `v` with the parameters `overrides` gives laid over its own.
fn with_overrides(v: &Vehicle, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vehicle> {
    let Some(overrides) = overrides else { return Ok(v.clone()) };
    let flat = schema::to_flat(overrides.py(), v, &TEMPLATE)?;
    vehicle_from_flat(&schema::overlay(&flat, overrides, &TEMPLATE)?)
}

#[pymethods]
impl PyVehicle {
    /// Every parameter is checked here (not by the signature) so that a missing or mistyped
    /// one is an InvalidParameterError naming it, never a TypeError.
    #[new]
    #[pyo3(signature = (**params))]
    fn new(py: Python<'_>, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let given = schema::overlay(&PyDict::new(py), &params.cloned().unwrap_or_else(|| PyDict::new(py)), &TEMPLATE)?;
        let mut required = REQUIRED.to_vec();
        if !given.contains("electric")? {
            required.extend(FUEL);
        }
        let missing: Vec<&str> = required.iter().copied().filter(|k| !given.contains(k).unwrap_or(false)).collect();
        if !missing.is_empty() {
            return Err(invalid(
                "vehicle",
                format!(
                    "missing {} (a custom vehicle needs every one of {}; or start from a preset)",
                    missing.join(", "),
                    required.join(", ")
                ),
            ));
        }
        Ok(PyVehicle { inner: vehicle_from_flat(&given)? })
    }

    /// A preset (`sedan` or `truck`), optionally with some parameters changed (the keywords of
    /// `Vehicle(...)`); `UnknownNameError` for an unknown preset or parameter,
    /// `InvalidParameterError` for a value out of range.
    #[staticmethod]
    #[pyo3(signature = (name, **overrides))]
    fn preset(name: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(PyVehicle { inner: with_overrides(&Vehicle::preset(name).map_err(to_py)?, overrides)? })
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
        Ok(PyVehicle { inner: with_overrides(&self.inner, overrides)? })
    }

    /// Every parameter as a dict (the keys `Vehicle(...)` and `replace` take): eco-core's
    /// `Vehicle` in its serde form, the fuel model's fields at the top.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        schema::to_flat(py, &self.inner, &TEMPLATE)
    }

    /// The parameters as read-only attributes (the keys of `to_dict`; `electric` is None for a
    /// combustion vehicle).
    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        self.to_dict(py)?.get_item(name)?.ok_or_else(|| {
            pyo3::exceptions::PyAttributeError::new_err(format!("'Vehicle' object has no attribute '{name}'"))
        })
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
        table(distance, ("road.grade", grade), name, Road::from_grade_table)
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
        table(distance, ("road.elevation", elevation), name, Road::from_elevation_table)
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

/// A tabulated road from the arrays of distance and of `values` (named `values.0`), built by
/// `build` (eco-core's grade or elevation table), named `name` (default `table`).
fn table(
    distance: &Bound<'_, PyAny>,
    values: (&str, &Bound<'_, PyAny>),
    name: Option<&Bound<'_, PyAny>>,
    build: fn(&str, Vec<f64>, Vec<f64>) -> eco_core::Result<Road>,
) -> PyResult<PyRoad> {
    let name = name.map(|n| text("road.name", n)).transpose()?.unwrap_or_else(|| "table".into());
    let (d, x) = (vec_from("road.distance", distance)?, vec_from(values.0, values.1)?);
    Ok(PyRoad { inner: build(&name, d, x).map_err(to_py)? })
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
