//! The C interface to ecotraj's Rust planners, for C and C++ hosts (a vehicle stack, a
//! simulator): create a planner, plan horizon problems (or plan and supervise one step with
//! [`eco_planner_command`]), reset it between runs, free it.
//!
//! - The problem and the plan are plain structs of numbers and arrays (pointer + length).
//!   Initialise every [`EcoProblem`] with [`eco_problem_default`]: fields added in later
//!   versions then get their defaults without a change to the caller's code.
//! - Every call returns an [`EcoStatus`]; on an error, [`eco_last_error`] gives the message.
//! - No panic crosses the boundary: each call runs inside `catch_unwind` and reports a panic
//!   as [`EcoStatus::Internal`].
//!
//! The header `include/eco.h` is generated from this file by cbindgen (see `cbindgen.toml`;
//! the `header` test checks that it is up to date). `examples/c/plan.c` shows the use.

// Every public item carries a doc comment (cbindgen copies them into the header).
#![warn(missing_docs)]

use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use eco_core::planner::{Plan, PlanStatus, Planner, QpPlanner, QpSettings, SqpPlanner, SqpSettings};
use eco_core::problem::{GapBand, HorizonProblem, VehicleModel, Weights};
use eco_core::safety::TerminalStop;
use eco_core::settings::{ControllerSettings, EmergencySettings};
use eco_core::supervisor::Supervisor;
use eco_core::{settings, EcoError, FuelModel, TerminalCost, Vehicle};

/// What a call returned.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EcoStatus {
    /// Success.
    Ok = 0,
    /// A pointer argument was NULL, or a string not UTF-8.
    NullOrInvalidArgument = 1,
    /// A number of the problem or the settings is out of range (the message names it).
    InvalidParameter = 2,
    /// Unknown planner name, or a settings key the planner does not have.
    UnknownName = 3,
    /// The settings JSON could not be parsed.
    InvalidSettings = 4,
    /// The solver refused the problem data.
    Solver = 5,
    /// A bug in ecotraj (a caught panic); the planner should be freed.
    Internal = 6,
}

/// How a plan's solve ended. Every status but `Failed` gives a plan that may be executed.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EcoPlanStatus {
    /// Solved to tolerance with the gap band met.
    Converged = 0,
    /// Solved, but the gap band could not be met: `gap_violation` says by how much.
    InfeasibleSoftened = 1,
    /// Iteration limit reached; the plan is the best iterate.
    MaxIterations = 2,
    /// The solver failed: do not execute this plan.
    Failed = 3,
}

/// The vehicle numbers a planner needs.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EcoVehicle {
    /// Road load R(v, theta) = k1 v^2 + k2 cos(theta) + k3 sin(theta): the aerodynamic
    /// coefficient k1 (m/s^2 per (m/s)^2).
    pub k1: f64,
    /// The rolling coefficient k2 = mu g (m/s^2).
    pub k2: f64,
    /// The grade coefficient k3 = g (m/s^2).
    pub k3: f64,
    /// Top speed (m/s).
    pub v_max: f64,
    /// Traction acceleration limit (m/s^2).
    pub u_max: f64,
    /// Brake deceleration limit (m/s^2).
    pub b_max: f64,
    /// Fuel rate F(v, u) = sum o_k v^k + (c0 + c1 v + c2 v^2) u (ml/s): o0..o4.
    pub fuel_o: [f64; 5],
    /// The traction coefficients c0..c2 of F.
    pub fuel_c: [f64; 3],
    /// The idle rate (ml/s).
    pub idle_rate: f64,
}

impl From<&VehicleModel> for EcoVehicle {
    /// The C form of a planner's vehicle (the C API plans combustion vehicles only: an
    /// electric drive is not carried).
    fn from(v: &VehicleModel) -> Self {
        let VehicleModel { k1, k2, k3, v_max, u_max, b_max, fuel, .. } = *v;
        EcoVehicle { k1, k2, k3, v_max, u_max, b_max, fuel_o: fuel.o, fuel_c: fuel.c, idle_rate: fuel.idle_rate }
    }
}

impl From<&EcoVehicle> for VehicleModel {
    /// The planner's vehicle of a C one (a combustion vehicle).
    fn from(v: &EcoVehicle) -> Self {
        // Every field named, so that a new one cannot be left out of the conversion.
        let EcoVehicle { k1, k2, k3, v_max, u_max, b_max, fuel_o, fuel_c, idle_rate } = *v;
        let fuel = FuelModel { o: fuel_o, c: fuel_c, idle_rate };
        VehicleModel { k1, k2, k3, v_max, u_max, b_max, fuel, electric: None }
    }
}

/// One horizon problem: `stages` stages of `dt` from the current state. The three arrays hold
/// `stages` values each and are only read during [`eco_planner_plan`].
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EcoProblem {
    /// Stage length (s).
    pub dt: f64,
    /// Current position (m).
    pub s0: f64,
    /// Current speed (m/s), >= 0.
    pub v0: f64,
    /// The apparent acceleration executed in the last step (m/s^2).
    pub a_prev: f64,
    /// Number of stages N (>= 2).
    pub stages: usize,
    /// Predicted leader position per stage (m), `stages` values.
    pub leader_s: *const f64,
    /// Predicted leader speed per stage (m/s), `stages` values.
    pub leader_v: *const f64,
    /// Road grade per stage (rad).
    pub grade: *const f64,
    /// Objective weight of speed tracking (per (m/s)^2).
    pub w1: f64,
    /// Objective weight of apparent acceleration and brake (per (m/s^2)^2).
    pub w2: f64,
    /// Objective weight of the fuel rate (per ml/s); the QP planner ignores it.
    pub w3: f64,
    /// Gap band d_min <= SL - (S + time_headway V) <= d_max: its lower side (m), > 0.
    pub d_min: f64,
    /// The gap band's upper side (m), above d_min.
    pub d_max: f64,
    /// The gap band's time headway (s), >= 0.
    pub time_headway: f64,
    /// Apparent-acceleration comfort floor (m/s^2).
    pub a_min: f64,
    /// Apparent-acceleration comfort ceiling (m/s^2).
    pub a_max: f64,
    /// The vehicle's numbers.
    pub vehicle: EcoVehicle,
    /// Jerk limit of the plan (m/s^3): |A_0 - a_prev| <= jerk_max dt and |A_{i+1} - A_i| <=
    /// jerk_max dt. 0: no jerk rows (the paper's problem).
    pub jerk_max: f64,
    /// The terminal safe-stopping condition: the deceleration (m/s^2) the leader is assumed to
    /// brake at from the end of the horizon. 0: no terminal condition (the paper's problem).
    pub terminal_leader_decel: f64,
    /// The terminal cost `energy-credit:SCALE` (README "Terminal cost"): the share of the fuel
    /// value of the energy the plan ends with that is credited, >= 0. 0: no terminal cost.
    pub terminal_energy_credit: f64,
}

/// A plan: `stages` values per array, owned by the planner and valid until its next
/// `eco_planner_plan`, `eco_planner_reset` or `eco_planner_free`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EcoPlan {
    /// Number of stages N: the length of each array.
    pub stages: usize,
    /// Planned position per stage (m).
    pub s: *const f64,
    /// Planned speed per stage (m/s).
    pub v: *const f64,
    /// Planned apparent acceleration per stage (m/s^2); `a[0]` is what to execute.
    pub a: *const f64,
    /// Planned traction acceleration per stage (m/s^2).
    pub u: *const f64,
    /// Planned brake deceleration per stage (m/s^2).
    pub b: *const f64,
    /// How the solve ended.
    pub status: EcoPlanStatus,
    /// Outer iterations (SQP: QPs and Newton steps; QP planner: its solves, more than 1 where
    /// the terminal condition is linearised again).
    pub iterations: u32,
    /// The QP solver's interior-point iterations, summed.
    pub qp_iterations: u32,
    /// The problem's objective at the plan.
    pub objective: f64,
    /// KKT residual at the plan (NaN where the planner does not compute one).
    pub kkt_residual: f64,
    /// Worst shortfall below d_min over the horizon (m).
    pub gap_violation: f64,
    /// Worst excess above d_max over the horizon (m).
    pub gap_excess: f64,
}

/// How [`eco_planner_command`] turns a plan into the acceleration to execute: the execution
/// jerk limit and the emergency-braking mode (eco-core's `supervisor`, as the closed loop and
/// the Python `Planner.command` use it). Initialise it with [`eco_supervision_default`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcoSupervision {
    /// Jerk limit on the executed acceleration (m/s^3), > 0. Where the plan carries jerk rows
    /// (`EcoProblem::jerk_max` not 0) it must be the same value: what is planned is executed.
    pub jerk_max: f64,
    /// Whether a step whose comfort plan cannot keep d_min while braking at a comfort limit
    /// is planned again with the physical brake limit and executed in the emergency mode.
    /// false: never brake beyond the comfort floor (the paper's loop).
    pub emergency_braking: bool,
    /// Jerk limit on the executed acceleration in the emergency mode (m/s^3); 0: none.
    pub emergency_jerk_max: f64,
    /// The mode is left after this many consecutive steps whose comfort plan keeps d_min.
    pub emergency_release_steps: u32,
}

/// What one step of [`eco_planner_command`] executes, and how its plan was made.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcoCommand {
    /// The apparent acceleration to execute in the step (m/s^2), within every execution
    /// limit (jerk, comfort range, physical limits, standstill, `v_max`).
    pub a: f64,
    /// Whether the step brakes in the emergency mode (or with full braking, the last
    /// fallback where no plan was usable for as long as the last one lasts).
    pub emergency: bool,
    /// Whether the acceleration lay outside the vehicle's physical limits and was clamped.
    pub clamped: bool,
    /// Status of the plan executed (the emergency re-plan's where it was executed).
    pub status: EcoPlanStatus,
    /// Outer iterations of the step's plans, the emergency re-plan's included.
    pub iterations: u32,
    /// QP solves of the step's plans, the emergency re-plan's included.
    pub qp_solves: u32,
    /// KKT residual of the plan executed.
    pub kkt_residual: f64,
    /// Wall time of the step's planning (ms).
    pub solve_ms: f64,
}

/// A planner handle (opaque to C).
pub struct EcoPlanner {
    planner: Box<dyn Planner>,
    plan: Plan,
    /// The supervision of `eco_planner_command`, with the settings and stages it was made for.
    supervisor: Option<(ControllerSettings, bool, usize, Supervisor)>,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_error(message: &str) {
    // An interior NUL cannot come from ecotraj's messages; drop any rather than fail.
    let text = CString::new(message.replace('\0', "")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
}

/// A failed call: its status and message.
struct Failure(EcoStatus, String);

impl From<EcoError> for Failure {
    fn from(e: EcoError) -> Self {
        let status = match &e {
            EcoError::InvalidParameter { .. } | EcoError::InvalidData { .. } => EcoStatus::InvalidParameter,
            EcoError::UnknownName { .. } => EcoStatus::UnknownName,
            EcoError::Solver(_) => EcoStatus::Solver,
            _ => EcoStatus::Internal,
        };
        Failure(status, e.to_string())
    }
}

fn null(what: &str) -> Failure {
    Failure(EcoStatus::NullOrInvalidArgument, format!("`{what}` is NULL"))
}

/// Runs `body`, turning an error or a panic into a status and the thread's last message.
fn guarded(body: impl FnOnce() -> Result<(), Failure>) -> EcoStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => {
            set_error("");
            EcoStatus::Ok
        }
        Ok(Err(Failure(status, message))) => {
            set_error(&message);
            status
        }
        Err(panic) => {
            let what = eco_core::error::panic_message(panic.as_ref());
            set_error(&format!("internal error (a bug in ecotraj): {what}"));
            EcoStatus::Internal
        }
    }
}

/// `defaults` with the keys of the JSON object `text` laid over it (nested objects merged);
/// a key that `defaults` lacks is refused, so that a misspelt setting is never ignored.
fn merge_settings<T: serde::Serialize + serde::de::DeserializeOwned>(
    defaults: &T,
    text: &str,
    planner: &str,
) -> Result<T, Failure> {
    fn merge(base: &mut serde_json::Value, over: serde_json::Value, path: &str, planner: &str) -> Result<(), Failure> {
        match (base, over) {
            (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
                for (k, v) in o {
                    let here = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    if !b.contains_key(&k) {
                        let known = b.keys().cloned().collect::<Vec<_>>().join(", ");
                        let message = format!("unknown setting `{here}` of planner `{planner}` (known: {known})");
                        return Err(Failure(EcoStatus::UnknownName, message));
                    }
                    merge(b.get_mut(&k).expect("checked above"), v, &here, planner)?;
                }
                Ok(())
            }
            (b, o) => {
                *b = o;
                Ok(())
            }
        }
    }
    let over: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        Failure(EcoStatus::InvalidSettings, format!("settings of planner `{planner}`: not valid JSON ({e})"))
    })?;
    if !over.is_object() {
        return Err(Failure(
            EcoStatus::InvalidSettings,
            format!("settings of planner `{planner}`: expected a JSON object"),
        ));
    }
    let mut value = serde_json::to_value(defaults).expect("settings serialise to JSON");
    merge(&mut value, over, "", planner)?;
    serde_json::from_value(value)
        .map_err(|e| Failure(EcoStatus::InvalidSettings, format!("settings of planner `{planner}`: {e}")))
}

fn new_planner(name: &str, settings: Option<&str>) -> Result<Box<dyn Planner>, Failure> {
    Ok(match name {
        "qp" => {
            let s = settings.map(|t| merge_settings(&QpSettings::default(), t, name)).transpose()?.unwrap_or_default();
            Box::new(QpPlanner::new(s)?)
        }
        "sqp" => {
            let s = settings.map(|t| merge_settings(&SqpSettings::default(), t, name)).transpose()?.unwrap_or_default();
            Box::new(SqpPlanner::new(s)?)
        }
        _ => {
            return Err(EcoError::UnknownName {
                kind: "planner",
                name: name.into(),
                known: eco_core::planner::PLANNER_NAMES.join(", "),
            }
            .into())
        }
    })
}

/// The problem's arrays as slices.
///
/// # Safety
/// Each non-NULL array pointer must point to `p.stages` readable f64.
unsafe fn to_horizon_problem(p: &EcoProblem) -> Result<HorizonProblem, Failure> {
    let array = |ptr: *const f64, what: &str| -> Result<Vec<f64>, Failure> {
        if ptr.is_null() {
            return Err(null(what));
        }
        // SAFETY: not NULL, and the caller guarantees `stages` readable values.
        Ok(unsafe { std::slice::from_raw_parts(ptr, p.stages) }.to_vec())
    };
    let problem = HorizonProblem {
        dt: p.dt,
        s0: p.s0,
        v0: p.v0,
        a_prev: p.a_prev,
        leader_s: array(p.leader_s, "problem.leader_s")?,
        leader_v: array(p.leader_v, "problem.leader_v")?,
        grade: array(p.grade, "problem.grade")?,
        weights: Weights { w1: p.w1, w2: p.w2, w3: p.w3 },
        band: GapBand::new(p.d_min, p.d_max, p.time_headway),
        a_min: p.a_min,
        a_max: p.a_max,
        vehicle: VehicleModel::from(&p.vehicle),
        jerk_max: (p.jerk_max != 0.0).then_some(p.jerk_max),
        terminal: (p.terminal_leader_decel != 0.0).then_some(TerminalStop { leader_decel: p.terminal_leader_decel }),
        terminal_cost: (p.terminal_energy_credit != 0.0)
            .then_some(TerminalCost::EnergyCredit { scale: p.terminal_energy_credit }),
        tracking_fade: None,
    };
    problem.validate()?;
    Ok(problem)
}

fn plan_status(s: PlanStatus) -> EcoPlanStatus {
    match s {
        PlanStatus::Converged => EcoPlanStatus::Converged,
        PlanStatus::InfeasibleSoftened => EcoPlanStatus::InfeasibleSoftened,
        PlanStatus::MaxIterations => EcoPlanStatus::MaxIterations,
        // A status added to eco-core later: not known to be executable.
        _ => EcoPlanStatus::Failed,
    }
}

/// The scale of an energy-credit terminal cost (0 for none; the C problem has no other kind).
fn energy_credit(cost: &Option<TerminalCost>) -> f64 {
    match cost {
        Some(TerminalCost::EnergyCredit { scale }) => *scale,
        _ => 0.0,
    }
}

/// Fills `problem` with the defaults: the truck (`Vehicle::truck()`), the `sqp` preset's
/// weights, gap band, comfort bounds, plan jerk limit, terminal condition and terminal energy
/// credit, `dt` 0.1 s, a state at rest, no stages (arrays NULL).
/// Call it first, then set the state, the arrays and what else differs.
///
/// # Safety
/// `problem` must be NULL or point to writable memory for one `EcoProblem`.
#[no_mangle]
pub unsafe extern "C" fn eco_problem_default(problem: *mut EcoProblem) -> EcoStatus {
    guarded(|| {
        let c = settings::preset("sqp")?;
        let value = EcoProblem {
            dt: 0.1,
            s0: 0.0,
            v0: 0.0,
            a_prev: 0.0,
            stages: 0,
            leader_s: std::ptr::null(),
            leader_v: std::ptr::null(),
            grade: std::ptr::null(),
            w1: c.weights.w1,
            w2: c.weights.w2,
            w3: c.weights.w3,
            d_min: c.band.d_min,
            d_max: c.band.d_max,
            time_headway: c.band.time_headway,
            a_min: c.a_min,
            a_max: c.a_max,
            vehicle: EcoVehicle::from(&VehicleModel::from(&Vehicle::truck())),
            jerk_max: c.plan_jerk_max().unwrap_or(0.0),
            terminal_leader_decel: c.terminal.map_or(0.0, |t| t.leader_decel),
            terminal_energy_credit: energy_credit(&c.terminal_cost),
        };
        // SAFETY: the caller guarantees NULL or a writable EcoProblem; NULL is refused.
        let slot = unsafe { problem.as_mut() }.ok_or_else(|| null("problem"))?;
        *slot = value;
        Ok(())
    })
}

/// Creates a planner: `name` "qp" or "sqp"; `settings_json` NULL for the defaults, or a JSON
/// object of the settings to change (e.g. `{"violation_tolerance": 1e-5}`; the names are those of
/// eco-core's `QpSettings` and `SqpSettings`). On success `*out` is the new planner.
///
/// # Safety
/// `name` and a non-NULL `settings_json` must be NUL-terminated strings; `out` must point to
/// writable memory for one pointer.
#[no_mangle]
pub unsafe extern "C" fn eco_planner_new(
    name: *const c_char,
    settings_json: *const c_char,
    out: *mut *mut EcoPlanner,
) -> EcoStatus {
    guarded(|| {
        let text = |ptr: *const c_char, what: &str| -> Result<&str, Failure> {
            // SAFETY: not NULL (checked by the caller of this closure), NUL-terminated by contract.
            unsafe { CStr::from_ptr(ptr) }
                .to_str()
                .map_err(|_| Failure(EcoStatus::NullOrInvalidArgument, format!("`{what}` is not UTF-8")))
        };
        if name.is_null() {
            return Err(null("name"));
        }
        if out.is_null() {
            return Err(null("out"));
        }
        let name = text(name, "name")?;
        let settings = if settings_json.is_null() { None } else { Some(text(settings_json, "settings_json")?) };
        let planner = new_planner(name, settings)?;
        let handle = Box::new(EcoPlanner { planner, plan: Plan::with_stages(0), supervisor: None });
        // SAFETY: `out` is not NULL and writable by contract.
        unsafe { *out = Box::into_raw(handle) };
        Ok(())
    })
}

/// Plans one horizon problem and fills `*plan` (its arrays belong to the planner). The planner
/// keeps what it needs to warm-start the next step (call `eco_planner_reset` for a new run).
///
/// # Safety
/// `planner` must come from `eco_planner_new` and not be freed; `problem` must point to an
/// `EcoProblem` whose arrays hold `stages` values; `plan` must point to a writable `EcoPlan`.
#[no_mangle]
pub unsafe extern "C" fn eco_planner_plan(
    planner: *mut EcoPlanner,
    problem: *const EcoProblem,
    plan: *mut EcoPlan,
) -> EcoStatus {
    guarded(|| {
        // SAFETY: each pointer is NULL (refused) or valid as the contract says.
        let handle = unsafe { planner.as_mut() }.ok_or_else(|| null("planner"))?;
        let problem = unsafe { problem.as_ref() }.ok_or_else(|| null("problem"))?;
        let out = unsafe { plan.as_mut() }.ok_or_else(|| null("plan"))?;
        // SAFETY: the arrays hold `stages` values by contract.
        let p = unsafe { to_horizon_problem(problem) }?;
        handle.planner.plan(&p, &mut handle.plan)?;
        *out = c_plan(&handle.plan);
        Ok(())
    })
}

/// The C view of a plan (its arrays borrowed from `r`).
fn c_plan(r: &Plan) -> EcoPlan {
    EcoPlan {
        stages: r.a.len(),
        s: r.s.as_ptr(),
        v: r.v.as_ptr(),
        a: r.a.as_ptr(),
        u: r.u.as_ptr(),
        b: r.b.as_ptr(),
        status: plan_status(r.status),
        iterations: r.iterations,
        qp_iterations: r.qp_iterations,
        objective: r.objective,
        kkt_residual: r.kkt_residual,
        gap_violation: r.gap_violation,
        gap_excess: r.gap_excess,
    }
}

/// Fills `supervision` with the defaults of the `sqp` preset: jerk limit 1 m/s^3, emergency
/// braking on with its jerk limit of 10 m/s^3, left after 10 steps.
///
/// # Safety
/// `supervision` must be NULL or point to writable memory for one `EcoSupervision`.
#[no_mangle]
pub unsafe extern "C" fn eco_supervision_default(supervision: *mut EcoSupervision) -> EcoStatus {
    guarded(|| {
        let value = default_supervision()?;
        // SAFETY: the caller guarantees NULL or a writable EcoSupervision; NULL is refused.
        let slot = unsafe { supervision.as_mut() }.ok_or_else(|| null("supervision"))?;
        *slot = value;
        Ok(())
    })
}

/// The `sqp` preset's supervision.
fn default_supervision() -> Result<EcoSupervision, Failure> {
    let c = settings::preset("sqp")?;
    Ok(EcoSupervision {
        jerk_max: c.jerk_max,
        emergency_braking: true,
        emergency_jerk_max: c.emergency.jerk_max.unwrap_or(0.0),
        emergency_release_steps: c.emergency.release_steps as u32,
    })
}

/// An invalid parameter of the C call, named as eco-core names one.
fn invalid(name: &str, reason: String) -> Failure {
    EcoError::InvalidParameter { name: name.into(), reason }.into()
}

/// The closed loop's settings of a supervision for problem `p`.
fn supervision_settings(s: &EcoSupervision, p: &HorizonProblem) -> Result<ControllerSettings, Failure> {
    if let Some(j) = p.jerk_max {
        if s.jerk_max != j {
            return Err(invalid(
                "supervision.jerk_max",
                format!("must be the plan's jerk limit problem.jerk_max = {j}, got {}", s.jerk_max),
            ));
        }
    }
    if !(s.emergency_jerk_max.is_finite() && s.emergency_jerk_max >= 0.0) {
        return Err(invalid(
            "supervision.emergency_jerk_max",
            format!("must be >= 0 (0: none), got {}", s.emergency_jerk_max),
        ));
    }
    // Of the closed loop's settings the supervision reads the limits and the emergency mode.
    let mut c = settings::preset("sqp")?;
    (c.a_min, c.a_max) = (p.a_min, p.a_max);
    c.jerk_max = s.jerk_max;
    c.plan_jerk = p.jerk_max.is_some();
    c.emergency = EmergencySettings {
        jerk_max: (s.emergency_jerk_max > 0.0).then_some(s.emergency_jerk_max),
        release_steps: s.emergency_release_steps as usize,
    };
    c.validate()?;
    Ok(c)
}

/// Plans one horizon problem, warm from the previous step, and fills `*command` with the
/// acceleration to execute on grade `theta` (rad) under the closed loop's supervision: the
/// emergency-braking mode with its hysteresis, the shifted last plan where no plan is usable,
/// and the execution limits (jerk, comfort range, physical limits, standstill, `v_max`).
/// This is the step `simulate` and the Python `Planner.command` take; a host executes
/// `command.a`, not `plan.a[0]`. `supervision` NULL takes [`eco_supervision_default`]'s;
/// `plan` NULL skips it, otherwise it receives the comfort plan (as `eco_planner_plan`).
/// The mode and the fallback plan carry from step to step; `eco_planner_reset` forgets them,
/// and so does a change of the supervision, the limits or the number of stages.
///
/// # Safety
/// `planner` must come from `eco_planner_new` and not be freed; `problem` must point to an
/// `EcoProblem` whose arrays hold `stages` values; `supervision` must be NULL or point to an
/// `EcoSupervision`; `command` must point to a writable `EcoCommand`, `plan` be NULL or point
/// to a writable `EcoPlan`.
#[no_mangle]
pub unsafe extern "C" fn eco_planner_command(
    planner: *mut EcoPlanner,
    problem: *const EcoProblem,
    supervision: *const EcoSupervision,
    theta: f64,
    command: *mut EcoCommand,
    plan: *mut EcoPlan,
) -> EcoStatus {
    guarded(|| {
        // SAFETY: each pointer is NULL (refused, or allowed where documented) or valid as the
        // contract says.
        let handle = unsafe { planner.as_mut() }.ok_or_else(|| null("planner"))?;
        let problem = unsafe { problem.as_ref() }.ok_or_else(|| null("problem"))?;
        let out = unsafe { command.as_mut() }.ok_or_else(|| null("command"))?;
        let supervision = match unsafe { supervision.as_ref() } {
            Some(s) => *s,
            None => default_supervision()?,
        };
        if !theta.is_finite() {
            return Err(invalid("theta", format!("must be finite, got {theta}")));
        }
        // SAFETY: the arrays hold `stages` values by contract.
        let mut p = unsafe { to_horizon_problem(problem) }?;
        let ctl = supervision_settings(&supervision, &p)?;
        let (braking, stages) = (supervision.emergency_braking, p.stages());
        if !matches!(&handle.supervisor, Some((c, b, n, _)) if *c == ctl && *b == braking && *n == stages) {
            handle.supervisor = None;
        }
        let (.., supervisor) =
            handle.supervisor.get_or_insert_with(|| (ctl, braking, stages, Supervisor::new(ctl, braking, stages)));
        let c = supervisor.step(handle.planner.as_mut(), &mut p, &mut handle.plan, theta, None)?;
        *out = EcoCommand {
            a: c.a,
            emergency: c.emergency,
            clamped: c.clamped,
            status: plan_status(c.status),
            iterations: c.iterations,
            qp_solves: c.qp_solves,
            kkt_residual: c.kkt_residual,
            solve_ms: c.solve_ms,
        };
        // SAFETY: NULL (skipped) or a writable EcoPlan by contract.
        if let Some(slot) = unsafe { plan.as_mut() } {
            *slot = c_plan(&handle.plan);
        }
        Ok(())
    })
}

/// Forgets what the planner carried from step to step (a new run starts).
///
/// # Safety
/// `planner` must come from `eco_planner_new` and not be freed.
#[no_mangle]
pub unsafe extern "C" fn eco_planner_reset(planner: *mut EcoPlanner) -> EcoStatus {
    guarded(|| {
        // SAFETY: NULL (refused) or a live planner by contract.
        let handle = unsafe { planner.as_mut() }.ok_or_else(|| null("planner"))?;
        handle.planner.reset();
        if let Some((.., supervisor)) = handle.supervisor.as_mut() {
            supervisor.reset();
        }
        Ok(())
    })
}

/// Frees a planner (NULL is allowed and does nothing).
///
/// # Safety
/// `planner` must be NULL or come from `eco_planner_new`, and is not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn eco_planner_free(planner: *mut EcoPlanner) {
    if !planner.is_null() {
        // SAFETY: made by Box::into_raw in eco_planner_new and freed once, by contract. A
        // panic in a planner's Drop is not possible (plain data), so no guard is needed.
        drop(unsafe { Box::from_raw(planner) });
    }
}

/// The message of the last call on this thread that did not return `ECO_STATUS_OK` ("" after
/// a success). Valid until the next eco_ call on the same thread.
#[no_mangle]
pub extern "C" fn eco_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_the_internal_status_with_its_message() {
        let status = guarded(|| panic!("boom"));
        assert_eq!(status, EcoStatus::Internal);
        let message = unsafe { CStr::from_ptr(eco_last_error()) }.to_str().unwrap().to_string();
        assert_eq!(message, "internal error (a bug in ecotraj): boom");
        assert_eq!(guarded(|| Ok(())), EcoStatus::Ok);
        assert_eq!(unsafe { CStr::from_ptr(eco_last_error()) }.to_bytes(), b"");
    }
}
