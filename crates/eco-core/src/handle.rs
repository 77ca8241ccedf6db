//! A stateful planner for any host loop (SUMO, a vehicle stack, a user's own simulator): one
//! planner, the settings it runs with and its warm start, kept from step to step.
//!
//! The host owns the state and the clock. Every step it builds the horizon problem from what
//! it senses ([`PlannerHandle::problem`]) and either asks for the step's command
//! ([`PlannerHandle::command`]: the plan's first acceleration under the closed loop's
//! emergency-braking mode, fallback and execution limits, as in [`mod@crate::simulate`]) or plans
//! ([`PlannerHandle::plan`]) and decides itself what to execute. [`PlannerHandle::reset`]
//! starts a new run.
//!
//! ```
//! use eco_core::handle::{Ego, Leader, PlannerHandle};
//! use eco_core::Vehicle;
//!
//! let mut planner = PlannerHandle::with_preset("sqp", &Vehicle::truck(), 5.0, 0.1, None)?;
//! assert_eq!(planner.stages(), 50);
//! // The ego at 20 m/s, 60 m behind a leader at 20 m/s that brakes gently, on a flat road.
//! let ego = Ego { s: 0.0, v: 20.0, a_prev: 0.0 };
//! let leader = Leader::State { s: 60.0, v: 20.0, a: -0.5 };
//! let grade = vec![0.0; planner.stages()];
//! let problem = planner.problem(ego, &leader, &grade)?;
//! let plan = planner.plan(&problem)?;
//! assert!(plan.status.is_usable());
//! let a_first = plan.a[0];
//! assert!(a_first < 0.0, "slows down behind a braking leader: {a_first}");
//! // Or the supervised command, what the closed loop would execute (theta: the grade now).
//! let command = planner.command(&problem, 0.0)?;
//! assert!(!command.emergency && command.a < 0.0);
//! # Ok::<(), eco_core::EcoError>(())
//! ```

use crate::error::{finite, non_negative, positive, EcoError, Result};
use crate::forecast::predict_leader;
use crate::planner::{by_name, Plan, Planner};
use crate::problem::{HorizonProblem, VehicleModel};
use crate::settings::{default_preset, preset, ControllerSettings};
use crate::supervisor::{Command, Supervisor};
use crate::vehicle::Vehicle;

/// The leader forecasts a problem can be built with.
pub const FORECAST_NAMES: &[&str] = &["constant-acceleration"];

/// The ego's state at the start of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ego {
    /// Position along the route (m).
    pub s: f64,
    /// Speed (m/s).
    pub v: f64,
    /// The apparent acceleration executed in the previous step (m/s^2).
    pub a_prev: f64,
}

/// What the planner knows of the vehicle ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leader<'a> {
    /// Its current position (m, on the ego's route), speed (m/s) and acceleration (m/s^2);
    /// the horizon is predicted with the constant-acceleration forecast, stopping at v = 0.
    State {
        /// Position (m, on the ego's route).
        s: f64,
        /// Speed (m/s).
        v: f64,
        /// Acceleration (m/s^2).
        a: f64,
    },
    /// Its forecast per stage (positions and speeds, one per stage).
    Forecast {
        /// Positions (m), one per stage.
        s: &'a [f64],
        /// Speeds (m/s), one per stage.
        v: &'a [f64],
    },
    /// No vehicle ahead: the ego cruises at `set_speed` (m/s, at most the vehicle's v_max).
    /// The problem then has a virtual leader driving at the set speed whose headway term
    /// starts at the band's upper side d_max: an ego at the set speed keeps the band exactly,
    /// a slower one is pulled up to it by the band's upper side (speed tracking alone is too
    /// weak against the fuel term), and a faster one is 90 m from the lower side. The set
    /// speed is also the problem's speed limit.
    None {
        /// The cruise speed (m/s).
        set_speed: f64,
    },
}

/// Checks a forecast name against `FORECAST_NAMES`.
///
/// Errors: [`EcoError::UnknownName`] naming the forecasts known.
pub fn check_forecast_name(name: &str) -> Result<()> {
    if FORECAST_NAMES.contains(&name) {
        Ok(())
    } else {
        Err(EcoError::UnknownName { kind: "forecast", name: name.into(), known: FORECAST_NAMES.join(", ") })
    }
}

/// A leader forecast by name (`FORECAST_NAMES`) from the leader's current state: positions and
/// speeds of `stages` stages of `dt`.
pub fn forecast(name: &str, s: f64, v: f64, a: f64, dt: f64, stages: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    check_forecast_name(name)?;
    finite("leader.s", s)?;
    non_negative("leader.v", v)?;
    finite("leader.a", a)?;
    positive("dt", dt)?;
    let (mut ls, mut lv) = (vec![0.0; stages], vec![0.0; stages]);
    predict_leader(s, v, a, dt, true, &mut ls, &mut lv);
    Ok((ls, lv))
}

/// Builds the horizon problem of one step from the ego's state, what is known of the leader,
/// the grade per stage (rad), the vehicle and the settings. The one place a host loop's
/// problem is assembled: the band, the weights and the safety terms come from `settings`.
pub fn horizon_problem(
    settings: &ControllerSettings,
    vehicle: &VehicleModel,
    dt: f64,
    ego: Ego,
    leader: &Leader<'_>,
    grade: &[f64],
) -> Result<HorizonProblem> {
    let n = grade.len();
    let mut vehicle = *vehicle;
    let (leader_s, leader_v) = match *leader {
        Leader::State { .. } if !settings.forecast.is_causal() => {
            // A preview preset (`v2v`) plans on the leader's future, which its state does not
            // give: the host passes the leader's communicated plan.
            return Err(EcoError::param(
                "leader",
                format!(
                    "the settings' forecast is {} (the leader's future): pass the leader's forecast, not its state",
                    settings.forecast.label()
                ),
            ));
        }
        Leader::State { s, v, a } => forecast("constant-acceleration", s, v, a, dt, n)?,
        Leader::Forecast { s, v } => {
            if s.len() != n || v.len() != n {
                return Err(EcoError::param(
                    "leader",
                    format!("the forecast has {} positions and {} speeds for {n} stages", s.len(), v.len()),
                ));
            }
            (s.to_vec(), v.to_vec())
        }
        Leader::None { set_speed } => {
            positive("set_speed", set_speed)?;
            let cruise = set_speed.min(vehicle.v_max);
            vehicle.v_max = cruise;
            let band = settings.band;
            let start = ego.s + band.time_headway * ego.v + band.d_max;
            let ls = (0..n).map(|i| start + cruise * dt * i as f64).collect();
            (ls, vec![cruise; n])
        }
    };
    let problem = HorizonProblem {
        dt,
        s0: ego.s,
        v0: ego.v,
        a_prev: ego.a_prev,
        leader_s,
        leader_v,
        grade: grade.to_vec(),
        weights: settings.weights,
        band: settings.band,
        a_min: settings.a_min,
        a_max: settings.a_max,
        vehicle,
        jerk_max: settings.plan_jerk_max(),
        terminal: settings.terminal,
        terminal_cost: settings.terminal_cost,
        tracking_fade: settings.tracking_fade,
    };
    problem.validate()?;
    Ok(problem)
}

/// A planner with its settings and warm start, for a host loop that owns the clock.
pub struct PlannerHandle {
    planner: Box<dyn Planner>,
    preset: String,
    settings: ControllerSettings,
    vehicle: VehicleModel,
    dt: f64,
    stages: usize,
    plan: Plan,
    /// Whether `plan` holds this run's last usable plan.
    planned: bool,
    supervisor: Supervisor,
}

impl std::fmt::Debug for PlannerHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerHandle")
            .field("planner", &self.planner.name())
            .field("preset", &self.preset)
            .field("settings", &self.settings)
            .field("dt", &self.dt)
            .field("stages", &self.stages)
            .finish_non_exhaustive()
    }
}

impl PlannerHandle {
    /// A planner by name (`planner::PLANNER_NAMES`) for `vehicle`, a horizon of `horizon` s in
    /// stages of `dt` s, with `settings` (`preset` names where they came from, for results).
    pub fn new(
        planner: &str,
        vehicle: &Vehicle,
        horizon: f64,
        dt: f64,
        preset: &str,
        settings: ControllerSettings,
    ) -> Result<Self> {
        vehicle.validate()?;
        settings.validate()?;
        positive("dt", dt)?;
        if dt > crate::limits::MAX_DT {
            return Err(EcoError::param("dt", format!("must be at most {} s, got {dt}", crate::limits::MAX_DT)));
        }
        positive("horizon", horizon)?;
        let what = format!("the stages of a {horizon} s horizon at dt = {dt} s");
        let stages = crate::limits::count("horizon", (horizon / dt).round(), crate::limits::MAX_STAGES, &what)?;
        if stages < 2 {
            return Err(EcoError::param(
                "horizon",
                format!("{horizon} s at dt = {dt} s is {stages} stage(s); at least 2 are needed"),
            ));
        }
        Ok(PlannerHandle {
            planner: by_name(planner)?,
            preset: preset.to_string(),
            settings,
            vehicle: VehicleModel::from(vehicle),
            dt,
            stages,
            plan: Plan::with_stages(stages),
            planned: false,
            supervisor: Supervisor::new(settings, true, stages),
        })
    }

    /// As [`PlannerHandle::new`] with a named preset's settings (`settings::PRESET_NAMES`);
    /// None: the planner's default preset (`settings::default_preset`).
    pub fn with_preset(
        planner: &str,
        vehicle: &Vehicle,
        horizon: f64,
        dt: f64,
        preset_name: Option<&str>,
    ) -> Result<Self> {
        let name = preset_name.unwrap_or_else(|| default_preset(planner, false));
        Self::new(planner, vehicle, horizon, dt, name, preset(name)?)
    }

    /// The planner's name (`qp`, `sqp`).
    pub fn name(&self) -> &str {
        self.planner.name()
    }

    /// The preset the settings started from.
    pub fn preset(&self) -> &str {
        &self.preset
    }

    /// The settings the planner runs with (the preset with any overrides).
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// The vehicle model of the problems it builds.
    pub fn vehicle(&self) -> &VehicleModel {
        &self.vehicle
    }

    /// Stage length (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Stages N of the horizon.
    pub fn stages(&self) -> usize {
        self.stages
    }

    /// This step's problem with the handle's settings, vehicle and horizon (`horizon_problem`).
    pub fn problem(&self, ego: Ego, leader: &Leader<'_>, grade: &[f64]) -> Result<HorizonProblem> {
        if grade.len() != self.stages {
            return Err(EcoError::param(
                "grade",
                format!("has {} values, the horizon has {} stages", grade.len(), self.stages),
            ));
        }
        horizon_problem(&self.settings, &self.vehicle, self.dt, ego, leader, grade)
    }

    /// Where to evaluate the grade ahead of an ego at (s, v): the last plan's positions
    /// shifted one stage (the slope prediction of the closed loop), moved so that they start
    /// at `s`; before the first plan of a run, s + v t_i.
    pub fn grade_positions(&self, s: f64, v: f64) -> Vec<f64> {
        let n = self.stages;
        if self.planned {
            let shift = s - self.plan.s[1.min(n - 1)];
            (0..n).map(|i| self.plan.s[(i + 1).min(n - 1)] + shift).collect()
        } else {
            (0..n).map(|i| s + v * self.dt * i as f64).collect()
        }
    }

    /// Solves one horizon problem, warm from the previous one. An `Err` means the problem is
    /// malformed; a plan whose status is not usable must not be executed.
    pub fn plan(&mut self, problem: &HorizonProblem) -> Result<&Plan> {
        problem.validate()?;
        self.planner.plan(problem, &mut self.plan)?;
        self.planned = self.plan.status.is_usable() && self.plan.stages() >= 2;
        Ok(&self.plan)
    }

    /// Plans one horizon problem, warm from the previous one, and returns the acceleration
    /// to execute on grade `theta` (rad) under the closed loop's supervision: the emergency
    /// mode with its hysteresis, the shifted last plan where no plan is usable, and the
    /// execution limits (jerk, comfort range, physical limits, standstill, the problem's
    /// speed limit). See [`Supervisor::step`]. The plan is [`PlannerHandle::last_plan`] after.
    pub fn command(&mut self, problem: &HorizonProblem, theta: f64) -> Result<Command> {
        problem.validate()?;
        finite("theta", theta)?;
        let mut problem = problem.clone();
        let command = self.supervisor.step(self.planner.as_mut(), &mut problem, &mut self.plan, theta, None)?;
        self.planned = self.plan.status.is_usable() && self.plan.stages() >= 2;
        Ok(command)
    }

    /// The plan of the last call to [`PlannerHandle::plan`] or [`PlannerHandle::command`],
    /// usable or not (the comfort plan where an emergency re-plan was executed).
    pub fn current_plan(&self) -> &Plan {
        &self.plan
    }

    /// The last plan of this run, if one was usable.
    pub fn last_plan(&self) -> Option<&Plan> {
        self.planned.then_some(&self.plan)
    }

    /// Forgets the warm start and the last plan: a new run starts.
    pub fn reset(&mut self) {
        self.planner.reset();
        self.supervisor.reset();
        self.planned = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::by_name;

    fn ego() -> Ego {
        Ego { s: 0.0, v: 15.0, a_prev: 0.0 }
    }

    #[test]
    fn plans_as_a_fresh_planner_does_and_stays_warm() {
        let mut h = PlannerHandle::with_preset("sqp", &Vehicle::truck(), 5.0, 0.1, None).unwrap();
        let grade = vec![0.02; 50];
        let p = h.problem(ego(), &Leader::State { s: 50.0, v: 15.0, a: 0.3 }, &grade).unwrap();
        let mut fresh = by_name("sqp").unwrap();
        let mut expect = Plan::default();
        fresh.plan(&p, &mut expect).unwrap();
        let got = h.plan(&p).unwrap().clone();
        assert_eq!(got.a, expect.a);
        // The same problem again, warm: the same optimum.
        let again = h.plan(&p).unwrap();
        assert!((again.objective - expect.objective).abs() <= 1e-6 * expect.objective.abs());
        h.reset();
        assert!(h.last_plan().is_none());
    }

    #[test]
    fn the_problem_carries_the_settings_and_the_forecast() {
        let h = PlannerHandle::with_preset("qp", &Vehicle::sedan(), 3.0, 0.1, None).unwrap();
        let s = *h.settings();
        let p = h.problem(ego(), &Leader::State { s: 40.0, v: 2.0, a: -1.0 }, &[0.0; 30]).unwrap();
        assert_eq!((p.weights, p.band, p.jerk_max), (s.weights, s.band, s.plan_jerk_max()));
        // Constant deceleration stopping at zero: 2 m/s at -1 m/s^2 stops after 2 s, having
        // run dt (1.9 + 1.8 + ... + 0.1) = 1.9 m.
        assert!((p.leader_v[19] - 0.1).abs() < 1e-12);
        assert_eq!(p.leader_v[29], 0.0);
        assert!((p.leader_s[29] - 41.9).abs() < 1e-12);
    }

    #[test]
    fn a_preview_preset_takes_the_leaders_forecast_and_refuses_its_state() {
        let h = PlannerHandle::with_preset("sqp", &Vehicle::truck(), 3.0, 0.1, Some("v2v")).unwrap();
        let e = h.problem(ego(), &Leader::State { s: 40.0, v: 2.0, a: 0.0 }, &[0.0; 30]).unwrap_err();
        assert!(matches!(&e, EcoError::InvalidParameter { name, .. } if name == "leader"), "{e}");
        let (ls, lv): (Vec<f64>, Vec<f64>) = (0..30).map(|i| (40.0 + 0.2 * i as f64, 2.0)).unzip();
        let p = h.problem(ego(), &Leader::Forecast { s: &ls, v: &lv }, &[0.0; 30]).unwrap();
        assert_eq!((p.leader_s, p.weights), (ls, crate::settings::V2V_WEIGHTS));
    }

    #[test]
    fn without_a_leader_the_virtual_one_cruises_at_the_upper_side() {
        let h = PlannerHandle::with_preset("sqp", &Vehicle::truck(), 5.0, 0.1, None).unwrap();
        let b = h.settings().band;
        let p = h.problem(ego(), &Leader::None { set_speed: 20.0 }, &[0.0; 50]).unwrap();
        assert!((p.gap_term(0, 0.0, 15.0) - b.d_max).abs() < 1e-12);
        assert!(p.leader_v.iter().all(|&v| v == 20.0));
        assert_eq!(p.vehicle.v_max, 20.0);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let t = Vehicle::truck();
        assert!(matches!(PlannerHandle::with_preset("mpc", &t, 5.0, 0.1, None), Err(EcoError::UnknownName { .. })));
        assert!(matches!(
            PlannerHandle::with_preset("sqp", &t, 0.1, 0.1, None),
            Err(EcoError::InvalidParameter { .. })
        ));
        let h = PlannerHandle::with_preset("sqp", &t, 5.0, 0.1, None).unwrap();
        assert!(h.problem(ego(), &Leader::State { s: 50.0, v: 1.0, a: 0.0 }, &[0.0; 10]).is_err());
        assert!(h.problem(ego(), &Leader::State { s: f64::NAN, v: 1.0, a: 0.0 }, &[0.0; 50]).is_err());
        assert!(matches!(forecast("oracle", 0.0, 1.0, 0.0, 0.1, 5), Err(EcoError::UnknownName { .. })));
    }
}
