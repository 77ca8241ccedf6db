//! From a plan to the acceleration a vehicle executes: the emergency-braking mode with its
//! hysteresis, the fallback when no plan is usable, and the execution limits (jerk, comfort
//! range, the vehicle's physical limits, standstill and the speed limit).
//!
//! The closed loop ([`mod@crate::simulate`]) and the planner handle ([`crate::handle`], and
//! through it SUMO and the C API) both command through one [`Supervisor`], so that every host
//! loop brakes, falls back and limits the same way.

use std::time::Instant;

use crate::error::Result;
use crate::planner::{Plan, PlanStatus, Planner};
use crate::problem::HorizonProblem;
use crate::safety::release_jerk;
use crate::settings::ControllerSettings;

/// Tolerance (m, m/s^2) of the distance and limit checks: the planners' feasibility tolerance.
const TOLERANCE: f64 = 1e-6;

/// What one step commands, and how the plan behind it was made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The acceleration to execute in the step (m/s^2), within every execution limit.
    pub a: f64,
    /// Whether the step brakes in the emergency mode (or with full braking, the last
    /// fallback).
    pub emergency: bool,
    /// Whether the commanded acceleration lay outside the vehicle's physical limits (or was
    /// not finite) and was clamped to them.
    pub clamped: bool,
    /// Status of the plan executed (the emergency re-plan's where it was executed).
    pub status: PlanStatus,
    /// SQP iterations of the step's plans, the emergency re-plan's included.
    pub iterations: u32,
    /// QP solves of the step's plans, the emergency re-plan's included.
    pub qp_solves: u32,
    /// KKT residual of the plan executed.
    pub kkt_residual: f64,
    /// Wall time of the step's planning (ms), the emergency re-plan included.
    pub solve_ms: f64,
}

/// The emergency mode and the fallback plan of one run. Settings are the run's; the state is
/// reset with [`Supervisor::reset`] at the start of a new run.
#[derive(Debug, Clone)]
pub struct Supervisor {
    settings: ControllerSettings,
    emergency_braking: bool,
    in_emergency: bool,
    /// Comfort plans in a row that kept d_min while in the emergency mode.
    release_count: usize,
    emergency_plan: Plan,
    /// The last usable comfort plan and how many steps ago it was made.
    last_good: Plan,
    last_age: Option<usize>,
}

impl Supervisor {
    /// A supervisor for plans of `stages` stages under `settings`; `emergency_braking` false
    /// never brakes beyond the comfort limits (the paper's loop).
    pub fn new(settings: ControllerSettings, emergency_braking: bool, stages: usize) -> Self {
        Supervisor {
            settings,
            emergency_braking,
            in_emergency: false,
            release_count: 0,
            emergency_plan: Plan::with_stages(stages),
            last_good: Plan::with_stages(stages),
            last_age: None,
        }
    }

    /// Forgets the mode and the last plan: a new run starts.
    pub fn reset(&mut self) {
        self.in_emergency = false;
        self.release_count = 0;
        self.last_age = None;
    }

    /// Whether the supervisor is in the emergency mode.
    pub fn in_emergency(&self) -> bool {
        self.in_emergency
    }

    /// The last usable comfort plan and how many steps ago it was made.
    pub fn last_good(&self) -> Option<(&Plan, usize)> {
        self.last_age.map(|age| (&self.last_good, age))
    }

    /// Plans `problem` (the ego at `problem.s0`, `problem.v0`, `problem.a_prev`) into `plan`
    /// and decides the step's command on grade `theta` (rad).
    ///
    /// The emergency mode is entered when the comfort plan's distance to the predicted leader
    /// falls below d_min while it brakes at a comfort limit (the floor a_min, or the jerk
    /// limit in a plan that has one), and the plan made again with the physical brake limit
    /// (a_min = -(b_max + R), the emergency jerk limit) brakes harder than the comfort plan by
    /// more than one jerk step. In the mode every step executes the emergency plan under the
    /// emergency jerk limit; it is left after `release_steps` consecutive steps whose comfort
    /// plan keeps d_min. A step without a usable plan executes the last usable plan shifted,
    /// and brakes fully once that is used up.
    ///
    /// `record`, if given, receives the emergency re-plan's problem. `problem` is returned
    /// as it came. Errors: those of the planner (a malformed problem, an interrupt).
    pub fn step(
        &mut self,
        planner: &mut dyn Planner,
        problem: &mut HorizonProblem,
        plan: &mut Plan,
        theta: f64,
        record: Option<&mut Vec<HorizonProblem>>,
    ) -> Result<Command> {
        let ctl = self.settings;
        let dt = problem.dt;
        let (v, a_prev) = (problem.v0, problem.a_prev);
        let model = problem.vehicle;
        let jerk_step = ctl.jerk_max * dt;

        let started = Instant::now();
        planner.plan(problem, plan)?;
        let mut cmd = Command {
            a: f64::NAN,
            emergency: false,
            clamped: false,
            status: plan.status,
            iterations: plan.iterations,
            qp_solves: plan.qp_solves,
            kkt_residual: plan.kkt_residual,
            solve_ms: 0.0,
        };

        let mut a_cmd;
        if plan.status.is_usable() && plan.a[0].is_finite() {
            a_cmd = plan.a[0];
            let keeps_d_min = keeps_the_distance(plan, problem, TOLERANCE);
            if self.in_emergency {
                self.release_count = if keeps_d_min { self.release_count + 1 } else { 0 };
                self.in_emergency = self.release_count < ctl.emergency.release_steps;
            }
            let entering = !self.in_emergency && !keeps_d_min && brakes_at_a_comfort_limit(plan, problem);
            if self.emergency_braking && (self.in_emergency || entering) {
                // Plan again with the physical brake limit and the emergency jerk limit.
                let (a_min, jerk_max) = (problem.a_min, problem.jerk_max);
                problem.a_min = -(model.b_max + model.resistance(v, theta).max(0.0));
                if problem.jerk_max.is_some() {
                    problem.jerk_max = ctl.emergency.jerk_max;
                }
                if let Some(r) = record {
                    r.push(problem.clone());
                }
                let planned = planner.plan(problem, &mut self.emergency_plan);
                problem.a_min = a_min;
                problem.jerk_max = jerk_max;
                planned?;
                let e = &self.emergency_plan;
                let usable = e.status.is_usable() && e.a[0].is_finite();
                if usable && (self.in_emergency || e.a[0] < a_cmd - jerk_step) {
                    a_cmd = e.a[0];
                    cmd.emergency = true;
                    cmd.iterations += e.iterations;
                    cmd.qp_solves += e.qp_solves;
                    cmd.kkt_residual = e.kkt_residual;
                    cmd.status = e.status;
                }
            }
            if cmd.emergency && !self.in_emergency {
                self.in_emergency = true;
                self.release_count = 0;
            }
            if !cmd.emergency {
                self.in_emergency = false;
                self.last_good.clone_from(plan);
                self.last_age = Some(0);
            }
        } else {
            // The fallback of the design: the shifted previous plan, else full braking.
            let n = self.last_good.a.len();
            a_cmd = match self.last_age {
                Some(age) if age + 1 < n => {
                    self.last_age = Some(age + 1);
                    self.last_good.a[age + 1]
                }
                _ => {
                    self.last_age = None;
                    cmd.emergency = true;
                    -(model.b_max + model.resistance(v, theta).max(0.0))
                }
            };
        }
        cmd.solve_ms = started.elapsed().as_secs_f64() * 1e3;

        // Execution: the jerk limit (the emergency one in an emergency) and the comfort range
        // (not in an emergency; widened to what the jerk limit allows from a_prev, so leaving
        // an emergency ramps back), then the vehicle's physical limits.
        let r = model.resistance(v, theta);
        let (phys_lo, phys_hi) = (-model.b_max - r, model.u_max - r);
        cmd.clamped = !(a_cmd.is_finite() && a_cmd >= phys_lo - TOLERANCE && a_cmd <= phys_hi + TOLERANCE);
        let mut a = if a_cmd.is_finite() { a_cmd } else { phys_lo };
        if cmd.emergency {
            if let Some(j) = ctl.emergency.jerk_max {
                a = a.clamp(a_prev - j * dt, a_prev + j * dt);
            }
        } else {
            // A plan with the jerk limit may release braking faster where the comfort limit
            // would not finish before standstill (`release_jerk`); execution follows it.
            let mut release = if ctl.plan_jerk { release_jerk(ctl.jerk_max, a_prev, v, dt) * dt } else { jerk_step };
            // Braking below the comfort floor (the emergency mode just left) is released at
            // the emergency jerk limit: at the comfort one, a release from -6 m/s^2 would go
            // on braking for seconds after the danger has passed.
            if a_prev < ctl.a_min {
                release = release.max(ctl.emergency.jerk_max.map_or(f64::INFINITY, |j| j * dt));
            }
            a = a.clamp(a_prev - jerk_step, a_prev + release);
            a = a.clamp(ctl.a_min.min(a_prev + release), ctl.a_max.max(a_prev - jerk_step));
        }
        a = a.min(phys_hi).max(phys_lo);
        if v + a * dt < 0.0 {
            a = -v / dt;
        }
        if v + a * dt > model.v_max {
            a = ((model.v_max - v) / dt).max(a.min(0.0));
        }
        cmd.a = a;
        Ok(cmd)
    }
}

/// Whether a plan keeps the distance to the predicted leader, SL_i - S_i, at least d_min on
/// every stage, or, where the distance is below d_min already (a cut-in), at least the
/// distance now. This decides emergency braking: the band's lower side, SL - (S + t_h V) >=
/// d_min, is the ACC's target and may be softened under comfort braking (a cut-in closer
/// than the time headway), the distance d_min is the margin that must hold. A leader that cut
/// in closer than d_min and is not closing in is left to comfort braking: braking harder
/// would only reopen the gap sooner, at the cost of the traffic behind.
fn keeps_the_distance(plan: &Plan, p: &HorizonProblem, tol: f64) -> bool {
    let floor = p.band.d_min.min(p.leader_s[0] - p.s0);
    (1..plan.s.len()).all(|i| p.leader_s[i] - plan.s[i] >= floor - tol)
}

/// Whether a plan brakes at a comfort limit on some stage: the floor a_min, or (in a plan
/// with a jerk limit) a braking stage whose deceleration grows at the limit. Only then can
/// the comfort limits be what breaks d_min: a plan off them everywhere is a KKT point of the
/// problem with them lowered too, so planning again returns it unchanged. At N = 1000 a
/// softened plan can cut d_min tens of seconds ahead without braking (the leader's forecast
/// runs away), and the re-plan, every step, also left the planner warm from the emergency
/// problem.
fn brakes_at_a_comfort_limit(plan: &Plan, p: &HorizonProblem) -> bool {
    let eps = 1e-4;
    let at_floor = plan.a.iter().enumerate().any(|(i, &a)| a <= p.accel_bounds(i).0 + eps);
    let at_jerk = p.jerk_steps().is_some_and(|(step, _)| {
        (0..plan.a.len()).any(|i| {
            let before = if i == 0 { p.a_prev } else { plan.a[i - 1] };
            plan.a[i] < 0.0 && plan.a[i] <= before - step + eps
        })
    });
    at_floor || at_jerk
}
