//! Driving cycles (the leader's speed over time), resampling to dt, the leader's kinematics
//! and its constant-acceleration prediction.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{positive, EcoError, Result};
use crate::limits::{MAX_STEPS, MAX_TABLE_ROWS};

/// Miles per hour in m/s (the international mile). The authors' code used 1609.34/3600.
pub const MPH: f64 = 0.44704;
/// The authors' conversion factor, kept so that the leader rows of Table I come out exactly.
pub const MPH_AUTHORS: f64 = 1609.34 / 3600.0;

/// The six bundled cycles with the paper's simulated windows ts..te (s).
pub const STANDARD_CYCLES: [(&str, f64, f64); 6] = [
    ("HWFET", 12.0, 750.0),
    ("INDIA_HWY", 20.0, 870.0),
    ("INDIA_URBAN", 25.0, 870.0),
    ("MANHATTAN", 30.0, 750.0),
    ("NYCC", 70.0, 570.0),
    ("NYCTRUCK", 160.0, 1000.0),
];

const BUNDLED: [(&str, &str); 6] = [
    ("HWFET", include_str!("../data/cycles/HWFET.csv")),
    ("INDIA_HWY", include_str!("../data/cycles/INDIA_HWY.csv")),
    ("INDIA_URBAN", include_str!("../data/cycles/INDIA_URBAN.csv")),
    ("MANHATTAN", include_str!("../data/cycles/MANHATTAN.csv")),
    ("NYCC", include_str!("../data/cycles/NYCC.csv")),
    ("NYCTRUCK", include_str!("../data/cycles/NYCTRUCK.csv")),
];

/// A driving cycle: speed (m/s) at strictly increasing times (s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    /// The cycle's name (the file stem for a CSV, the upper-case key for a bundled cycle).
    pub name: String,
    /// Sample times (s), strictly increasing; at least 2 of them.
    pub time: Vec<f64>,
    /// The leader's speed at each time (m/s), finite and >= 0.
    pub speed: Vec<f64>,
}

impl Cycle {
    /// A cycle from arrays; checks lengths, finiteness, speeds >= 0, times increasing.
    pub fn new(name: &str, time: Vec<f64>, speed: Vec<f64>) -> Result<Self> {
        if time.len() != speed.len() {
            return Err(EcoError::param("cycle.speed", format!("{} times but {} speeds", time.len(), speed.len())));
        }
        if time.len() < 2 {
            return Err(EcoError::param("cycle.time", "a cycle needs at least 2 points"));
        }
        if time.len() > MAX_TABLE_ROWS {
            return Err(EcoError::param("cycle.time", format!("{} points; at most {MAX_TABLE_ROWS}", time.len())));
        }
        for (i, (&t, &v)) in time.iter().zip(&speed).enumerate() {
            if !t.is_finite() || !v.is_finite() {
                return Err(EcoError::param("cycle", format!("point {i} is not finite (t={t}, v={v})")));
            }
            if v < 0.0 {
                return Err(EcoError::param("cycle.speed", format!("point {i} has a negative speed {v}")));
            }
            if i > 0 && t <= time[i - 1] {
                return Err(EcoError::param("cycle.time", format!("time must increase strictly (point {i}: {t})")));
            }
        }
        Ok(Cycle { name: name.into(), time, speed })
    }

    /// One of the six bundled cycles (case-insensitive), converted with the authors' mph
    /// factor so that results compare with the paper's.
    pub fn standard(name: &str) -> Result<Self> {
        let upper = name.to_ascii_uppercase();
        let (key, text) = BUNDLED.iter().find(|(k, _)| *k == upper).ok_or_else(|| EcoError::UnknownName {
            kind: "cycle",
            name: name.into(),
            known: BUNDLED.iter().map(|(k, _)| *k).collect::<Vec<_>>().join(", "),
        })?;
        Self::parse(key, text, Path::new(&format!("data/cycles/{key}.csv")), MPH_AUTHORS)
    }

    /// The paper's window ts..te (s) of a standard cycle, if `name` is one.
    pub fn paper_window(name: &str) -> Option<(f64, f64)> {
        let upper = name.to_ascii_uppercase();
        STANDARD_CYCLES.iter().find(|(k, _, _)| *k == upper).map(|(_, a, b)| (*a, *b))
    }

    /// A cycle from a CSV file with `time_s` and `speed_mph` or `speed_m_s`.
    pub fn from_csv(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::error::read_text(path)?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "cycle".into());
        Self::parse(&name, &text, path, MPH)
    }

    /// As [`Cycle::from_csv`] from text; `origin` names the source in errors.
    pub fn from_csv_text(name: &str, text: &str, origin: impl AsRef<Path>) -> Result<Self> {
        Self::parse(name, text, origin.as_ref(), MPH)
    }

    fn parse(name: &str, text: &str, origin: &Path, mph: f64) -> Result<Self> {
        let cols = crate::table::read_columns(text, origin, &["time_s"], &[&["speed_m_s", "speed_mph"]])?;
        let time = cols.column("time_s").to_vec();
        let speed: Vec<f64> = if cols.has("speed_m_s") {
            cols.column("speed_m_s").to_vec()
        } else {
            cols.column("speed_mph").iter().map(|v| v * mph).collect()
        };
        for i in 0..cols.rows() {
            if speed[i] < 0.0 {
                return Err(EcoError::data(origin, Some(cols.line_of(i)), format!("negative speed {}", speed[i])));
            }
            if i > 0 && time[i] <= time[i - 1] {
                return Err(EcoError::data(
                    origin,
                    Some(cols.line_of(i)),
                    format!("time_s must increase strictly ({} after {})", time[i], time[i - 1]),
                ));
            }
        }
        if time.len() < 2 {
            return Err(EcoError::data(origin, None, "a cycle needs at least 2 rows"));
        }
        Ok(Cycle { name: name.into(), time, speed })
    }

    /// Duration from the first to the last point (s).
    pub fn duration(&self) -> f64 {
        self.time[self.time.len() - 1] - self.time[0]
    }

    /// Speed linearly interpolated at `t` (held beyond the ends).
    pub fn speed_at(&self, t: f64) -> f64 {
        let n = self.time.len();
        if t <= self.time[0] {
            return self.speed[0];
        }
        if t >= self.time[n - 1] {
            return self.speed[n - 1];
        }
        let i = self.time.partition_point(|&x| x <= t) - 1;
        let f = (t - self.time[i]) / (self.time[i + 1] - self.time[i]);
        self.speed[i] + f * (self.speed[i + 1] - self.speed[i])
    }
}

/// The leader's kinematics on a regular grid t_k = t0 + k dt: speed interpolated linearly,
/// distance the cumulative sum of speed*dt, acceleration the backward difference
/// (data/README.md: the conventions that reproduce the paper's leader rows).
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderTrace {
    /// Grid step (s).
    pub dt: f64,
    /// Grid times t_k = t0 + k dt (s), starting at the cycle's first time.
    pub time: Vec<f64>,
    /// The leader's distance travelled at t_k (m): the cumulative sum of v dt.
    pub s: Vec<f64>,
    /// The leader's speed at t_k (m/s), interpolated linearly from the cycle.
    pub v: Vec<f64>,
    /// The leader's acceleration at t_k (m/s²): the backward difference (v_k - v_{k-1}) / dt, 0 at
    /// k = 0.
    pub a: Vec<f64>,
}

impl LeaderTrace {
    /// Samples `cycle` every `dt` seconds over its whole duration.
    ///
    /// Errors: [`EcoError::InvalidParameter`] if `dt` is not finite and > 0, or if the grid would
    /// exceed the step limit of [`crate::limits`].
    pub fn from_cycle(cycle: &Cycle, dt: f64) -> Result<Self> {
        positive("dt", dt)?;
        let t0 = cycle.time[0];
        // Counted before anything is allocated: a cycle ending at 1e12 s, or dt = 1e-7 s on
        // HWFET, would otherwise ask for tens of GB.
        let steps = crate::limits::count(
            "dt",
            (cycle.duration() / dt + 1e-9).floor(),
            MAX_STEPS,
            &format!("the steps of {dt} s over cycle `{}` ({} s)", cycle.name, cycle.duration()),
        )?;
        let n = steps + 1;
        let time: Vec<f64> = (0..n).map(|k| t0 + k as f64 * dt).collect();
        let v: Vec<f64> = time.iter().map(|&t| cycle.speed_at(t)).collect();
        let mut s = Vec::with_capacity(n);
        let mut acc = 0.0;
        for &vk in &v {
            acc += vk * dt;
            s.push(acc);
        }
        let mut a = vec![0.0; n];
        for k in 1..n {
            a[k] = (v[k] - v[k - 1]) / dt;
        }
        Ok(LeaderTrace { dt, time, s, v, a })
    }

    /// The grid index of time `t` (nearest).
    pub fn index_of(&self, t: f64) -> usize {
        ((t - self.time[0]) / self.dt).round().max(0.0) as usize
    }

    /// The number of grid points (steps + 1).
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether the trace has no grid point (never, for a trace built by [`LeaderTrace::from_cycle`]).
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// A window `ts..te` of `cycle` (the whole cycle if None) on this trace: (ts, te, the index
    /// of ts, the number of steps), or an error naming the window if it lies outside the cycle
    /// or holds fewer than `min_steps` whole steps.
    pub fn window(
        &self,
        cycle: &Cycle,
        window: Option<(f64, f64)>,
        min_steps: usize,
    ) -> Result<(f64, f64, usize, usize)> {
        let (c0, c1) = (cycle.time[0], cycle.time[cycle.time.len() - 1]);
        let (ts, te) = window.unwrap_or((c0, c1));
        if ts < c0 - 1e-9 || te > c1 + 1e-9 {
            return Err(EcoError::param(
                "window",
                format!("{ts}..{te} s lies outside cycle `{}` ({c0}..{c1} s)", cycle.name),
            ));
        }
        let i0 = self.index_of(ts);
        let steps = ((te - ts) / self.dt).round() as usize;
        if steps < min_steps || i0 + steps >= self.len() {
            let what =
                if min_steps <= 1 { "no full step".to_string() } else { format!("fewer than {min_steps} steps") };
            return Err(EcoError::param(
                "window",
                format!("{ts}..{te} s holds {what} of {} s of cycle `{}`", self.dt, cycle.name),
            ));
        }
        Ok((ts, te, i0, steps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_cycles_parse() {
        for (name, ts, te) in STANDARD_CYCLES {
            let c = Cycle::standard(name).unwrap();
            assert!(c.duration() >= te, "{name}: {} < {te}", c.duration());
            assert!(ts < te);
        }
    }

    #[test]
    fn speed_units_convert() {
        let c = Cycle::from_csv_text("x", "time_s,speed_mph\n0,0\n1,10\n", "x.csv").unwrap();
        assert!((c.speed[1] - 4.4704).abs() < 1e-12);
        let c = Cycle::from_csv_text("x", "time_s,speed_m_s\n0,0\n1,10\n", "x.csv").unwrap();
        assert_eq!(c.speed[1], 10.0);
    }
}
