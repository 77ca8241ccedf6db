//! The closed loop (Algorithm 2 of the paper): every dt, update
//! the leader from the cycle, predict it, set the grade, plan, execute the first control
//! under the jerk limit and the vehicle's physical limits, and account for the fuel.

use serde::{Deserialize, Serialize};

use crate::cycle::{Cycle, LeaderTrace};
use crate::error::{positive, EcoError, Result};
use crate::forecast::LeaderObservation;
use crate::interrupt::Interrupt;
use crate::metrics::{LeaderMetrics, RunMetrics};
use crate::planner::{Plan, PlanStatus, Planner};
use crate::problem::{HorizonProblem, VehicleModel};
use crate::road::Road;
use crate::settings::ControllerSettings;
use crate::supervisor::Supervisor;
use crate::vehicle::Vehicle;

/// How a closed-loop run is set up (everything but vehicle, road, cycle and planner).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Step and stage length (s). Default 0.1.
    pub dt: f64,
    /// Planning horizon H (s); N = round(H / dt) stages. Default 5.
    pub horizon: f64,
    /// Simulated window ts..te (s of cycle time). None: the whole cycle.
    pub window: Option<(f64, f64)>,
    /// Initial distance to the leader (m), the ego at the leader's speed (at most its v_max).
    /// Default 50.
    pub d_init: f64,
    /// Grade along the planned positions (true) or the current grade for every stage. Default true.
    pub slope_prediction: bool,
    /// A braking leader is predicted to stop rather than reverse. Default true (the paper: false).
    pub leader_stops: bool,
    /// Brake beyond the comfort limits when the gap's lower side needs it. Default true.
    /// Emergency braking is a mode (`ControllerSettings::emergency`). It is entered when the
    /// comfort plan's distance to the predicted leader falls below d_min while it brakes at a
    /// comfort limit (the floor a_min, or the
    /// jerk limit in a plan that has one), and the plan made again with the physical brake
    /// limit (a_min = -(b_max + R), the emergency jerk limit) brakes harder than the comfort
    /// plan by more than one jerk step. In the mode every step executes the emergency plan
    /// under the emergency jerk limit; it is left after `release_steps` consecutive steps
    /// whose comfort plan keeps d_min.
    pub emergency_braking: bool,
    /// What every plan is asked to keep: weights, gap band, comfort and jerk limits, the
    /// terminal condition, emergency braking. Default [`ControllerSettings::default`] (the `sqp`
    /// preset).
    pub controller: ControllerSettings,
    /// Keep every k-th step's horizon problems in the result (0: none), the emergency
    /// re-plan's after the comfort plan's where there is one. Default 0. Used to record
    /// fixtures and benchmark inputs from real closed loops.
    pub record_problems_every: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            dt: 0.1,
            horizon: 5.0,
            window: None,
            d_init: 50.0,
            slope_prediction: true,
            leader_stops: true,
            emergency_braking: true,
            controller: ControllerSettings::default(),
            record_problems_every: 0,
        }
    }
}

impl SimConfig {
    /// Number of horizon stages N.
    pub fn stages(&self) -> usize {
        (self.horizon / self.dt).round() as usize
    }

    /// Checks the configuration: dt finite, > 0 and at most [`crate::limits::MAX_DT`], a horizon
    /// of at least 2 and at most [`crate::limits::MAX_STAGES`] stages, d_init >= d_min, a window
    /// with start before end, and the controller settings.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<()> {
        positive("dt", self.dt)?;
        if self.dt > crate::limits::MAX_DT {
            return Err(EcoError::param("dt", format!("must be at most {} s, got {}", crate::limits::MAX_DT, self.dt)));
        }
        positive("horizon", self.horizon)?;
        let what = format!("the stages of a {} s horizon at dt = {} s", self.horizon, self.dt);
        crate::limits::count("horizon", (self.horizon / self.dt).round(), crate::limits::MAX_STAGES, &what)?;
        if self.stages() < 2 {
            return Err(EcoError::param(
                "horizon",
                format!(
                    "{} s at dt = {} s is {} stage(s); at least 2 are needed",
                    self.horizon,
                    self.dt,
                    self.stages()
                ),
            ));
        }
        crate::error::non_negative("d_init", self.d_init)?;

        if let Some((ts, te)) = self.window {
            if !(ts.is_finite() && te.is_finite() && ts < te) {
                return Err(EcoError::param("window", format!("start must be before end, got {ts}..{te}")));
            }
        }
        self.controller.validate()?;
        // A start closer than d_min is a start in (or next to) a collision; a start inside
        // the band's lower side through the headway (a cut-in) stays allowed.
        if self.d_init < self.controller.band.d_min {
            return Err(EcoError::param(
                "d_init",
                format!("the initial gap {} m is below d_min = {} m", self.d_init, self.controller.band.d_min),
            ));
        }
        Ok(())
    }
}

/// The per-step record of a run: the state before each step and what was done in it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Cycle time at the start of each step (s).
    pub time: Vec<f64>,
    /// Ego position at the start of each step (m), on the leader's distance axis.
    pub s: Vec<f64>,
    /// Ego speed at the start of each step (m/s).
    pub v: Vec<f64>,
    /// Executed apparent acceleration in the step (m/s^2).
    pub a: Vec<f64>,
    /// Executed traction acceleration in the step (m/s^2), max(0, a + R).
    pub u: Vec<f64>,
    /// Executed brake deceleration in the step (m/s^2), >= 0.
    pub b: Vec<f64>,
    /// Simulated (floored) fuel rate in the step (ml/s); NaN for a battery-electric vehicle.
    pub fuel_rate: Vec<f64>,
    /// Battery power in the step (kW), negative while charging; NaN for a combustion vehicle.
    #[serde(default)]
    pub battery_power_kw: Vec<f64>,
    /// Battery state of charge at the start of each step (0..1); NaN for a combustion vehicle.
    #[serde(default)]
    pub soc: Vec<f64>,
    /// Distance to the leader SL - S (m).
    pub gap: Vec<f64>,
    /// The ACC headway term SL - (S + t_h V) (m).
    pub headway_term: Vec<f64>,
    /// Leader position at the start of each step (m).
    pub leader_s: Vec<f64>,
    /// Leader speed at the start of each step (m/s).
    pub leader_v: Vec<f64>,
    /// Grade at the ego's position (rad).
    pub grade: Vec<f64>,
    /// Elevation at the ego's position (m).
    pub elevation: Vec<f64>,
    /// Wall time of the step's planning (ms), the emergency re-plan included.
    pub solve_ms: Vec<f64>,
    /// How the plan of the step ended.
    pub status: Vec<PlanStatus>,
    /// The plan's iterations in the step (see [`Plan::iterations`]).
    pub iterations: Vec<u32>,
    /// QPs solved by the interior-point solver in the step.
    #[serde(default)]
    pub qp_solves: Vec<u32>,
    /// The executed plan's KKT residual (NaN where the planner reports none).
    pub kkt_residual: Vec<f64>,
    /// The step braked beyond the comfort limits to keep the lower side of the gap band.
    pub emergency: Vec<bool>,
    /// The planned acceleration lay beyond what the vehicle can do (traction, brake, or not
    /// finite) and was clamped to its physical limits.
    #[serde(default)]
    pub clamped: Vec<bool>,
}

impl Trajectory {
    /// An empty record with room for `steps` steps (no reallocation in the loop).
    pub fn with_capacity(steps: usize) -> Self {
        let f = || Vec::with_capacity(steps);
        Trajectory {
            time: f(),
            s: f(),
            v: f(),
            a: f(),
            u: f(),
            b: f(),
            fuel_rate: f(),
            battery_power_kw: f(),
            soc: f(),
            gap: f(),
            headway_term: f(),
            leader_s: f(),
            leader_v: f(),
            grade: f(),
            elevation: f(),
            solve_ms: f(),
            status: Vec::with_capacity(steps),
            iterations: Vec::with_capacity(steps),
            qp_solves: Vec::with_capacity(steps),
            kkt_residual: f(),
            emergency: Vec::with_capacity(steps),
            clamped: Vec::with_capacity(steps),
        }
    }
}

/// The outcome of a closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimResult {
    /// The vehicle's name.
    pub vehicle: String,
    /// The cycle's name.
    pub cycle: String,
    /// The road profile's name.
    pub road: String,
    /// The planner's name (`qp`, `sqp`, or a custom planner's).
    pub planner: String,
    /// The configuration the run used.
    pub config: SimConfig,
    /// The simulated window ts..te (s of cycle time).
    pub window: (f64, f64),
    /// The ego's metrics.
    pub ego: RunMetrics,
    /// The leader's metrics over the same window.
    pub leader: LeaderMetrics,
    /// The step-by-step record.
    pub trajectory: Trajectory,
    /// The recorded horizon problems (see `SimConfig::record_problems_every`).
    pub problems: Vec<HorizonProblem>,
}

/// What an observer of a run is told after every step; returning false stops the run.
pub type Observer<'a> = dyn FnMut(usize, usize) -> bool + 'a;

/// Runs one closed loop.
pub fn simulate(
    vehicle: &Vehicle,
    road: &Road,
    cycle: &Cycle,
    config: &SimConfig,
    planner: &mut dyn Planner,
) -> Result<SimResult> {
    simulate_observed(vehicle, road, cycle, config, planner, &mut |_, _| true)
}

/// As [`simulate`], calling `observer(step, steps)` after each step (progress, cancelling).
pub fn simulate_observed(
    vehicle: &Vehicle,
    road: &Road,
    cycle: &Cycle,
    config: &SimConfig,
    planner: &mut dyn Planner,
    observer: &mut Observer<'_>,
) -> Result<SimResult> {
    simulate_interruptible(vehicle, road, cycle, config, planner, observer, &Interrupt::never())
}

/// As [`simulate_observed`], stopping with [`EcoError::Interrupted`] soon after `interrupt`
/// requests it: between steps and inside the planner's solves.
pub fn simulate_interruptible(
    vehicle: &Vehicle,
    road: &Road,
    cycle: &Cycle,
    config: &SimConfig,
    planner: &mut dyn Planner,
    observer: &mut Observer<'_>,
    interrupt: &Interrupt,
) -> Result<SimResult> {
    vehicle.validate()?;
    config.validate()?;
    let dt = config.dt;
    let leader = LeaderTrace::from_cycle(cycle, dt)?;
    // Two steps at least: a run's travel time is (steps - 1) dt, its mean speed divides by it.
    let (ts, te, i0, steps) = leader.window(cycle, config.window, 2)?;
    let mut ctl = config.controller;
    // A learned forecast is fitted here, never on this cycle; the result records its model.
    ctl.forecast = ctl.forecast.resolved_for(&cycle.name, dt)?;
    let n = config.stages();
    if let Some(every_th) = steps.checked_div(config.record_problems_every) {
        let kept = (every_th + 1).saturating_mul(3 * n);
        if kept > crate::limits::MAX_RECORDED_VALUES {
            return Err(EcoError::param(
                "record_problems_every",
                format!(
                    "keeping every {}-th of {steps} problems of {n} stages is {kept} numbers; at most {}",
                    config.record_problems_every,
                    crate::limits::MAX_RECORDED_VALUES
                ),
            ));
        }
    }
    planner.reset();
    planner.set_interrupt(interrupt.clone());

    let model = VehicleModel::from(vehicle);
    let mut problem = HorizonProblem {
        dt,
        s0: 0.0,
        v0: 0.0,
        a_prev: 0.0,
        leader_s: vec![0.0; n],
        leader_v: vec![0.0; n],
        grade: vec![0.0; n],
        weights: ctl.weights,
        band: ctl.band,
        a_min: ctl.a_min,
        a_max: ctl.a_max,
        vehicle: model,
        jerk_max: ctl.plan_jerk_max(),
        terminal: ctl.terminal,
        terminal_cost: ctl.terminal_cost,
        tracking_fade: ctl.tracking_fade,
    };
    let mut plan = Plan::with_stages(n);
    // The emergency mode and the fallback plan (the last usable one also predicts the grade).
    let mut supervisor = Supervisor::new(ctl, config.emergency_braking, n);
    let mut traj = Trajectory::with_capacity(steps);
    let mut recorded = Vec::new();

    let mut s = leader.s[i0] - config.d_init;
    // At the leader's speed, or the ego's top speed behind a faster leader.
    let mut v = leader.v[i0].min(model.v_max);
    let mut a_prev = 0.0;
    let mut h = road.elevation(s);
    // A battery-electric vehicle's state of charge (NaN for a combustion vehicle).
    let (mut soc, capacity_kwh) = match &vehicle.electric {
        Some(e) => (e.battery.initial_soc, e.battery.capacity_kwh),
        None => (f64::NAN, f64::NAN),
    };

    for k in 0..steps {
        let j = i0 + k;
        let (sl, vl) = (leader.s[j], leader.v[j]);
        let theta = road.grade(s);

        // Problem for this step.
        problem.s0 = s;
        problem.v0 = v;
        problem.a_prev = a_prev;
        problem.a_min = ctl.a_min;
        let seen = LeaderObservation::of_trace(&leader, j);
        ctl.forecast.predict(&seen, config.leader_stops, &mut problem.leader_s, &mut problem.leader_v)?;
        if !config.slope_prediction {
            problem.grade.iter_mut().for_each(|g| *g = theta);
        } else if let Some((last_good, age)) = supervisor.last_good() {
            for i in 0..n {
                problem.grade[i] = road.grade(last_good.s[(i + age + 1).min(n - 1)]);
            }
        } else {
            for i in 0..n {
                problem.grade[i] = road.grade(problem.leader_s[i] - config.d_init);
            }
        }

        let record = config.record_problems_every > 0 && k % config.record_problems_every == 0;
        if record {
            recorded.push(problem.clone());
        }
        let command = supervisor.step(planner, &mut problem, &mut plan, theta, record.then_some(&mut recorded))?;
        // A plan cut short by the stop request is not executed.
        if interrupt.requested() {
            return Err(EcoError::Interrupted { step: k, steps });
        }
        let a = command.a;
        let (u, b) = vehicle.actuation(v, a, theta);
        let (rate, battery_kw) = step_energy(vehicle, v, u);

        traj.time.push(leader.time[j]);
        traj.s.push(s);
        traj.v.push(v);
        traj.a.push(a);
        traj.u.push(u);
        traj.b.push(b);
        traj.fuel_rate.push(rate);
        traj.battery_power_kw.push(battery_kw);
        traj.soc.push(soc);
        soc -= battery_kw * dt / 3600.0 / capacity_kwh;
        traj.gap.push(sl - s);
        traj.headway_term.push(sl - s - ctl.band.time_headway * v);
        traj.leader_s.push(sl);
        traj.leader_v.push(vl);
        traj.grade.push(theta);
        traj.elevation.push(h);
        traj.solve_ms.push(command.solve_ms);
        traj.status.push(command.status);
        traj.iterations.push(command.iterations);
        traj.qp_solves.push(command.qp_solves);
        traj.kkt_residual.push(command.kkt_residual);
        traj.emergency.push(command.emergency);
        traj.clamped.push(command.clamped);

        // Integrate; the elevation follows by the trapezoid rule on tan(theta).
        let s_next = s + v * dt + 0.5 * a * dt * dt;
        h += 0.5 * (theta.tan() + road.grade(s_next).tan()) * (s_next - s);
        s = s_next;
        v = (v + a * dt).max(0.0);
        a_prev = a;
        if !observer(k + 1, steps) {
            return Err(EcoError::Interrupted { step: k + 1, steps });
        }
    }

    let leader_metrics = LeaderMetrics::compute(vehicle, road, &leader, i0, steps);
    let mut ego = RunMetrics::compute(&traj, dt, s, &ctl, leader_metrics.travel.l_per_100km);
    ego.add_electric(vehicle, &traj, dt, &leader_metrics);
    crate::metrics::check_finite(&ego, &leader_metrics, (ts, te))?;
    Ok(SimResult {
        vehicle: vehicle.name.clone(),
        cycle: cycle.name.clone(),
        road: road.name().to_string(),
        planner: planner.name().to_string(),
        config: SimConfig { controller: ctl, ..config.clone() },
        window: (ts, te),
        ego,
        leader: leader_metrics,
        trajectory: traj,
        problems: recorded,
    })
}

/// The energy a step of executed traction `u` at speed `v` draws: the floored fuel rate
/// (ml/s) and NaN for a combustion vehicle, NaN and the battery power (kW) for an EV.
pub fn step_energy(vehicle: &Vehicle, v: f64, u: f64) -> (f64, f64) {
    match vehicle.ev_model() {
        Some(ev) => (f64::NAN, ev.battery_power(v, u) * 1e-3),
        None => (vehicle.fuel.floored_rate(v, u), f64::NAN),
    }
}
