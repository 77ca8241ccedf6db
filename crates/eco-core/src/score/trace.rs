//! The driven trace a scorer reads: time, speed, apparent acceleration and grade per step.

use serde::{Deserialize, Serialize};

use crate::cycle::{Cycle, LeaderTrace};
use crate::error::{EcoError, Result};
use crate::road::Road;
use crate::simulate::SimResult;

/// One vehicle's motion, step by step: at `time[k]` the vehicle is at speed `v[k]` on grade
/// `grade[k]` and accelerates at `a[k]` until `time[k + 1]` (the last step lasts as long as the
/// one before it). SI units: s, m/s, m/s^2, rad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Step start times (s), strictly increasing; at least 2.
    pub time: Vec<f64>,
    /// Speed at each step start (m/s), >= 0.
    pub v: Vec<f64>,
    /// Apparent acceleration over each step (m/s^2).
    pub a: Vec<f64>,
    /// Road grade at each step (rad).
    pub grade: Vec<f64>,
    /// Distance covered (m). [`Trace::new`] integrates it, v dt + a dt^2 / 2 per step.
    pub distance_m: f64,
}

impl Trace {
    /// A trace from its columns. Errors name the column and the step: lengths that differ,
    /// fewer than 2 steps, a value that is not finite, a negative speed, a time that does not
    /// increase strictly.
    pub fn new(time: Vec<f64>, v: Vec<f64>, a: Vec<f64>, grade: Vec<f64>) -> Result<Self> {
        let n = time.len();
        for (name, col) in [("trace.v", &v), ("trace.a", &a), ("trace.grade", &grade)] {
            if col.len() != n {
                return Err(EcoError::param(name, format!("has {} steps, trace.time has {n}", col.len())));
            }
        }
        if n < 2 {
            return Err(EcoError::param("trace.time", format!("a trace needs at least 2 steps, got {n}")));
        }
        for (name, col) in [("trace.time", &time), ("trace.v", &v), ("trace.a", &a), ("trace.grade", &grade)] {
            if let Some(k) = col.iter().position(|x| !x.is_finite()) {
                return Err(EcoError::param(name, format!("step {k} is {}, must be finite", col[k])));
            }
        }
        if let Some(k) = v.iter().position(|&x| x < 0.0) {
            return Err(EcoError::param("trace.v", format!("step {k} has a negative speed {}", v[k])));
        }
        if let Some(k) = (1..n).find(|&k| time[k] <= time[k - 1]) {
            return Err(EcoError::param(
                "trace.time",
                format!("must increase strictly: step {k} is at {} s after {} s", time[k], time[k - 1]),
            ));
        }
        let mut trace = Trace { time, v, a, grade, distance_m: 0.0 };
        trace.distance_m =
            trace.durations().enumerate().map(|(k, dt)| trace.v[k] * dt + 0.5 * trace.a[k] * dt * dt).sum();
        Ok(trace)
    }

    /// The same trace with the distance given instead of integrated (a leader's distance is
    /// the cumulative sum of its speeds, see [`Trace::leader`]).
    pub fn with_distance(mut self, distance_m: f64) -> Result<Self> {
        crate::error::non_negative("trace.distance_m", distance_m)?;
        self.distance_m = distance_m;
        Ok(self)
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Always false: a trace has at least 2 steps.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The duration of each step (s).
    pub fn durations(&self) -> impl Iterator<Item = f64> + '_ {
        let n = self.time.len();
        (0..n)
            .map(move |k| if k + 1 < n { self.time[k + 1] - self.time[k] } else { self.time[n - 1] - self.time[n - 2] })
    }

    /// The ego's trace of a closed-loop run, with the run's distance.
    pub fn ego(run: &SimResult) -> Result<Self> {
        let t = &run.trajectory;
        Trace::new(t.time.clone(), t.v.clone(), t.a.clone(), t.grade.clone())?.with_distance(run.ego.travel.distance_m)
    }

    /// The leader's trace over a run's window, as the simulator accounts for its fuel
    /// (`LeaderMetrics`): the grid points after the window's start, each speed with its
    /// backward-difference acceleration and the grade at its position, and the distance as
    /// the cumulative sum of speed x dt.
    pub fn leader(cycle: &Cycle, road: &Road, dt: f64, window: Option<(f64, f64)>) -> Result<Self> {
        let leader = LeaderTrace::from_cycle(cycle, dt)?;
        let (_, _, i0, steps) = leader.window(cycle, window, 1)?;
        let range = i0 + 1..=i0 + steps;
        let grade = range.clone().map(|k| road.grade(leader.s[k])).collect();
        Trace::new(
            leader.time[range.clone()].to_vec(),
            leader.v[range.clone()].to_vec(),
            leader.a[range].to_vec(),
            grade,
        )?
        .with_distance(leader.s[i0 + steps] - leader.s[i0])
    }

    /// The leader's trace of a closed-loop run (its cycle and road, the run's dt and window).
    pub fn leader_of(run: &SimResult, cycle: &Cycle, road: &Road) -> Result<Self> {
        Trace::leader(cycle, road, run.config.dt, Some(run.window))
    }
}
