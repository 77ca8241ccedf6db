//! The leader's forecast over the horizon: the one place where the leader's predicted
//! positions and speeds are computed.
//!
//! A forecast is a setting ([`Forecast`], in the controller settings). Every forecast but
//! `preview` is causal: it reads the leader's current and past samples only. `preview`
//! copies the recorded leader's future, as vehicle-to-vehicle communication of the leader's
//! plan would give it; it is non-causal and labelled so wherever it appears.
//!
//! Every forecast predicts in the discretisation of the leader's trace (`LeaderTrace`:
//! s_{i+1} = s_i + v_{i+1} dt), so that a leader that does what the forecast says is
//! predicted exactly.

use std::str::FromStr;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::cycle::{Cycle, LeaderTrace, STANDARD_CYCLES};
use crate::error::{EcoError, Result};

/// The forecast names, for messages and help texts.
pub const FORECAST_NAMES: &[&str] =
    &["constant-speed", "constant-acceleration", "decaying-acceleration", "preview", "learned"];

/// The decaying forecast's time constant unless one is given (s).
pub const DEFAULT_TIME_CONSTANT: f64 = 2.0;

/// The bundled cycles a forecast (and any other tuned choice) may be fitted on. The others
/// (`HELD_OUT_CYCLES`) are never used for fitting or tuning.
pub const TUNING_CYCLES: &[&str] = &["HWFET", "MANHATTAN", "NYCC", "INDIA_URBAN"];

/// The bundled cycles kept out of every fit and every tuned choice.
pub const HELD_OUT_CYCLES: &[&str] = &["INDIA_HWY", "NYCTRUCK"];

/// How the leader is predicted over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Forecast {
    /// The leader keeps its current speed.
    ConstantSpeed,
    /// The leader keeps its current acceleration (the paper's forecast); a braking leader
    /// stops at v = 0 unless the closed loop's `leader_stops` is off.
    #[default]
    ConstantAcceleration,
    /// The leader's acceleration decays to zero as exp(-t / time_constant).
    DecayingAcceleration {
        /// Time constant (s), > 0.
        time_constant: f64,
    },
    /// Perfect preview: the recorded leader's future (non-causal).
    Preview,
    /// A linear model of the leader's next-second acceleration from its current
    /// acceleration, its last second's mean acceleration and its speed ([`LearnedForecast`]).
    /// None: fitted by the closed loop on the tuning cycles other than the one it runs on.
    Learned {
        /// The fitted model; None until the closed loop fits it.
        #[serde(default)]
        model: Option<LearnedForecast>,
    },
}

impl Forecast {
    /// The forecast's name (kebab-case), with the time constant of a decaying one.
    pub fn label(&self) -> String {
        match self {
            Forecast::ConstantSpeed => "constant-speed".into(),
            Forecast::ConstantAcceleration => "constant-acceleration".into(),
            Forecast::DecayingAcceleration { time_constant } => format!("decaying-acceleration:{time_constant}"),
            Forecast::Preview => "preview".into(),
            Forecast::Learned { .. } => "learned".into(),
        }
    }

    /// Whether the forecast reads the leader's future (only `preview` does).
    pub fn is_causal(&self) -> bool {
        !matches!(self, Forecast::Preview)
    }

    /// Checks the forecast's parameters: a decaying forecast's time constant > 0 s, a learned
    /// model's coefficients finite.
    pub fn validate(&self) -> Result<()> {
        match self {
            Forecast::DecayingAcceleration { time_constant }
                if !(time_constant.is_finite() && *time_constant > 0.0) =>
            {
                Err(EcoError::param(
                    "forecast",
                    format!("decaying-acceleration needs a time constant > 0 s, got {time_constant}"),
                ))
            }
            Forecast::Learned { model: Some(m) } if !m.coefficients.iter().all(|c| c.is_finite()) => {
                Err(EcoError::param("forecast", "the learned forecast's coefficients must be finite"))
            }
            _ => Ok(()),
        }
    }

    /// The forecast ready to run on cycle `cycle`: a learned forecast without a model is
    /// fitted on the tuning cycles other than `cycle` (leave-one-cycle-out) at step `dt`.
    pub fn resolved_for(&self, cycle: &str, dt: f64) -> Result<Forecast> {
        match self {
            Forecast::Learned { model: None } => {
                Ok(Forecast::Learned { model: Some(LearnedForecast::fit_excluding(cycle, dt)?) })
            }
            f => Ok(*f),
        }
    }

    /// Predicts the leader over `out_s.len()` stages from `obs` (stage 0 is the current
    /// sample). With `stop_at_zero` a braking leader stops at v = 0 instead of reversing.
    ///
    /// Errors: `preview` without the leader's future, or an unfitted learned forecast.
    pub fn predict(
        &self,
        obs: &LeaderObservation<'_>,
        stop_at_zero: bool,
        out_s: &mut [f64],
        out_v: &mut [f64],
    ) -> Result<()> {
        let (s, v, a) = obs.current();
        let dt = obs.dt;
        match self {
            Forecast::ConstantSpeed => predict_with(s, dt, out_s, out_v, |_| v),
            Forecast::ConstantAcceleration => {
                predict_with(s, dt, out_s, out_v, |i| stop(v + a * dt * i as f64, stop_at_zero))
            }
            Forecast::DecayingAcceleration { time_constant: tc } => predict_with(s, dt, out_s, out_v, |i| {
                stop(v + a * tc * (1.0 - (-(i as f64) * dt / tc).exp()), stop_at_zero)
            }),
            Forecast::Preview => {
                let future = obs.v.len() - obs.now;
                if future < 2 {
                    return Err(EcoError::param("forecast", "preview needs the recorded leader's future"));
                }
                for i in 0..out_s.len() {
                    let j = obs.now + i;
                    if j < obs.v.len() {
                        out_s[i] = obs.s[j];
                        out_v[i] = obs.v[j];
                    } else {
                        // Beyond the record the leader keeps its last speed.
                        out_v[i] = out_v[i - 1];
                        out_s[i] = out_s[i - 1] + out_v[i] * dt;
                    }
                }
            }
            Forecast::Learned { model: None } => {
                return Err(EcoError::param("forecast", "the learned forecast has not been fitted"));
            }
            Forecast::Learned { model: Some(m) } => {
                let lag = m.lag(dt);
                // The mean acceleration over the last second, from the past samples (the
                // first sample where the record is shorter).
                let back = obs.now.saturating_sub(lag);
                let mean_past = if obs.now > back { (v - obs.v[back]) / ((obs.now - back) as f64 * dt) } else { a };
                let speeds = m.speed_knots(v, a, mean_past, out_s.len().div_ceil(lag) + 1, stop_at_zero);
                predict_with(s, dt, out_s, out_v, |i| {
                    let (k, r) = (i / lag, (i % lag) as f64 / lag as f64);
                    speeds[k] + r * (speeds[k + 1] - speeds[k])
                });
            }
        }
        Ok(())
    }
}

fn stop(v: f64, stop_at_zero: bool) -> f64 {
    if stop_at_zero {
        v.max(0.0)
    } else {
        v
    }
}

/// Fills the stages from speed(i), positions in the trace's discretisation.
fn predict_with(s: f64, dt: f64, out_s: &mut [f64], out_v: &mut [f64], speed: impl Fn(usize) -> f64) {
    let mut si = s;
    for (i, (os, ov)) in out_s.iter_mut().zip(out_v.iter_mut()).enumerate() {
        let vi = speed(i);
        if i > 0 {
            si += vi * dt;
        }
        *os = si;
        *ov = vi;
    }
}

impl FromStr for Forecast {
    type Err = EcoError;

    /// `constant-speed`, `constant-acceleration`, `decaying-acceleration[:T]` (T in s,
    /// default [`DEFAULT_TIME_CONSTANT`]), `preview` or `learned`.
    fn from_str(text: &str) -> Result<Self> {
        let f = match crate::error::name_and_number("forecast", text)? {
            ("constant-speed", None) => Forecast::ConstantSpeed,
            ("constant-acceleration", None) => Forecast::ConstantAcceleration,
            ("decaying-acceleration", t) => {
                Forecast::DecayingAcceleration { time_constant: t.unwrap_or(DEFAULT_TIME_CONSTANT) }
            }
            ("preview", None) => Forecast::Preview,
            ("learned", None) => Forecast::Learned { model: None },
            _ => {
                return Err(EcoError::UnknownName {
                    kind: "forecast",
                    name: text.into(),
                    known: "constant-speed, constant-acceleration, decaying-acceleration[:T], preview, learned".into(),
                })
            }
        };
        f.validate()?;
        Ok(f)
    }
}

/// What a forecast may read of the leader: its samples on a grid of step `dt`, `now` the
/// current one. Causal forecasts read `..=now` only; `preview` reads `now..` too.
#[derive(Debug, Clone, Copy)]
pub struct LeaderObservation<'a> {
    /// The samples' step (s).
    pub dt: f64,
    /// Position per sample (m).
    pub s: &'a [f64],
    /// Speed per sample (m/s).
    pub v: &'a [f64],
    /// Acceleration, the backward difference of v (m/s^2).
    pub a: &'a [f64],
    /// The current sample's index.
    pub now: usize,
}

impl<'a> LeaderObservation<'a> {
    /// The trace seen at sample `now`.
    pub fn of_trace(trace: &'a LeaderTrace, now: usize) -> Self {
        LeaderObservation { dt: trace.dt, s: &trace.s, v: &trace.v, a: &trace.a, now }
    }

    fn current(&self) -> (f64, f64, f64) {
        (self.s[self.now], self.v[self.now], self.a[self.now])
    }
}

/// The learned forecast: the leader's mean acceleration over the next second,
///
///   a_next = c0 a_now + c1 a_last + c2 v + c3,
///
/// with a_now the current acceleration, a_last the mean acceleration over the last second
/// and v the speed. It is iterated second by second over the horizon (a_now and a_last then
/// being the previous predicted seconds'), the speed linear in between. The coefficients are
/// fitted by least squares on the samples of training cycles' leader traces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnedForecast {
    /// c0 .. c3 of the model (1, 1, 1/s, m/s^2).
    pub coefficients: [f64; 4],
}

/// The learned model's prediction step (s).
const LEARNED_STEP: f64 = 1.0;

impl LearnedForecast {
    fn lag(&self, dt: f64) -> usize {
        ((LEARNED_STEP / dt).round() as usize).max(1)
    }

    fn next_acceleration(&self, a_now: f64, a_last: f64, v: f64) -> f64 {
        let c = self.coefficients;
        c[0] * a_now + c[1] * a_last + c[2] * v + c[3]
    }

    /// The predicted speeds at 0, 1, 2, ... seconds ahead.
    fn speed_knots(&self, v: f64, a_now: f64, a_last: f64, count: usize, stop_at_zero: bool) -> Vec<f64> {
        let mut out = Vec::with_capacity(count);
        let (mut v, mut a_now, mut a_last) = (v, a_now, a_last);
        out.push(v);
        while out.len() < count {
            let a = self.next_acceleration(a_now, a_last, v);
            let next = stop(v + a * LEARNED_STEP, stop_at_zero);
            let a = (next - v) / LEARNED_STEP;
            (a_last, a_now, v) = (a, a, next);
            out.push(v);
        }
        out
    }

    /// Fits the model by least squares on the leader traces of `cycles` at step `dt`: one
    /// row per sample with a second of past and a second of future.
    pub fn fit(cycles: &[Cycle], dt: f64) -> Result<Self> {
        let lag = ((LEARNED_STEP / dt).round() as usize).max(1);
        let mut rows: Vec<[f64; 5]> = Vec::new();
        for c in cycles {
            let t = LeaderTrace::from_cycle(c, dt)?;
            for k in lag..t.len().saturating_sub(lag) {
                let a_last = (t.v[k] - t.v[k - lag]) / (lag as f64 * dt);
                let a_next = (t.v[k + lag] - t.v[k]) / (lag as f64 * dt);
                rows.push([t.a[k], a_last, t.v[k], 1.0, a_next]);
            }
        }
        if rows.len() < 4 {
            return Err(EcoError::param("forecast", "the learned forecast needs training cycles longer than 2 s"));
        }
        let x = DMatrix::from_fn(rows.len(), 4, |i, j| rows[i][j]);
        let y = DVector::from_iterator(rows.len(), rows.iter().map(|r| r[4]));
        let c = x
            .svd(true, true)
            .solve(&y, 1e-12)
            .map_err(|e| EcoError::param("forecast", format!("the learned forecast's fit failed: {e}")))?;
        Ok(LearnedForecast { coefficients: [c[0], c[1], c[2], c[3]] })
    }

    /// Fits on the tuning cycles ([`TUNING_CYCLES`]) other than `test_cycle`: never on the
    /// cycle the forecast is tested on, never on a held-out one.
    pub fn fit_excluding(test_cycle: &str, dt: f64) -> Result<Self> {
        let cycles = training_cycles(test_cycle)?;
        Self::fit(&cycles, dt)
    }
}

/// The tuning cycles other than `test_cycle`.
pub fn training_cycles(test_cycle: &str) -> Result<Vec<Cycle>> {
    debug_assert!(TUNING_CYCLES.iter().all(|c| STANDARD_CYCLES.iter().any(|(n, _, _)| n == c)));
    TUNING_CYCLES.iter().filter(|&&c| c != test_cycle).map(|c| Cycle::standard(c)).collect()
}

/// Predicts the leader over `out_s.len()` stages from its current (s, v, a) at constant
/// acceleration (the `constant-acceleration` forecast from a single sample).
pub fn predict_leader(s: f64, v: f64, a: f64, dt: f64, stop_at_zero: bool, out_s: &mut [f64], out_v: &mut [f64]) {
    predict_with(s, dt, out_s, out_v, |i| stop(v + a * dt * i as f64, stop_at_zero));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(time: Vec<f64>, speed: Vec<f64>) -> LeaderTrace {
        LeaderTrace::from_cycle(&Cycle::new("x", time, speed).unwrap(), 0.1).unwrap()
    }

    fn run(f: Forecast, t: &LeaderTrace, now: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut s, mut v) = (vec![0.0; n], vec![0.0; n]);
        f.predict(&LeaderObservation::of_trace(t, now), true, &mut s, &mut v).unwrap();
        (s, v)
    }

    #[test]
    fn constant_acceleration_stops_at_zero() {
        let mut s = [0.0; 50];
        let mut v = [0.0; 50];
        predict_leader(0.0, 2.0, -1.0, 0.1, true, &mut s, &mut v);
        assert_eq!(v[49], 0.0);
        // sum of the positive speeds 1.9, 1.8, ..., 0.1 times dt
        assert!((s[49] - 1.9).abs() < 1e-12);
        assert!(v.iter().all(|&x| x >= 0.0));
        predict_leader(0.0, 2.0, -1.0, 0.1, false, &mut s, &mut v);
        assert!(v[49] < 0.0);
    }

    #[test]
    fn constant_acceleration_matches_a_leader_that_keeps_it() {
        let t = trace(vec![0.0, 10.0], vec![5.0, 15.0]);
        let (s, v) = run(Forecast::ConstantAcceleration, &t, 20, 30);
        for i in 0..30 {
            assert!((s[i] - t.s[20 + i]).abs() < 1e-9 && (v[i] - t.v[20 + i]).abs() < 1e-12);
        }
    }

    #[test]
    fn constant_speed_and_decay_by_hand() {
        // At t = 2 s the leader is at 7 m/s accelerating at 1 m/s^2.
        let t = trace(vec![0.0, 10.0], vec![5.0, 15.0]);
        let (s, v) = run(Forecast::ConstantSpeed, &t, 20, 5);
        assert!(v.iter().all(|&x| (x - 7.0).abs() < 1e-12));
        assert!((s[4] - (t.s[20] + 4.0 * 0.7)).abs() < 1e-12);
        let (s, v) = run(Forecast::DecayingAcceleration { time_constant: 2.0 }, &t, 20, 5);
        // v_i = 7 + 1 * 2 (1 - exp(-0.1 i / 2))
        let hand: Vec<f64> = (0..5).map(|i| 7.0 + 2.0 * (1.0 - (-0.05 * i as f64).exp())).collect();
        for i in 0..5 {
            assert!((v[i] - hand[i]).abs() < 1e-12, "{i}: {} vs {}", v[i], hand[i]);
        }
        let s4: f64 = t.s[20] + hand[1..].iter().map(|x| x * 0.1).sum::<f64>();
        assert!((s[4] - s4).abs() < 1e-12);
        // A long time constant is constant acceleration over a short horizon, a short one
        // constant speed.
        let (_, slow) = run(Forecast::DecayingAcceleration { time_constant: 1e6 }, &t, 20, 5);
        assert!((slow[4] - 7.4).abs() < 1e-6);
        let (_, fast) = run(Forecast::DecayingAcceleration { time_constant: 1e-6 }, &t, 20, 5);
        assert!((fast[4] - 7.0).abs() < 1e-5);
    }

    #[test]
    fn preview_is_the_recorded_leader_and_holds_its_last_speed() {
        let t = trace(vec![0.0, 3.0, 5.0], vec![5.0, 8.0, 2.0]);
        let (s, v) = run(Forecast::Preview, &t, 10, 60);
        for i in 0..40 {
            assert_eq!((s[i], v[i]), (t.s[10 + i], t.v[10 + i]));
        }
        let last = t.len() - 1;
        assert_eq!(v[59], t.v[last]);
        assert!((s[59] - (t.s[last] + (59 - 40) as f64 * 0.1 * t.v[last])).abs() < 1e-9);
        // Without a future there is nothing to preview.
        let obs = LeaderObservation { dt: 0.1, s: &t.s[..11], v: &t.v[..11], a: &t.a[..11], now: 10 };
        assert!(Forecast::Preview.predict(&obs, true, &mut [0.0; 5], &mut [0.0; 5]).is_err());
        assert!(!Forecast::Preview.is_causal());
    }

    #[test]
    fn learned_forecast_by_hand_and_causal() {
        // a_next = 0.5 a_now + 0.25 a_last - 0.01 v + 0.1, iterated second by second.
        let m = LearnedForecast { coefficients: [0.5, 0.25, -0.01, 0.1] };
        let t = trace(vec![0.0, 2.0, 4.0], vec![10.0, 12.0, 11.0]);
        let now = 25; // t = 2.5 s: v = 11.75, a = -0.5, the last second's mean (11.75 - 11.5) = 0.25
        let (s, v) = run(Forecast::Learned { model: Some(m) }, &t, now, 21);
        let a1 = 0.5 * -0.5 + 0.25 * 0.25 - 0.01 * 11.75 + 0.1;
        let v1 = 11.75 + a1;
        let a2 = 0.5 * a1 + 0.25 * a1 - 0.01 * v1 + 0.1;
        let v2 = v1 + a2;
        assert!((v[0] - 11.75).abs() < 1e-12);
        assert!((v[10] - v1).abs() < 1e-12 && (v[20] - v2).abs() < 1e-12);
        assert!((v[5] - 0.5 * (11.75 + v1)).abs() < 1e-12);
        let sum: f64 = v[1..].iter().map(|x| x * 0.1).sum();
        assert!((s[20] - t.s[now] - sum).abs() < 1e-9);
        // The future does not change it.
        let obs = LeaderObservation { dt: 0.1, s: &t.s[..=now], v: &t.v[..=now], a: &t.a[..=now], now };
        let (mut s2, mut v2) = (vec![0.0; 21], vec![0.0; 21]);
        Forecast::Learned { model: Some(m) }.predict(&obs, true, &mut s2, &mut v2).unwrap();
        assert_eq!((s2, v2), (s, v));
    }

    #[test]
    fn learned_fit_recovers_ramps_and_leaves_the_test_cycle_out() {
        // Leaders that keep their acceleration: a_next = a_now = a_last on every row, which
        // the model fits exactly; the fitted forecast then predicts a new ramp exactly.
        let ramp = |name: &str, v0: f64, g: f64| Cycle::new(name, vec![0.0, 30.0], vec![v0, v0 + 30.0 * g]).unwrap();
        let m = LearnedForecast::fit(&[ramp("up", 2.0, 0.5), ramp("down", 25.0, -0.4)], 0.1).unwrap();
        let t = LeaderTrace::from_cycle(&ramp("test", 5.0, 0.2), 0.1).unwrap();
        let (s, v) = run(Forecast::Learned { model: Some(m) }, &t, 50, 80);
        for i in 0..80 {
            assert!((v[i] - t.v[50 + i]).abs() < 1e-9 && (s[i] - t.s[50 + i]).abs() < 1e-8, "{i}");
        }
        let names: Vec<String> = training_cycles("HWFET").unwrap().into_iter().map(|c| c.name).collect();
        assert!(!names.iter().any(|n| n == "HWFET"));
        assert!(names.iter().all(|n| TUNING_CYCLES.contains(&n.as_str())));
        assert_eq!(training_cycles("NYCTRUCK").unwrap().len(), TUNING_CYCLES.len());
    }

    #[test]
    fn names_parse_and_round_trip() {
        for name in ["constant-speed", "constant-acceleration", "preview", "learned", "decaying-acceleration:3.5"] {
            let f: Forecast = name.parse().unwrap();
            assert_eq!(f.label(), name);
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<Forecast>(&json).unwrap(), f);
        }
        assert!("decaying-acceleration:0".parse::<Forecast>().is_err());
        assert!("decaying-acceleration:x".parse::<Forecast>().is_err());
        assert!(matches!("oracle".parse::<Forecast>(), Err(EcoError::UnknownName { .. })));
        assert_eq!(serde_json::to_string(&Forecast::default()).unwrap(), r#"{"kind":"constant-acceleration"}"#);
    }
}
