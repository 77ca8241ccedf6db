//! `ecotraj.Planner` (eco-core's `PlannerHandle`: a planner, its settings and its warm start
//! for a host loop such as SUMO) and `horizon_problem` (the protocol dict of one step, built
//! by eco-core from the ego's state, the leader and the grade ahead).

use eco_core::handle::{horizon_problem as core_problem, Ego, Leader, PlannerHandle};
use eco_core::problem::VehicleModel;
use eco_core::settings::ControllerSettings;
use eco_core::Vehicle;
use std::sync::{Mutex, MutexGuard};

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{invalid, to_py};
use crate::objects::{number, PyRoad, PyVehicle};
use crate::planner::{plan_to_dict, problem_from_dict, problem_to_dict};
use crate::sim::{guard, resolve_settings};

/// A vehicle given as a preset name or a `Vehicle`, by default the truck; validated.
fn vehicle_or_truck(x: Option<&Bound<'_, PyAny>>) -> PyResult<Vehicle> {
    let Some(x) = x.filter(|x| !x.is_none()) else { return Ok(Vehicle::truck()) };
    let v = match (x.extract::<PyRef<'_, PyVehicle>>(), x.extract::<String>()) {
        (Ok(v), _) => v.inner.clone(),
        (_, Ok(name)) => Vehicle::preset(&name).map_err(to_py)?,
        _ => return Err(invalid("vehicle", "must be a preset name (sedan, truck) or a Vehicle")),
    };
    v.validate().map_err(to_py)?;
    Ok(v)
}

/// What the problem's keywords say of the leader; the forecast arrays are owned here.
enum LeaderArg {
    /// Its state (s, v, a), predicted by eco-core's `horizon_problem`.
    State(f64, f64, f64),
    Forecast(Vec<f64>, Vec<f64>),
    None(f64),
}

impl LeaderArg {
    /// The leader from the keywords: `leader=(s, v, a)` with the forecast named `forecast`
    /// (checked here, computed by eco-core), a forecast `leader_s`/`leader_v`, or neither
    /// (cruise at `set_speed`, default `v_max`).
    fn parse(
        leader: Option<&Bound<'_, PyAny>>,
        leader_s: Option<&Bound<'_, PyAny>>,
        leader_v: Option<&Bound<'_, PyAny>>,
        set_speed: Option<f64>,
        forecast: &str,
        v_max: f64,
    ) -> PyResult<Self> {
        let arr = |name: &str, x: &Bound<'_, PyAny>| -> PyResult<Vec<f64>> {
            crate::arrays::f64_vec(x)?.map_err(|reason| invalid(name, reason))
        };
        let leader = leader.filter(|l| !l.is_none());
        match (leader, leader_s, leader_v) {
            (Some(l), None, None) => {
                let t: Vec<Bound<'_, PyAny>> = l
                    .try_iter()
                    .and_then(|it| it.collect::<PyResult<Vec<_>>>())
                    .map_err(|_| invalid("leader", "must be the leader's (s, v, a) or None"))?;
                if t.len() != 3 {
                    return Err(invalid("leader", format!("must be the leader's (s, v, a), got {} values", t.len())));
                }
                let (s, v, a) = (number("leader.s", &t[0])?, number("leader.v", &t[1])?, number("leader.a", &t[2])?);
                eco_core::handle::check_forecast_name(forecast).map_err(to_py)?;
                Ok(LeaderArg::State(s, v, a))
            }
            (None, Some(s), Some(v)) => Ok(LeaderArg::Forecast(arr("leader_s", s)?, arr("leader_v", v)?)),
            (None, None, None) => Ok(LeaderArg::None(set_speed.unwrap_or(v_max))),
            _ => Err(invalid(
                "leader",
                "give either leader=(s, v, a), or leader_s and leader_v (a forecast), or neither",
            )),
        }
    }

    fn as_leader(&self) -> Leader<'_> {
        match self {
            LeaderArg::State(s, v, a) => Leader::State { s: *s, v: *v, a: *a },
            LeaderArg::Forecast(s, v) => Leader::Forecast { s, v },
            LeaderArg::None(set_speed) => Leader::None { set_speed: *set_speed },
        }
    }
}

/// The grade per stage: a number (every stage), an array of one per stage, a `Road` or a
/// callable of the position s (m), evaluated at `positions`.
fn grade_from(x: &Bound<'_, PyAny>, positions: &[f64]) -> PyResult<Vec<f64>> {
    let n = positions.len();
    // A Road is a function of s evaluated here in Rust, without a Python call per stage.
    if let Ok(road) = x.extract::<PyRef<'_, PyRoad>>() {
        return Ok(positions.iter().map(|&s| road.inner.grade(s)).collect());
    }
    if x.is_callable() {
        return positions
            .iter()
            .map(|&s| {
                let g = x.call1((s,))?;
                let g = number("grade", &g)
                    .map_err(|_| invalid("grade", format!("the grade function returned a non-number at s = {s} m")))?;
                if g.is_finite() {
                    Ok(g)
                } else {
                    Err(invalid("grade", format!("the grade function returned {g} at s = {s} m")))
                }
            })
            .collect();
    }
    if let Ok(g) = number("grade", x) {
        return Ok(vec![g; n]);
    }
    let g = crate::arrays::f64_vec(x)?.map_err(|reason| {
        invalid("grade", format!("must be a number, one value per stage or a function of s ({reason})"))
    })?;
    if g.len() != n {
        return Err(invalid("grade", format!("has {} values, the horizon has {n} stages", g.len())));
    }
    Ok(g)
}

/// The settings as the dict results carry (`preset_settings`' keys, with the preset).
fn settings_dict<'py>(py: Python<'py>, preset: &str, s: &ControllerSettings) -> PyResult<Bound<'py, PyDict>> {
    let d = crate::sim::settings_to_dict(py, s)?;
    d.set_item("preset", preset)?;
    Ok(d)
}

#[allow(clippy::too_many_arguments)]
fn build_problem<'py>(
    py: Python<'py>,
    settings: &ControllerSettings,
    vehicle: &VehicleModel,
    dt: f64,
    ego: Ego,
    leader: &LeaderArg,
    grade: Vec<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = core_problem(settings, vehicle, dt, ego, &leader.as_leader(), &grade).map_err(to_py)?;
    problem_to_dict(py, &p)
}

/// A stateful planner for a host loop: the planner, the settings it runs with (a preset and
/// any overrides) and its warm start from step to step.
///
/// `Planner(planner="sqp", vehicle="truck", horizon=5.0, preset=None, ...)`; `plan(problem)`
/// solves one protocol dict (the GIL is released during the solve) and returns the plan as a
/// dict; `problem(s, v, ...)` builds this step's dict with the planner's settings; `reset()`
/// starts a new run.
#[pyclass(name = "Planner", module = "ecotraj._core")]
pub struct PyPlanner {
    // A Python object may be shared between threads; the planner is used by one at a time.
    inner: Mutex<PlannerHandle>,
}

impl PyPlanner {
    fn handle(&self) -> MutexGuard<'_, PlannerHandle> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PyPlanner {
    #[new]
    #[pyo3(signature = (planner="sqp", vehicle=None, horizon=5.0, preset=None, *, dt=0.1, **settings))]
    fn new(
        planner: &str,
        vehicle: Option<&Bound<'_, PyAny>>,
        horizon: f64,
        preset: Option<&str>,
        dt: f64,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let vehicle = vehicle_or_truck(vehicle)?;
        let (name, settings) = resolve_settings(planner, preset, settings)?;
        let inner = PlannerHandle::new(planner, &vehicle, horizon, dt, &name, settings).map_err(to_py)?;
        Ok(PyPlanner { inner: Mutex::new(inner) })
    }

    /// The planner's name (`qp`, `sqp`).
    #[getter]
    fn name(&self) -> String {
        self.handle().name().to_string()
    }

    /// Stages N of the horizon.
    #[getter]
    fn stages(&self) -> usize {
        self.handle().stages()
    }

    /// Stage length (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.handle().dt()
    }

    /// The settings it runs with: the preset's name and every value (`preset_settings` keys).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let h = self.handle();
        settings_dict(py, h.preset(), h.settings())
    }

    /// Solves one horizon problem (a protocol dict), warm from the previous call; returns the
    /// plan as a dict (`s`, `v`, `a`, `u`, `b`, `status`, ...). The GIL is released during
    /// the solve.
    fn plan<'py>(&mut self, py: Python<'py>, problem: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let p = problem_from_dict(problem)?;
        let handle = self.inner.get_mut().unwrap_or_else(|p| p.into_inner());
        let plan = py.detach(|| guard(|| handle.plan(&p).cloned()))?;
        plan_to_dict(py, &plan)
    }

    /// Plans one horizon problem (a protocol dict), warm from the previous call, and returns
    /// what to execute on grade `grade` (rad; default the problem's first stage's) under the
    /// closed loop's supervision: the emergency-braking mode with its hysteresis, the shifted
    /// last plan where no plan is usable, and the execution limits (jerk, comfort range,
    /// physical limits, standstill, the problem's `v_max`). The dict has `a` (m/s^2),
    /// `emergency`, `clamped`, `status`, `iterations`, `qp_solves`, `kkt_residual`, `solve_ms`
    /// and `plan` (the comfort plan, as `plan` returns it).
    #[pyo3(signature = (problem, grade=None))]
    fn command<'py>(
        &mut self,
        py: Python<'py>,
        problem: &Bound<'py, PyAny>,
        grade: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = problem_from_dict(problem)?;
        let theta = grade.unwrap_or_else(|| p.grade.first().copied().unwrap_or(0.0));
        let handle = self.inner.get_mut().unwrap_or_else(|p| p.into_inner());
        let (c, plan) = py.detach(|| {
            guard(|| {
                let c = handle.command(&p, theta)?;
                Ok((c, handle.current_plan().clone()))
            })
        })?;
        let d = PyDict::new(py);
        d.set_item("a", c.a)?;
        d.set_item("emergency", c.emergency)?;
        d.set_item("clamped", c.clamped)?;
        d.set_item("status", c.status.as_str())?;
        d.set_item("iterations", c.iterations)?;
        d.set_item("qp_solves", c.qp_solves)?;
        d.set_item("kkt_residual", c.kkt_residual)?;
        d.set_item("solve_ms", c.solve_ms)?;
        d.set_item("plan", plan_to_dict(py, &plan)?)?;
        Ok(d)
    }

    /// This step's problem dict with the planner's settings, vehicle and horizon: the ego at
    /// (s, v) after executing `a_prev`; the leader as `leader=(s, v, a)` (predicted with
    /// `forecast`), as a forecast `leader_s`, `leader_v`, or absent (cruise at `set_speed`,
    /// default the vehicle's v_max); `grade` a number, one value per stage, or a function of
    /// s evaluated along the last plan shifted one stage (before the first plan, s + v t).
    #[pyo3(signature = (s, v, a_prev=0.0, *, leader=None, leader_s=None, leader_v=None, grade=None,
                        set_speed=None, forecast="constant-acceleration"))]
    #[allow(clippy::too_many_arguments)]
    fn problem<'py>(
        &self,
        py: Python<'py>,
        s: f64,
        v: f64,
        a_prev: f64,
        leader: Option<&Bound<'py, PyAny>>,
        leader_s: Option<&Bound<'py, PyAny>>,
        leader_v: Option<&Bound<'py, PyAny>>,
        grade: Option<&Bound<'py, PyAny>>,
        set_speed: Option<f64>,
        forecast: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let h = self.handle();
        let leader = LeaderArg::parse(leader, leader_s, leader_v, set_speed, forecast, h.vehicle().v_max)?;
        let grade = match grade {
            Some(g) if !g.is_none() => grade_from(g, &h.grade_positions(s, v))?,
            _ => vec![0.0; h.stages()],
        };
        build_problem(py, h.settings(), h.vehicle(), h.dt(), Ego { s, v, a_prev }, &leader, grade)
    }

    /// The distance (m) the ego needs to stop from speed `v` (m/s) and acceleration `a`
    /// (m/s^2) under comfort braking as `command` executes it (a ramp to `a_min` at
    /// `jerk_max`, then `a_min`): whether a stop line (a yellow light) can still be stopped
    /// for without emergency braking.
    fn comfort_stopping_distance(&self, v: f64, a: f64) -> PyResult<f64> {
        for (name, x) in [("v", v), ("a", a)] {
            if !x.is_finite() {
                return Err(invalid(name, format!("must be finite, got {x}")));
            }
        }
        Ok(self.handle().settings().comfort_stopping_distance(v, a))
    }

    /// Forgets the warm start and the last plan: a new run starts.
    fn reset(&mut self) {
        self.inner.get_mut().unwrap_or_else(|p| p.into_inner()).reset();
    }

    fn __repr__(&self) -> String {
        let h = self.handle();
        format!("Planner(planner={:?}, preset={:?}, stages={}, dt={})", h.name(), h.preset(), h.stages(), h.dt())
    }
}

/// One step's horizon problem as a protocol dict, without a planner: the ego at (s, v) after
/// `a_prev`; the leader as `leader=(s, v, a)` with `forecast`, as `leader_s`/`leader_v`, or
/// absent (cruise at `set_speed`, default v_max); `grade` a number, one value per stage or a
/// function of s (evaluated at s + v t_i); the vehicle, horizon and settings (a preset, default
/// the planner's, and overrides).
#[pyfunction]
#[pyo3(signature = (s, v, a_prev=0.0, *, leader=None, leader_s=None, leader_v=None, grade=None, set_speed=None,
                    forecast="constant-acceleration", vehicle=None, planner="sqp", horizon=5.0, dt=0.1,
                    preset=None, **settings))]
#[allow(clippy::too_many_arguments)]
pub fn horizon_problem<'py>(
    py: Python<'py>,
    s: f64,
    v: f64,
    a_prev: f64,
    leader: Option<&Bound<'py, PyAny>>,
    leader_s: Option<&Bound<'py, PyAny>>,
    leader_v: Option<&Bound<'py, PyAny>>,
    grade: Option<&Bound<'py, PyAny>>,
    set_speed: Option<f64>,
    forecast: &str,
    vehicle: Option<&Bound<'py, PyAny>>,
    planner: &str,
    horizon: f64,
    dt: f64,
    preset: Option<&str>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let vehicle = vehicle_or_truck(vehicle)?;
    let (_, settings) = resolve_settings(planner, preset, settings)?;
    if !(dt.is_finite() && dt > 0.0 && horizon.is_finite() && horizon > 0.0) {
        return Err(invalid("horizon", format!("horizon and dt must be positive seconds, got {horizon} and {dt}")));
    }
    let n = (horizon / dt).round();
    if !(2.0..=eco_core::limits::MAX_STAGES as f64).contains(&n) {
        return Err(invalid(
            "horizon",
            format!("{horizon} s at dt = {dt} s is {n} stages; 2 to {} are allowed", eco_core::limits::MAX_STAGES),
        ));
    }
    let n = n as usize;
    let model = VehicleModel::from(&vehicle);
    let leader = LeaderArg::parse(leader, leader_s, leader_v, set_speed, forecast, model.v_max)?;
    let positions: Vec<f64> = (0..n).map(|i| s + v * dt * i as f64).collect();
    let grade = match grade {
        Some(g) if !g.is_none() => grade_from(g, &positions)?,
        _ => vec![0.0; n],
    };
    build_problem(py, &settings, &model, dt, Ego { s, v, a_prev }, &leader, grade)
}

/// The metrics of `simulate` (`RunMetrics`) of a trajectory recorded by a host loop: the
/// trajectory as the JSON of eco-core's `Trajectory` (every field, one value per step), the
/// step `dt`, the position after the last step, the settings the band is judged by (a preset
/// and overrides) and the leader's L/100km (NaN: no improvement is computed).
#[pyfunction]
#[pyo3(signature = (trajectory_json, dt, s_end, *, preset="sqp", leader_l_per_100km=f64::NAN))]
pub fn run_metrics<'py>(
    py: Python<'py>,
    trajectory_json: &str,
    dt: f64,
    s_end: f64,
    preset: &str,
    leader_l_per_100km: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let value: serde_json::Value =
        serde_json::from_str(trajectory_json).map_err(|e| invalid("trajectory", format!("is not JSON: {e}")))?;
    let steps = value.get("time").and_then(|t| t.as_array()).map_or(0, |t| t.len());
    let uneven = value.as_object().into_iter().flatten().find(|(_, x)| x.as_array().is_some_and(|a| a.len() != steps));
    if steps < 2 {
        return Err(invalid("trajectory", "needs at least 2 steps"));
    }
    if let Some((key, _)) = uneven {
        return Err(invalid("trajectory", format!("`{key}` does not have one value per step ({steps})")));
    }
    let t: eco_core::Trajectory =
        serde_json::from_value(value).map_err(|e| invalid("trajectory", format!("is not a trajectory record: {e}")))?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(invalid("dt", format!("must be a finite number > 0, got {dt}")));
    }
    let (_, settings) = resolve_settings("sqp", Some(preset), None)?;
    let m = eco_core::RunMetrics::compute(&t, dt, s_end, &settings, leader_l_per_100km);
    crate::sim::to_py_value(py, serde_json::to_value(&m))
}
