//! The C interface called as C calls it: the plans equal the Rust planners' on recorded
//! problems, and every misuse gets its status and a message.

use std::ffi::{CStr, CString};
use std::ptr;

use eco_c::*;
use eco_core::planner::{Plan, Planner, QpPlanner, QpSettings, SqpPlanner, SqpSettings};
use eco_core::{settings, HorizonProblem, Vehicle, VehicleModel};

fn fixture_problems() -> Vec<HorizonProblem> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/horizon_problems.json");
    let text = std::fs::read_to_string(path).expect("the recorded problems");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["problems"]
        .as_array()
        .unwrap()
        .iter()
        .step_by(16)
        .enumerate()
        .map(|(i, e)| {
            let mut p: HorizonProblem = serde_json::from_value(e["problem"].clone()).unwrap();
            // Every other problem with the default presets' jerk rows and terminal condition.
            if i % 2 == 1 {
                let s = settings::preset("sqp").unwrap();
                (p.jerk_max, p.terminal) = (s.plan_jerk_max(), s.terminal);
            }
            p
        })
        .collect()
}

fn last_error() -> String {
    unsafe { CStr::from_ptr(eco_last_error()) }.to_str().unwrap().to_string()
}

fn new_planner(name: &str, settings: Option<&str>) -> (EcoStatus, *mut EcoPlanner) {
    let name = CString::new(name).unwrap();
    let settings = settings.map(|s| CString::new(s).unwrap());
    let mut out = ptr::null_mut();
    let status =
        unsafe { eco_planner_new(name.as_ptr(), settings.as_ref().map_or(ptr::null(), |s| s.as_ptr()), &mut out) };
    (status, out)
}

/// The C struct of a problem (arrays borrowed from `p`).
fn c_problem(p: &HorizonProblem) -> EcoProblem {
    let mut c = std::mem::MaybeUninit::<EcoProblem>::uninit();
    assert_eq!(unsafe { eco_problem_default(c.as_mut_ptr()) }, EcoStatus::Ok);
    let mut c = unsafe { c.assume_init() };
    c.dt = p.dt;
    c.s0 = p.s0;
    c.v0 = p.v0;
    c.a_prev = p.a_prev;
    c.stages = p.stages();
    c.leader_s = p.leader_s.as_ptr();
    c.leader_v = p.leader_v.as_ptr();
    c.grade = p.grade.as_ptr();
    (c.w1, c.w2, c.w3) = (p.weights.w1, p.weights.w2, p.weights.w3);
    (c.d_min, c.d_max, c.time_headway) = (p.band.d_min, p.band.d_max, p.band.time_headway);
    (c.a_min, c.a_max) = (p.a_min, p.a_max);
    c.vehicle = EcoVehicle::from(&p.vehicle);
    c.jerk_max = p.jerk_max.unwrap_or(0.0);
    c.terminal_leader_decel = p.terminal.map_or(0.0, |t| t.leader_decel);
    c.terminal_energy_credit = match p.terminal_cost {
        Some(eco_core::TerminalCost::EnergyCredit { scale }) => scale,
        None => 0.0,
        Some(other) => panic!("the C problem has no {other:?}"),
    };
    c
}

fn slice<'a>(p: *const f64, n: usize) -> &'a [f64] {
    unsafe { std::slice::from_raw_parts(p, n) }
}

#[test]
fn the_default_problem_is_the_truck_with_the_sqp_preset() {
    let mut c = std::mem::MaybeUninit::<EcoProblem>::uninit();
    assert_eq!(unsafe { eco_problem_default(c.as_mut_ptr()) }, EcoStatus::Ok);
    let c = unsafe { c.assume_init() };
    let s = settings::preset("sqp").unwrap();
    let t = VehicleModel::from(&Vehicle::truck());
    assert_eq!((c.w1, c.w2, c.w3), (s.weights.w1, s.weights.w2, s.weights.w3));
    assert_eq!((c.d_min, c.d_max, c.time_headway), (s.band.d_min, s.band.d_max, s.band.time_headway));
    assert_eq!((c.a_min, c.a_max, c.dt), (s.a_min, s.a_max, 0.1));
    assert_eq!((c.vehicle.k1, c.vehicle.v_max, c.vehicle.fuel_o), (t.k1, t.v_max, t.fuel.o));
    assert!(c.stages == 0 && c.leader_s.is_null());
    assert_eq!(Some(c.jerk_max), s.plan_jerk_max());
    assert_eq!(Some(c.terminal_leader_decel), s.terminal.map(|t| t.leader_decel));
    assert_eq!(s.terminal_cost, Some(eco_core::TerminalCost::EnergyCredit { scale: c.terminal_energy_credit }));
    assert_eq!(unsafe { eco_problem_default(ptr::null_mut()) }, EcoStatus::NullOrInvalidArgument);
}

#[test]
fn plans_through_the_c_interface_equal_the_rust_planners() {
    let problems = fixture_problems();
    assert!(problems.len() >= 10);
    for name in ["qp", "sqp"] {
        let (status, planner) = new_planner(name, None);
        assert_eq!(status, EcoStatus::Ok, "{}", last_error());
        let mut rust: Box<dyn Planner> = match name {
            "qp" => Box::new(QpPlanner::new(QpSettings::default()).unwrap()),
            _ => Box::new(SqpPlanner::new(SqpSettings::default()).unwrap()),
        };
        let mut want = Plan::with_stages(0);
        // In sequence, warm-started on both sides as in a closed loop.
        for p in &problems {
            let c = c_problem(p);
            let mut got = std::mem::MaybeUninit::<EcoPlan>::uninit();
            assert_eq!(unsafe { eco_planner_plan(planner, &c, got.as_mut_ptr()) }, EcoStatus::Ok, "{}", last_error());
            let got = unsafe { got.assume_init() };
            rust.plan(p, &mut want).unwrap();
            assert_eq!(got.stages, p.stages());
            assert_eq!(slice(got.a, got.stages), &want.a[..], "{name}");
            assert_eq!(slice(got.v, got.stages), &want.v[..], "{name}");
            assert_eq!(slice(got.s, got.stages), &want.s[..], "{name}");
            assert_eq!(slice(got.u, got.stages), &want.u[..], "{name}");
            assert_eq!(slice(got.b, got.stages), &want.b[..], "{name}");
            assert_eq!((got.iterations, got.objective), (want.iterations, want.objective));
            assert_eq!(last_error(), "");
        }
        assert_eq!(unsafe { eco_planner_reset(planner) }, EcoStatus::Ok);
        unsafe { eco_planner_free(planner) };
    }
}

#[test]
fn settings_are_json_over_the_defaults_and_checked() {
    let (status, planner) = new_planner("qp", Some(r#"{"violation_tolerance": 1e-5, "clarabel": {"max_iter": 50}}"#));
    assert_eq!(status, EcoStatus::Ok, "{}", last_error());
    unsafe { eco_planner_free(planner) };
    let (status, _) = new_planner("qp", Some(r#"{"violation_tolerence": 1}"#));
    assert_eq!(status, EcoStatus::UnknownName);
    assert!(last_error().contains("unknown setting `violation_tolerence` of planner `qp`"), "{}", last_error());
    let (status, _) = new_planner("sqp", Some("{not json"));
    assert_eq!(status, EcoStatus::InvalidSettings);
    assert!(last_error().contains("not valid JSON"), "{}", last_error());
    let (status, _) = new_planner("qp", Some(r#"{"violation_tolerance": -1}"#));
    assert_eq!(status, EcoStatus::InvalidParameter);
    assert!(last_error().contains("violation_tolerance"), "{}", last_error());
}

#[test]
fn misuse_gets_a_status_and_a_message() {
    let (status, _) = new_planner("nlp", None);
    assert_eq!(status, EcoStatus::UnknownName);
    assert_eq!(last_error(), "unknown planner `nlp` (known: qp, sqp)");
    let mut out = ptr::null_mut();
    assert_eq!(unsafe { eco_planner_new(ptr::null(), ptr::null(), &mut out) }, EcoStatus::NullOrInvalidArgument);
    assert_eq!(last_error(), "`name` is NULL");

    let (_, planner) = new_planner("qp", None);
    let p = &fixture_problems()[0];
    let mut plan = std::mem::MaybeUninit::<EcoPlan>::uninit();
    let mut c = c_problem(p);
    c.stages = 1;
    assert_eq!(unsafe { eco_planner_plan(planner, &c, plan.as_mut_ptr()) }, EcoStatus::InvalidParameter);
    assert!(last_error().contains("at least 2 stages"), "{}", last_error());
    let mut c = c_problem(p);
    c.grade = ptr::null();
    assert_eq!(unsafe { eco_planner_plan(planner, &c, plan.as_mut_ptr()) }, EcoStatus::NullOrInvalidArgument);
    assert_eq!(last_error(), "`problem.grade` is NULL");
    let c = c_problem(p);
    assert_eq!(unsafe { eco_planner_plan(ptr::null_mut(), &c, plan.as_mut_ptr()) }, EcoStatus::NullOrInvalidArgument);
    assert_eq!(unsafe { eco_planner_plan(planner, &c, ptr::null_mut()) }, EcoStatus::NullOrInvalidArgument);
    assert_eq!(unsafe { eco_planner_reset(ptr::null_mut()) }, EcoStatus::NullOrInvalidArgument);
    // After all that, the planner still plans.
    assert_eq!(unsafe { eco_planner_plan(planner, &c, plan.as_mut_ptr()) }, EcoStatus::Ok);
    unsafe { eco_planner_free(planner) };
    unsafe { eco_planner_free(ptr::null_mut()) };
}

fn default_supervision() -> EcoSupervision {
    let mut s = std::mem::MaybeUninit::<EcoSupervision>::uninit();
    assert_eq!(unsafe { eco_supervision_default(s.as_mut_ptr()) }, EcoStatus::Ok);
    unsafe { s.assume_init() }
}

/// A leader 40 m ahead at 20 m/s that brakes at `decel` after 2 s, the truck behind at
/// 20 m/s; each step's problem from the planner handle, commanded through the C interface and
/// through `PlannerHandle::command`. Returns both command sequences.
fn commanded(decel: f64, seconds: f64) -> (Vec<EcoCommand>, Vec<eco_core::supervisor::Command>) {
    use eco_core::handle::{Ego, Leader};
    let mut handle = eco_core::PlannerHandle::with_preset("sqp", &Vehicle::truck(), 5.0, 0.1, Some("sqp")).unwrap();
    let (_, planner) = new_planner("sqp", None);
    let supervision = default_supervision();
    let (mut sl, mut vl, mut s, mut v, mut a_prev) = (40.0, 20.0, 0.0, 20.0, 0.0);
    let (mut from_c, mut from_rust) = (vec![], vec![]);
    for k in 0..(seconds / 0.1) as usize {
        let al = if k as f64 * 0.1 >= 2.0 && vl > 0.0 { -decel } else { 0.0 };
        let grade = vec![0.0; handle.stages()];
        let p = handle.problem(Ego { s, v, a_prev }, &Leader::State { s: sl, v: vl, a: al }, &grade).unwrap();
        let reference = handle.command(&p, 0.0).unwrap();
        let mut cmd = std::mem::MaybeUninit::<EcoCommand>::uninit();
        let c = c_problem(&p);
        let status = unsafe { eco_planner_command(planner, &c, &supervision, 0.0, cmd.as_mut_ptr(), ptr::null_mut()) };
        assert_eq!(status, EcoStatus::Ok, "{}", last_error());
        let cmd = unsafe { cmd.assume_init() };
        let a = reference.a;
        (s, v, a_prev) = (s + v * 0.1 + 0.5 * a * 0.01, (v + a * 0.1).max(0.0), a);
        let vl_next = (vl + al * 0.1).max(0.0);
        sl += 0.5 * (vl + vl_next) * 0.1;
        vl = vl_next;
        from_c.push(cmd);
        from_rust.push(reference);
    }
    unsafe { eco_planner_free(planner) };
    (from_c, from_rust)
}

#[test]
fn the_c_command_is_the_closed_loops_supervised_command() {
    // A leader braking at 8 m/s^2 (beyond the comfort floor of 3): the emergency mode acts.
    let (from_c, from_rust) = commanded(8.0, 8.0);
    for (k, (c, r)) in from_c.iter().zip(&from_rust).enumerate() {
        assert_eq!(c.a, r.a, "step {k}");
        assert_eq!((c.emergency, c.clamped, c.iterations), (r.emergency, r.clamped, r.iterations), "step {k}");
    }
    assert!(from_c.iter().any(|c| c.emergency), "a hard stop needs the emergency mode");
    assert!(from_c.iter().map(|c| c.a).fold(f64::INFINITY, f64::min) < -3.0 - 1e-9);
    // Braking gently, the command never leaves the comfort range.
    let (gentle, _) = commanded(1.5, 8.0);
    assert!(gentle.iter().all(|c| !c.emergency && c.a >= -3.0 - 1e-9));
}

#[test]
fn the_c_command_checks_its_supervision_and_pointers() {
    let p = fixture_problems().into_iter().nth(1).unwrap(); // one with the jerk rows
    let c = c_problem(&p);
    let (_, planner) = new_planner("sqp", None);
    let mut cmd = std::mem::MaybeUninit::<EcoCommand>::uninit();
    let mut s = default_supervision();
    s.jerk_max = 2.0 * c.jerk_max;
    let status = unsafe { eco_planner_command(planner, &c, &s, 0.0, cmd.as_mut_ptr(), ptr::null_mut()) };
    assert_eq!(status, EcoStatus::InvalidParameter);
    assert!(last_error().contains("supervision.jerk_max"), "{}", last_error());
    let status = unsafe { eco_planner_command(planner, &c, ptr::null(), f64::NAN, cmd.as_mut_ptr(), ptr::null_mut()) };
    assert_eq!(status, EcoStatus::InvalidParameter);
    assert!(last_error().contains("theta"), "{}", last_error());
    let status = unsafe { eco_planner_command(planner, &c, ptr::null(), 0.0, ptr::null_mut(), ptr::null_mut()) };
    assert_eq!(status, EcoStatus::NullOrInvalidArgument);
    let mut plan = std::mem::MaybeUninit::<EcoPlan>::uninit();
    let status = unsafe { eco_planner_command(planner, &c, ptr::null(), 0.0, cmd.as_mut_ptr(), plan.as_mut_ptr()) };
    assert_eq!(status, EcoStatus::Ok, "{}", last_error());
    let (cmd, plan) = unsafe { (cmd.assume_init(), plan.assume_init()) };
    assert_eq!(plan.stages, p.stages());
    // The command is the plan's first acceleration within the jerk step from a_prev.
    assert!((cmd.a - p.a_prev).abs() <= c.jerk_max * p.dt + 1e-9);
    unsafe { eco_planner_free(planner) };
}
