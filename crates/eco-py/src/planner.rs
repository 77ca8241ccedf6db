//! Planners across the boundary: the horizon problem as a Python dict (the planner protocol),
//! a Python object with `plan(problem) -> dict` as an `eco_core::Planner`, and Rust planners
//! by name.

use eco_core::handle::{horizon_problem, Ego, Leader};
use eco_core::planner::{Plan, PlanStatus, Planner};
use eco_core::problem::{HorizonProblem, VehicleModel};
use eco_core::EcoError as CoreError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{invalid, planner_error, to_py};
use crate::schema;

/// The protocol dict's template (`schema`): a horizon problem with every optional field
/// present (a terminal condition, the jerk limit, an electric powertrain, a forecast fade).
static PROBLEM: schema::Template = schema::Template::new(|py| {
    let settings = eco_core::settings::ControllerSettings {
        tracking_fade: Some(1.0),
        ..eco_core::settings::preset("sqp").expect("the sqp preset exists")
    };
    let vehicle = VehicleModel::from(&eco_core::Vehicle::bev_sedan());
    let ego = Ego { s: 0.0, v: 0.0, a_prev: 0.0 };
    let p = horizon_problem(&settings, &vehicle, 0.1, ego, &Leader::None { set_speed: 10.0 }, &[0.0; 2]);
    schema::to_py(py, &p.expect("the template problem is valid"))
});

/// The plan dict's template.
static PLAN: schema::Template = schema::Template::new(|py| schema::to_py(py, &Plan::default()));

impl schema::StageArrays for HorizonProblem {
    const KEYS: &'static [&'static str] = &["leader_s", "leader_v", "grade"];
    fn arrays_mut(&mut self) -> Vec<&mut Vec<f64>> {
        vec![&mut self.leader_s, &mut self.leader_v, &mut self.grade]
    }
}

impl schema::StageArrays for Plan {
    const KEYS: &'static [&'static str] = &["s", "v", "a", "u", "b"];
    fn arrays_mut(&mut self) -> Vec<&mut Vec<f64>> {
        vec![&mut self.s, &mut self.v, &mut self.a, &mut self.u, &mut self.b]
    }
}

/// The horizon problem as the dict of the Python planner protocol: eco-core's
/// `HorizonProblem` in its flat serde form (`schema`), with the number of stages.
pub fn problem_to_dict<'py>(py: Python<'py>, p: &HorizonProblem) -> PyResult<Bound<'py, PyDict>> {
    let d = schema::to_flat_arrays(py, p, &PROBLEM)?;
    d.set_item("stages", p.stages())?;
    Ok(d)
}

/// The values of a 1-D array or sequence of numbers, or why it is refused.
fn float_seq(v: &Bound<'_, PyAny>) -> PyResult<Result<Vec<f64>, String>> {
    crate::arrays::f64_vec(v)
}

fn get<'py>(d: &Bound<'py, PyAny>, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    match d.get_item(key) {
        Ok(v) => Ok(Some(v)),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyKeyError>(d.py()) => Ok(None),
        Err(e) => Err(e),
    }
}

/// A horizon problem from a protocol dict (as `problem_to_dict` makes, e.g. recorded ones),
/// validated. The optional keys (`jerk_max`, `leader_decel`, `terminal_cost`, `electric`, the
/// band's penalties) absent or None are their defaults; `stages` is the arrays' length.
pub fn problem_from_dict(d: &Bound<'_, PyAny>) -> PyResult<HorizonProblem> {
    let Ok(d) = d.cast::<PyDict>() else {
        let ty = d.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(invalid("problem", format!("must be a horizon-problem dict (the planner protocol), got {ty}")));
    };
    let p: HorizonProblem = schema::from_flat_arrays("", d, &PROBLEM)?;
    p.validate().map_err(to_py)?;
    Ok(p)
}

/// The protocol dict of a horizon problem given in eco-core's serde form (`HorizonProblem`,
/// `weights`, `band` and `vehicle` nested, as `tests/fixtures/horizon_problems.json` records
/// them); `InvalidParameterError` naming what does not fit.
#[pyfunction]
pub fn protocol_problem<'py>(py: Python<'py>, problem: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let p: HorizonProblem = serde_path_to_error::deserialize(&mut pythonize::Depythonizer::from_object(problem))
        .map_err(|e| invalid(&format!("problem.{}", e.path()), e.inner().to_string()))?;
    problem_to_dict(py, &p)
}

/// A plan as a dict (arrays and how the solve went): eco-core's `Plan` in its serde form.
pub fn plan_to_dict<'py>(py: Python<'py>, p: &Plan) -> PyResult<Bound<'py, PyDict>> {
    schema::to_flat_arrays(py, p, &PLAN)
}

// ---------------------------------------------------------------------------------------------

/// A Python object with `plan(problem: dict) -> dict` (and optionally `reset()` and `name`)
/// seen by the Rust closed loop as a `Planner`. Each call re-attaches to the interpreter.
pub struct PyPlanner {
    obj: Py<PyAny>,
    name: String,
    /// The Python exception (or protocol violation) that stopped the run, raised afterwards.
    pub error: Option<PyErr>,
}

impl PyPlanner {
    pub fn new(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        let plan = obj.getattr_opt("plan")?;
        if !plan.map(|p| p.is_callable()).unwrap_or(false) {
            return Err(invalid("planner", "must be a planner name or an object with a plan(problem) method"));
        }
        let name = match obj.getattr_opt("name")? {
            Some(n) if n.extract::<String>().is_ok() => n.extract::<String>()?,
            _ => obj.get_type().name()?.to_string(),
        };
        Ok(PyPlanner { obj: obj.clone().unbind(), name, error: None })
    }

    fn call(&self, py: Python<'_>, p: &HorizonProblem, out: &mut Plan) -> PyResult<()> {
        let problem = problem_to_dict(py, p)?;
        let ret = self.obj.bind(py).call_method1("plan", (problem,))?;
        let who = &self.name;
        let n = p.stages();
        let status = match get(&ret, "status") {
            Ok(Some(s)) => s.extract::<String>().ok(),
            Ok(None) => return Err(planner_error(format!("planner `{who}`: plan() returned no `status`"))),
            Err(_) => {
                return Err(planner_error(format!(
                    "planner `{who}`: plan() must return a dict, got {}",
                    ret.get_type().name().map(|s| s.to_string()).unwrap_or_default()
                )))
            }
        };
        let status = status.as_deref().and_then(PlanStatus::parse).ok_or_else(|| {
            planner_error(format!(
                "planner `{who}`: `status` must be one of converged, max_iterations, infeasible_softened, failed"
            ))
        })?;
        let usable = status.is_usable();
        let take = |key: &str| -> PyResult<Vec<f64>> {
            let v =
                get(&ret, key)?.ok_or_else(|| planner_error(format!("planner `{who}`: plan() returned no `{key}`")))?;
            let x = float_seq(&v)?.map_err(|reason| planner_error(format!("planner `{who}`: `{key}` {reason}")))?;
            if x.len() != n {
                return Err(planner_error(format!(
                    "planner `{who}`: `{key}` has {} values, the horizon has {n} stages",
                    x.len()
                )));
            }
            if usable {
                if let Some(i) = x.iter().position(|y| !y.is_finite()) {
                    return Err(planner_error(format!(
                        "planner `{who}`: `{key}[{i}]` is {} in a plan with status `{}`",
                        x[i],
                        status.as_str()
                    )));
                }
            }
            Ok(x)
        };
        let (s, v, a, u, b) = (take("s")?, take("v")?, take("a")?, take("u")?, take("b")?);
        if usable {
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-6 * (1.0 + y.abs());
            if !close(s[0], p.s0) || !close(v[0], p.v0) {
                return Err(planner_error(format!(
                    "planner `{who}`: the plan must start at the current state (s[0] = {}, v[0] = {}; s0 = {}, v0 = {})",
                    s[0], v[0], p.s0, p.v0
                )));
            }
        }
        let iterations = match get(&ret, "iterations")? {
            None => 1,
            Some(x) if x.is_none() => 1,
            Some(x) => x
                .extract::<u32>()
                .map_err(|_| planner_error(format!("planner `{who}`: `iterations` must be an int >= 0")))?,
        };
        let kkt = match get(&ret, "kkt_residual")? {
            None => f64::NAN,
            Some(x) if x.is_none() => f64::NAN,
            Some(x) => x
                .extract::<f64>()
                .map_err(|_| planner_error(format!("planner `{who}`: `kkt_residual` must be a number")))?,
        };
        out.s = s;
        out.v = v;
        out.a = a;
        out.u = u;
        out.b = b;
        out.status = status;
        out.iterations = iterations;
        out.qp_iterations = 0;
        out.qp_solves = 0;
        out.kkt_residual = kkt;
        Ok(())
    }
}

impl Planner for PyPlanner {
    fn name(&self) -> &str {
        &self.name
    }

    fn plan(&mut self, problem: &HorizonProblem, out: &mut Plan) -> eco_core::Result<()> {
        if self.error.is_some() {
            return Err(CoreError::Solver(format!("planner `{}` failed", self.name)));
        }
        match Python::attach(|py| self.call(py, problem, out)) {
            Ok(()) => {
                out.measure(problem);
                Ok(())
            }
            Err(e) => {
                self.error = Some(e);
                Err(CoreError::Solver(format!("planner `{}` raised", self.name)))
            }
        }
    }

    fn reset(&mut self) {
        self.error = None;
        let r = Python::attach(|py| -> PyResult<()> {
            let obj = self.obj.bind(py);
            if let Some(reset) = obj.getattr_opt("reset")? {
                if reset.is_callable() {
                    reset.call0()?;
                }
            }
            Ok(())
        });
        if let Err(e) = r {
            self.error = Some(e);
        }
    }
}

/// A Rust planner from the eco-core registry, or a Python planner object.
pub enum AnyPlanner {
    Rust(Box<dyn Planner>),
    Python(PyPlanner),
}

impl AnyPlanner {
    pub fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(name) = obj.extract::<String>() {
            return Ok(AnyPlanner::Rust(eco_core::planner::by_name(&name).map_err(to_py)?));
        }
        Ok(AnyPlanner::Python(PyPlanner::new(obj)?))
    }

    pub fn as_dyn(&mut self) -> &mut dyn Planner {
        match self {
            AnyPlanner::Rust(p) => p.as_mut(),
            AnyPlanner::Python(p) => p,
        }
    }

    pub fn name(&self) -> String {
        match self {
            AnyPlanner::Rust(p) => p.name().to_string(),
            AnyPlanner::Python(p) => p.name.clone(),
        }
    }

    /// The Python exception that stopped the run, if any.
    pub fn take_error(&mut self) -> Option<PyErr> {
        match self {
            AnyPlanner::Python(p) => p.error.take(),
            AnyPlanner::Rust(_) => None,
        }
    }
}

/// The names of the Rust planners eco-core's registry knows (`qp`, `sqp`).
#[pyfunction]
pub fn planner_names() -> Vec<&'static str> {
    eco_core::planner::PLANNER_NAMES.to_vec()
}

/// Solves one horizon problem (a protocol dict) with a Rust planner by name; returns the plan
/// as a dict. The GIL is released during the solve.
///
/// `planner`: one of `planner_names()`; `problem`: the planner-protocol dict (see
/// `ecotraj.simulation.PlannerProtocol`; SI units). The plan dict holds arrays `s` (m), `v`
/// (m/s), `a`, `u`, `b` (m/s^2), `status`, `iterations` and the gap measures (m).
///
/// Raises `UnknownNameError` for an unknown planner, `InvalidParameterError` for a problem
/// with a missing key, wrong lengths or values out of range, `SolverError` if the solver
/// refuses the data.
#[pyfunction]
pub fn solve_horizon<'py>(py: Python<'py>, planner: &str, problem: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let p = problem_from_dict(problem)?;
    let mut rust = eco_core::planner::by_name(planner).map_err(to_py)?;
    let mut plan = Plan::with_stages(p.stages());
    py.detach(|| crate::sim::guard(|| rust.plan(&p, &mut plan)))?;
    plan_to_dict(py, &plan)
}
