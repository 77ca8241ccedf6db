//! Per-run metrics of the ego and of the leader.

use serde::{Deserialize, Serialize};

use crate::cycle::LeaderTrace;
use crate::ev::EvModel;
use crate::planner::PlanStatus;
use crate::road::Road;
use crate::settings::ControllerSettings;
use crate::simulate::Trajectory;
use crate::vehicle::Vehicle;

/// Solve-time statistics (ms).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveStats {
    /// Mean (ms).
    pub mean: f64,
    /// Median (ms).
    pub p50: f64,
    /// 95th percentile (ms).
    pub p95: f64,
    /// 99th percentile (ms).
    pub p99: f64,
    /// Largest sample (ms).
    pub max: f64,
}

impl SolveStats {
    /// The statistics of `samples` (ms), percentiles interpolated linearly as numpy's default;
    /// all zero for no sample.
    pub fn from_samples(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return SolveStats::default();
        }
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        SolveStats {
            mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
            p50: percentile(&sorted, 50.0),
            p95: percentile(&sorted, 95.0),
            p99: percentile(&sorted, 99.0),
            max: sorted[sorted.len() - 1],
        }
    }
}

/// Linear-interpolated percentile of sorted data (numpy's default).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q / 100.0 * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// What the ego and the leader alike travelled and burnt over a run's steps of dt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TravelMetrics {
    /// (steps - 1) dt (s): the record holds the state before each step (the paper's convention).
    pub travel_time_s: f64,
    /// Distance driven (m).
    pub distance_m: f64,
    /// Fuel used (ml): the floored rate max(F, idle) times dt, summed over the steps; NaN for a
    /// battery-electric vehicle.
    pub fuel_ml: f64,
    /// Mean fuel rate (ml/s): fuel over steps · dt.
    pub fuel_rate_ml_s: f64,
    /// Consumption (L/100km): 100 · fuel (ml) / distance (m). NaN or infinite if the vehicle did
    /// not move.
    pub l_per_100km: f64,
    /// Mean speed (m/s): distance over steps · dt.
    pub mean_speed_m_s: f64,
}

impl TravelMetrics {
    /// The figures of `steps` steps of `dt` (s) that covered `distance` (m) on `fuel` (ml).
    pub fn new(steps: usize, dt: f64, distance: f64, fuel: f64) -> Self {
        let duration = steps as f64 * dt;
        TravelMetrics {
            travel_time_s: steps.saturating_sub(1) as f64 * dt,
            distance_m: distance,
            fuel_ml: fuel,
            fuel_rate_ml_s: fuel / duration,
            l_per_100km: 100.0 * fuel / distance,
            mean_speed_m_s: distance / duration,
        }
    }

    /// A battery-electric vehicle burns no fuel: its fuel figures become NaN (null in JSON).
    fn without_fuel(&mut self) {
        self.fuel_ml = f64::NAN;
        self.fuel_rate_ml_s = f64::NAN;
        self.l_per_100km = f64::NAN;
    }
}

/// The ego's metrics over a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Time, distance, fuel, consumption and mean speed (flat keys in JSON).
    #[serde(flatten)]
    pub travel: TravelMetrics,
    /// L/100km saved against the leader (%).
    pub improvement_pct: f64,
    /// Smallest distance to the leader SL - S (m).
    pub min_gap_m: f64,
    /// Steps whose headway term lies outside the band by more than 1e-6 m.
    pub acc_violations: usize,
    /// Of those, below d_min.
    pub acc_violations_below: usize,
    /// Worst violation of the band (m).
    pub max_acc_violation_m: f64,
    /// Largest executed jerk |a_k - a_{k-1}| / dt (m/s³), emergency steps included.
    pub max_jerk_m_s3: f64,
    /// Root mean square of the executed apparent acceleration (m/s²).
    pub rms_accel_m_s2: f64,
    /// Plans that failed (the fallback was executed).
    pub planner_failures: usize,
    /// Plans that could not meet the band and minimised the violation.
    pub softened_plans: usize,
    /// Plans that ended short of the solver's tolerance (status `max_iterations`): at the
    /// iteration limit, or stalled (`SqpSettings::stall_iterations`).
    pub iteration_limit_plans: usize,
    /// Steps braked beyond the comfort limits.
    pub emergency_steps: usize,
    /// Runs of consecutive emergency steps (each entry into the mode).
    #[serde(default)]
    pub emergency_episodes: usize,
    /// Hardest executed deceleration (m/s^2, >= 0).
    #[serde(default)]
    pub max_decel_m_s2: f64,
    /// Smallest time to collision, gap / (v - v_leader) over the steps that close in (s);
    /// infinite (null in JSON) when the ego never closes in.
    #[serde(default)]
    pub min_ttc_s: f64,
    /// Executed steps outside emergency braking whose jerk exceeds the comfort limit.
    #[serde(default)]
    pub comfort_jerk_violations: usize,
    /// Contacts with the leader: runs of consecutive steps with gap SL - S <= 0.
    #[serde(default)]
    pub collisions: usize,
    /// Steps whose planned acceleration lay beyond the vehicle's physical limits (or was not
    /// finite) and was clamped to them.
    #[serde(default)]
    pub clamped_actions: usize,
    /// Planner solve time per step (ms).
    pub solve_ms: SolveStats,
    /// Planner iterations per step, mean (see [`Plan::iterations`](crate::planner::Plan::iterations)).
    pub iterations_mean: f64,
    /// Interior-point QPs per step (SQP: the rest of its iterations are Newton steps).
    #[serde(default)]
    pub qp_solves_mean: f64,
    /// Largest KKT residual of a usable plan (NaN if the planner reports none).
    pub kkt_residual_max: f64,
    /// A battery-electric vehicle's energy figures (the keys `kwh`, ..., null for a
    /// combustion vehicle, whose `fuel_ml`, `fuel_rate_ml_s` and `l_per_100km` are in turn
    /// NaN (null) for a battery-electric one); `improvement_pct` compares kWh/100km for an EV.
    #[serde(flatten)]
    pub electric: ElectricMetrics,
}

/// A run's battery-electric energy figures as its metrics carry them (ego's and leader's
/// alike): each None (null) for a combustion vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ElectricMetrics {
    /// Battery energy used (kWh), net of what regen returned.
    #[serde(default)]
    pub kwh: Option<f64>,
    /// Battery energy per distance (kWh/100km).
    #[serde(default)]
    pub kwh_per_100km: Option<f64>,
    /// Energy regen returned (kWh): the electric power the motor gave back (battery power net
    /// of the auxiliaries) on the steps it regenerated.
    #[serde(default)]
    pub regen_kwh: Option<f64>,
    /// Energy the friction brakes turned into heat (kWh): M b v over the steps.
    #[serde(default)]
    pub friction_brake_kwh: Option<f64>,
    /// State of charge at the end of the run (0..1).
    #[serde(default)]
    pub soc_end: Option<f64>,
}

impl From<ElectricFigures> for ElectricMetrics {
    fn from(e: ElectricFigures) -> Self {
        ElectricMetrics {
            kwh: Some(e.kwh),
            kwh_per_100km: Some(e.kwh_per_100km),
            regen_kwh: Some(e.regen_kwh),
            friction_brake_kwh: Some(e.friction_brake_kwh),
            soc_end: Some(e.soc_end),
        }
    }
}

/// A battery-electric vehicle's energy figures over a run (the `kwh`, ... keys).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElectricFigures {
    /// Net battery energy (kWh).
    pub kwh: f64,
    /// Net battery energy per distance (kWh/100km).
    pub kwh_per_100km: f64,
    /// Energy regen returned (kWh).
    pub regen_kwh: f64,
    /// Energy lost in the friction brakes (kWh).
    pub friction_brake_kwh: f64,
    /// State of charge at the end.
    pub soc_end: f64,
}

impl ElectricFigures {
    /// From the steps' speed v (m/s), motor force u and friction brake b (m/s^2) of `dt`
    /// over `distance` (m).
    pub fn compute(ev: &EvModel, v: &[f64], u: &[f64], b: &[f64], dt: f64, distance: f64) -> Self {
        let (mut joules, mut regen, mut friction) = (0.0, 0.0, 0.0);
        for k in 0..v.len() {
            let p = ev.battery_power(v[k], u[k]);
            joules += p * dt;
            if u[k] < 0.0 {
                regen += (ev.drive.aux_power_w - p).max(0.0) * dt;
            }
            friction += ev.mass * b[k] * v[k] * dt;
        }
        let kwh = joules / 3.6e6;
        ElectricFigures {
            kwh,
            kwh_per_100km: 1e5 * kwh / distance,
            regen_kwh: regen / 3.6e6,
            friction_brake_kwh: friction / 3.6e6,
            soc_end: ev.drive.battery.initial_soc - kwh / ev.drive.battery.capacity_kwh,
        }
    }
}

impl RunMetrics {
    /// For a battery-electric vehicle: the energy figures from the trajectory, no fuel
    /// (NaN), and the improvement against the leader in kWh/100km. Nothing for a combustion
    /// vehicle.
    pub fn add_electric(&mut self, vehicle: &Vehicle, t: &Trajectory, dt: f64, leader: &LeaderMetrics) {
        let Some(ev) = vehicle.ev_model() else { return };
        let e = ElectricFigures::compute(&ev, &t.v, &t.u, &t.b, dt, self.travel.distance_m);
        self.travel.without_fuel();
        let lead = leader.electric.kwh_per_100km.unwrap_or(f64::NAN);
        self.improvement_pct = 100.0 * (lead - e.kwh_per_100km) / lead;
        self.electric = e.into();
    }
}

impl RunMetrics {
    /// From the trajectory of steps of `dt`, the position after the last step, the settings
    /// it ran with and the leader's consumption.
    pub fn compute(t: &Trajectory, dt: f64, s_end: f64, ctl: &ControllerSettings, leader_l_per_100km: f64) -> Self {
        let band = &ctl.band;
        let steps = t.time.len();
        let travel = TravelMetrics::new(steps, dt, s_end - t.s[0], t.fuel_rate.iter().sum::<f64>() * dt);
        let l100 = travel.l_per_100km;
        let tol = 1e-6;
        let (mut viol, mut below_count, mut worst) = (0, 0, 0.0f64);
        for &term in &t.headway_term {
            let below = band.below(term);
            let above = band.above(term);
            if below > tol || above > tol {
                viol += 1;
            }
            if below > tol {
                below_count += 1;
            }
            worst = worst.max(below).max(above);
        }
        let mut max_jerk = 0.0f64;
        let mut comfort_jerk_violations = 0;
        for k in 1..steps {
            let jerk = ((t.a[k] - t.a[k - 1]) / dt).abs();
            max_jerk = max_jerk.max(jerk);
            if !t.emergency[k] && jerk > ctl.jerk_max * (1.0 + 1e-9) + 1e-9 {
                comfort_jerk_violations += 1;
            }
        }
        let runs = |flags: &mut dyn Iterator<Item = bool>| {
            let (mut count, mut before) = (0, false);
            for f in flags {
                count += usize::from(f && !before);
                before = f;
            }
            count
        };
        let min_ttc = (0..steps)
            .filter(|&k| t.v[k] > t.leader_v[k])
            .map(|k| t.gap[k].max(0.0) / (t.v[k] - t.leader_v[k]))
            .fold(f64::INFINITY, f64::min);
        let rms = (t.a.iter().map(|a| a * a).sum::<f64>() / steps.max(1) as f64).sqrt();
        let count = |st: PlanStatus| t.status.iter().filter(|&&x| x == st).count();
        let kkt = t
            .kkt_residual
            .iter()
            .zip(&t.status)
            .filter(|(k, st)| st.is_usable() && k.is_finite())
            .map(|(k, _)| *k)
            .fold(f64::NAN, f64::max);
        RunMetrics {
            travel,
            improvement_pct: 100.0 * (leader_l_per_100km - l100) / leader_l_per_100km,
            min_gap_m: t.gap.iter().copied().fold(f64::INFINITY, f64::min),
            acc_violations: viol,
            acc_violations_below: below_count,
            max_acc_violation_m: worst,
            max_jerk_m_s3: max_jerk,
            rms_accel_m_s2: rms,
            planner_failures: count(PlanStatus::Failed),
            softened_plans: count(PlanStatus::InfeasibleSoftened),
            iteration_limit_plans: count(PlanStatus::MaxIterations),
            emergency_steps: t.emergency.iter().filter(|&&e| e).count(),
            emergency_episodes: runs(&mut t.emergency.iter().copied()),
            max_decel_m_s2: t.a.iter().fold(0.0f64, |m, &a| m.max(-a)),
            min_ttc_s: min_ttc,
            comfort_jerk_violations,
            collisions: runs(&mut t.gap.iter().map(|&g| g <= 0.0)),
            clamped_actions: t.clamped.iter().filter(|&&c| c).count(),
            solve_ms: SolveStats::from_samples(&t.solve_ms),
            iterations_mean: t.iterations.iter().map(|&i| i as f64).sum::<f64>() / steps.max(1) as f64,
            qp_solves_mean: t.qp_solves.iter().map(|&i| i as f64).sum::<f64>() / steps.max(1) as f64,
            kkt_residual_max: kkt,
            electric: ElectricMetrics::default(),
        }
    }
}

/// The leader's metrics over the same window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderMetrics {
    /// As the ego's: the distance the leader gained over the window, the fuel it used from its
    /// cycle acceleration and the ego's vehicle model (flat keys in JSON).
    #[serde(flatten)]
    pub travel: TravelMetrics,
    /// As the ego's (null for a combustion vehicle, whose fuel figures are then the ones).
    #[serde(flatten)]
    pub electric: ElectricMetrics,
}

impl LeaderMetrics {
    /// The leader from grid index `i0` over `steps` steps. Distance is the cumulative-sum
    /// distance gained; fuel pairs each grid speed with its backward-difference acceleration
    /// over the grid points i0+1..=i0+steps (data/README.md: the authors' conventions).
    pub fn compute(vehicle: &Vehicle, road: &Road, leader: &LeaderTrace, i0: usize, steps: usize) -> Self {
        let dt = leader.dt;
        let distance = leader.s[i0 + steps] - leader.s[i0];
        let fuel: f64 = (i0 + 1..=i0 + steps)
            .map(|k| {
                let theta = road.grade(leader.s[k]);
                let (u, _) = vehicle.actuation(leader.v[k], leader.a[k], theta);
                vehicle.fuel.floored_rate(leader.v[k], u) * dt
            })
            .sum();
        let mut m = LeaderMetrics {
            travel: TravelMetrics::new(steps, dt, distance, fuel),
            electric: ElectricMetrics::default(),
        };
        if let Some(ev) = vehicle.ev_model() {
            let (mut v, mut u, mut b) =
                (Vec::with_capacity(steps), Vec::with_capacity(steps), Vec::with_capacity(steps));
            for k in i0 + 1..=i0 + steps {
                let (uk, bk) = vehicle.actuation(leader.v[k], leader.a[k], road.grade(leader.s[k]));
                v.push(leader.v[k]);
                u.push(uk);
                b.push(bk);
            }
            let e = ElectricFigures::compute(&ev, &v, &u, &b, dt, distance);
            m.travel.without_fuel();
            m.electric = e.into();
        }
        m
    }
}

/// Refuses a run whose figures are not all finite numbers (they would turn to null in a
/// summary). The one exception is a leader that does not move in the window: L/100km is then
/// undefined for it (and the improvement against it, and the ego's own if it stays put too);
/// those figures are NaN or infinite, and the summary says `no_distance`.
pub(crate) fn check_finite(ego: &RunMetrics, leader: &LeaderMetrics, window: (f64, f64)) -> crate::Result<()> {
    // A battery-electric vehicle's fuel figures are NaN (null) by design; its kWh are checked.
    let ice = ego.electric.kwh.is_none();
    let moves = |t: &TravelMetrics| t.distance_m > 0.0;
    // The figures the leader and the ego share, in this order for each.
    let travel = |side: &str, t: &TravelMetrics, e: &ElectricMetrics| {
        [
            ("travel_time_s", t.travel_time_s, true),
            ("distance_m", t.distance_m, true),
            ("fuel_ml", t.fuel_ml, ice),
            ("l_per_100km", t.l_per_100km, ice && moves(t)),
            ("kwh", e.kwh.unwrap_or(0.0), true),
            ("kwh_per_100km", e.kwh_per_100km.unwrap_or(0.0), !ice && moves(t)),
            ("mean_speed_m_s", t.mean_speed_m_s, true),
        ]
        .map(|(name, x, defined)| (format!("{side}{name}"), x, defined))
    };
    let both_move = moves(&leader.travel) && moves(&ego.travel);
    let mut figures = travel("leader ", &leader.travel, &leader.electric)
        .into_iter()
        .chain(travel("", &ego.travel, &ego.electric))
        .chain([
            ("improvement_pct".to_string(), ego.improvement_pct, both_move),
            ("min_gap_m".into(), ego.min_gap_m, true),
        ]);
    match figures.find(|(_, x, defined)| *defined && !x.is_finite()) {
        None => Ok(()),
        Some((name, x, _)) => Err(crate::EcoError::param(
            "window",
            format!(
                "the run's {name} over {}..{} s is {x}: the inputs are outside what the model can compute",
                window.0, window.1
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A leader's figures over 100 m, no electric figures.
    fn leader_of_a_combustion_vehicle() -> LeaderMetrics {
        LeaderMetrics { travel: TravelMetrics::new(100, 0.1, 100.0, 10.0), electric: ElectricMetrics::default() }
    }

    #[test]
    fn the_electric_figures_are_flat_keys_null_for_a_combustion_vehicle() {
        let mut leader = leader_of_a_combustion_vehicle();
        let json = serde_json::to_value(&leader).unwrap();
        assert!(json.get("travel").is_none() && json["fuel_ml"] == 10.0 && json["mean_speed_m_s"] == 10.0, "{json}");
        for k in ["kwh", "kwh_per_100km", "regen_kwh", "friction_brake_kwh", "soc_end"] {
            assert!(json[k].is_null() && json.get(k).is_some(), "{k}: {json}");
        }
        leader.electric =
            ElectricFigures { kwh: 0.5, kwh_per_100km: 20.0, regen_kwh: 0.1, friction_brake_kwh: 0.01, soc_end: 0.8 }
                .into();
        let json = serde_json::to_value(&leader).unwrap();
        assert_eq!(json["kwh_per_100km"], 20.0);
        assert_eq!(serde_json::from_value::<LeaderMetrics>(json).unwrap(), leader);
    }

    #[test]
    fn non_finite_figures_are_an_error_unless_the_leader_stands_still() {
        let leader = leader_of_a_combustion_vehicle();
        let t = Trajectory {
            time: vec![0.0, 0.1],
            s: vec![0.0, 1.0],
            a: vec![0.0, 0.0],
            fuel_rate: vec![1.0, 1.0],
            gap: vec![50.0, 50.0],
            headway_term: vec![40.0, 40.0],
            v: vec![10.0, 10.0],
            leader_v: vec![10.0, 10.0],
            solve_ms: vec![1.0, 1.0],
            status: vec![PlanStatus::Converged; 2],
            iterations: vec![1, 1],
            qp_solves: vec![1, 1],
            kkt_residual: vec![0.0, 0.0],
            emergency: vec![false, false],
            clamped: vec![false, false],
            ..Default::default()
        };
        let ctl = ControllerSettings::default();
        let ego = RunMetrics::compute(&t, 0.1, 2.0, &ctl, leader.travel.l_per_100km);
        assert!(check_finite(&ego, &leader, (0.0, 0.2)).is_ok());
        let mut broken = ego.clone();
        broken.travel.fuel_ml = f64::INFINITY;
        let e = check_finite(&broken, &leader, (0.0, 0.2)).unwrap_err().to_string();
        assert!(e.contains("`window`") && e.contains("fuel_ml over") && e.contains("is inf"), "{e}");
        let parked = LeaderMetrics {
            travel: TravelMetrics { distance_m: 0.0, l_per_100km: f64::INFINITY, ..leader.travel },
            ..leader
        };
        let ego = RunMetrics::compute(&t, 0.1, 2.0, &ctl, parked.travel.l_per_100km);
        assert!(check_finite(&ego, &parked, (0.0, 0.2)).is_ok());
    }
}
