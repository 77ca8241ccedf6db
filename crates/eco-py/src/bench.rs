//! `solve_sequence`: a Rust planner solves a sequence of horizon problems in order (one planner
//! object, warm as in the closed loop), each solve timed in Rust with the GIL released, so that
//! the times carry no Python overhead. The front end is `ecotraj.bench`.

use std::time::Instant;

use eco_core::planner::Plan;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{invalid, to_py};
use crate::planner::problem_from_dict;

/// Solves `problems` (protocol dicts, e.g. a run's recorded ones) in order with one Rust
/// planner by name, after `reset()`, warm from step to step as in the closed loop. Returns
/// numpy arrays `solve_ms` (the `plan` call, timed in Rust), `iterations` (SQP: QPs and
/// active-set Newton steps), `qp_solves` (of those, QPs), `qp_iterations` (interior-point
/// iterations), `objective`, `kkt_residual`, `gap_violation`,
/// and a list `status`. `repeat` > 1 solves the whole sequence that many times (a reset
/// before each pass) and keeps, per problem, the fastest time (the other values of the last
/// pass).
#[pyfunction]
#[pyo3(signature = (planner, problems, *, repeat=1))]
pub fn solve_sequence<'py>(
    py: Python<'py>,
    planner: &str,
    problems: &Bound<'py, PyAny>,
    repeat: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if repeat == 0 {
        return Err(invalid("repeat", "must be at least 1"));
    }
    let problems = problems
        .try_iter()
        .map_err(|_| invalid("problems", "must be a sequence of problem dicts"))?
        .map(|p| problem_from_dict(&p?))
        .collect::<PyResult<Vec<_>>>()?;
    let mut rust = eco_core::planner::by_name(planner).map_err(to_py)?;
    let k = problems.len();
    let mut solve_ms = vec![f64::INFINITY; k];
    let mut iterations = vec![0u32; k];
    let mut qp_iterations = vec![0u32; k];
    let mut qp_solves = vec![0u32; k];
    let mut objective = vec![f64::NAN; k];
    let mut kkt = vec![f64::NAN; k];
    let mut gap_violation = vec![f64::NAN; k];
    let mut status = vec![""; k];
    py.detach(|| {
        crate::sim::guard(|| {
            let mut plan = Plan::default();
            for _ in 0..repeat {
                rust.reset();
                for (i, p) in problems.iter().enumerate() {
                    let started = Instant::now();
                    rust.plan(p, &mut plan)?;
                    let ms = started.elapsed().as_secs_f64() * 1e3;
                    solve_ms[i] = solve_ms[i].min(ms);
                    iterations[i] = plan.iterations;
                    qp_iterations[i] = plan.qp_iterations;
                    qp_solves[i] = plan.qp_solves;
                    objective[i] = plan.objective;
                    kkt[i] = plan.kkt_residual;
                    gap_violation[i] = plan.gap_violation;
                    status[i] = plan.status.as_str();
                }
            }
            Ok(())
        })
    })?;
    let d = PyDict::new(py);
    d.set_item("planner", planner)?;
    d.set_item("solve_ms", PyArray1::from_vec(py, solve_ms))?;
    d.set_item("iterations", PyArray1::from_vec(py, iterations))?;
    d.set_item("qp_iterations", PyArray1::from_vec(py, qp_iterations))?;
    d.set_item("qp_solves", PyArray1::from_vec(py, qp_solves))?;
    d.set_item("objective", PyArray1::from_vec(py, objective))?;
    d.set_item("kkt_residual", PyArray1::from_vec(py, kkt))?;
    d.set_item("gap_violation", PyArray1::from_vec(py, gap_violation))?;
    d.set_item("status", PyList::new(py, status)?)?;
    Ok(d)
}
