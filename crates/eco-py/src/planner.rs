//! Planners across the boundary: the horizon problem as a Python dict (the planner protocol),
//! a Python object with `plan(problem) -> dict` as an `eco_core::Planner`, and Rust planners
//! by name.

use eco_core::planner::{Plan, PlanStatus, Planner};
use eco_core::problem::{GapBand, HorizonProblem, VehicleModel, Weights};
use eco_core::safety::TerminalStop;
use eco_core::terminal_cost::TerminalCost;
use eco_core::{EcoError as CoreError, FuelModel};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{invalid, planner_error, to_py};

/// The horizon problem as the dict of the Python planner protocol.
pub fn problem_to_dict<'py>(py: Python<'py>, p: &HorizonProblem) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stages", p.stages())?;
    d.set_item("dt", p.dt)?;
    d.set_item("s0", p.s0)?;
    d.set_item("v0", p.v0)?;
    d.set_item("a_prev", p.a_prev)?;
    crate::sim::set_weights_and_band(&d, &p.weights, &p.band)?;
    d.set_item("a_min", p.a_min)?;
    d.set_item("a_max", p.a_max)?;
    let m = &p.vehicle;
    d.set_item("k1", m.k1)?;
    d.set_item("k2", m.k2)?;
    d.set_item("k3", m.k3)?;
    d.set_item("v_max", m.v_max)?;
    d.set_item("u_max", m.u_max)?;
    d.set_item("b_max", m.b_max)?;
    d.set_item("idle_rate", m.fuel.idle_rate)?;
    d.set_item("fuel_o", PyList::new(py, m.fuel.o)?)?;
    d.set_item("fuel_c", PyList::new(py, m.fuel.c)?)?;
    d.set_item("electric", m.electric.map(|e| crate::sim::to_py_value(py, serde_json::to_value(e))).transpose()?)?;
    d.set_item("leader_s", PyArray1::from_slice(py, &p.leader_s))?;
    d.set_item("leader_v", PyArray1::from_slice(py, &p.leader_v))?;
    d.set_item("grade", PyArray1::from_slice(py, &p.grade))?;
    d.set_item("jerk_max", p.jerk_max)?;
    d.set_item("leader_decel", p.terminal.map(|t| t.leader_decel))?;
    d.set_item("terminal_cost", terminal_cost_to_dict(py, &p.terminal_cost)?)?;
    Ok(d)
}

/// The terminal cost as its serde form ({"kind": ..., parameter}), or None.
fn terminal_cost_to_dict<'py>(py: Python<'py>, cost: &Option<TerminalCost>) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(cost) = cost else { return Ok(None) };
    let d = PyDict::new(py);
    match *cost {
        TerminalCost::EnergyCredit { scale } => {
            d.set_item("kind", "energy-credit")?;
            d.set_item("scale", scale)?;
        }
        TerminalCost::EndSpeed { weight } => {
            d.set_item("kind", "end-speed")?;
            d.set_item("weight", weight)?;
        }
    }
    Ok(Some(d))
}

/// A terminal cost from its serde form (None or absent: none).
fn terminal_cost_from_dict(d: &Bound<'_, PyAny>) -> PyResult<Option<TerminalCost>> {
    let Some(c) = get(d, "terminal_cost")? else { return Ok(None) };
    if c.is_none() {
        return Ok(None);
    }
    let kind: String = get(&c, "kind")?
        .ok_or_else(|| invalid("terminal_cost", "needs a \"kind\""))?
        .extract()
        .map_err(|_| invalid("terminal_cost", "\"kind\" must be a string"))?;
    let param = |k: &str| -> PyResult<f64> {
        let v = get(&c, k)?.ok_or_else(|| invalid("terminal_cost", format!("{kind} needs \"{k}\"")))?;
        crate::objects::number("terminal_cost", &v)
    };
    let cost = match kind.as_str() {
        "energy-credit" => TerminalCost::EnergyCredit { scale: param("scale")? },
        "end-speed" => TerminalCost::EndSpeed { weight: param("weight")? },
        _ => return Err(invalid("terminal_cost", format!("unknown kind `{kind}` (energy-credit, end-speed)"))),
    };
    Ok(Some(cost))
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

/// A horizon problem from a protocol dict (as `problem_to_dict` makes, e.g. recorded ones).
pub fn problem_from_dict(d: &Bound<'_, PyAny>) -> PyResult<HorizonProblem> {
    if !d.is_instance_of::<PyDict>() {
        let ty = d.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(invalid("problem", format!("must be a horizon-problem dict (the planner protocol), got {ty}")));
    }
    let f = |k: &str| -> PyResult<f64> {
        let v = get(d, k)?.ok_or_else(|| invalid(k, "missing from the problem dict"))?;
        crate::objects::number(k, &v)
    };
    let arr = |k: &str| -> PyResult<Vec<f64>> {
        let v = get(d, k)?.ok_or_else(|| invalid(k, "missing from the problem dict"))?;
        float_seq(&v)?.map_err(|reason| invalid(k, reason))
    };
    // Optional: absent or None is the paper's problem (no jerk rows, no terminal condition).
    let optional = |k: &str| -> PyResult<Option<f64>> {
        match get(d, k)? {
            None => Ok(None),
            Some(v) if v.is_none() => Ok(None),
            Some(v) => v.extract::<f64>().map(Some).map_err(|_| invalid(k, "must be a number or None")),
        }
    };
    // The band's penalties: absent or None is the default (problems recorded before the
    // dict carried them).
    let mut band = GapBand::new(f("d_min")?, f("d_max")?, f("time_headway")?);
    if let Some(x) = optional("penalty_below")? {
        band.penalty_below = x;
    }
    if let Some(x) = optional("penalty_above")? {
        band.penalty_above = x;
    }
    let o: [f64; 5] = arr("fuel_o")?.try_into().map_err(|_| invalid("fuel_o", "needs 5 coefficients"))?;
    let c: [f64; 3] = arr("fuel_c")?.try_into().map_err(|_| invalid("fuel_c", "needs 3 coefficients"))?;
    let p = HorizonProblem {
        dt: f("dt")?,
        s0: f("s0")?,
        v0: f("v0")?,
        a_prev: f("a_prev")?,
        leader_s: arr("leader_s")?,
        leader_v: arr("leader_v")?,
        grade: arr("grade")?,
        weights: Weights { w1: f("w1")?, w2: f("w2")?, w3: f("w3")? },
        band,
        a_min: f("a_min")?,
        a_max: f("a_max")?,
        vehicle: VehicleModel {
            k1: f("k1")?,
            k2: f("k2")?,
            k3: f("k3")?,
            v_max: f("v_max")?,
            u_max: f("u_max")?,
            b_max: f("b_max")?,
            fuel: FuelModel { o, c, idle_rate: f("idle_rate")? },
            electric: match get(d, "electric")? {
                Some(e) if !e.is_none() => {
                    let text: String = d.py().import("json")?.call_method1("dumps", (e,))?.extract()?;
                    Some(serde_json::from_str(&text).map_err(|err| invalid("electric", err.to_string()))?)
                }
                _ => None,
            },
        },
        jerk_max: optional("jerk_max")?,
        terminal: optional("leader_decel")?.map(|leader_decel| TerminalStop { leader_decel }),
        terminal_cost: terminal_cost_from_dict(d)?,
    };
    p.validate().map_err(to_py)?;
    Ok(p)
}

/// A plan as a dict (arrays and how the solve went).
pub fn plan_to_dict<'py>(py: Python<'py>, p: &Plan) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("s", PyArray1::from_slice(py, &p.s))?;
    d.set_item("v", PyArray1::from_slice(py, &p.v))?;
    d.set_item("a", PyArray1::from_slice(py, &p.a))?;
    d.set_item("u", PyArray1::from_slice(py, &p.u))?;
    d.set_item("b", PyArray1::from_slice(py, &p.b))?;
    d.set_item("status", p.status.as_str())?;
    d.set_item("iterations", p.iterations)?;
    d.set_item("qp_iterations", p.qp_iterations)?;
    d.set_item("qp_solves", p.qp_solves)?;
    d.set_item("objective", p.objective)?;
    d.set_item("kkt_residual", p.kkt_residual)?;
    d.set_item("gap_violation", p.gap_violation)?;
    d.set_item("gap_excess", p.gap_excess)?;
    d.set_item("terminal_violation", p.terminal_violation)?;
    Ok(d)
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
