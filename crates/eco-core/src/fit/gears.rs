//! Algorithm 1 of the paper: for each sampled (v, u), the feasible gear with the lowest fuel
//! rate.
//!
//! In gear g the engine turns at w = v i_t / r and delivers T = M u r / (i_t eta), with
//! i_t = i_g i_f; its power is P = T w = M u v / eta whatever the gear, so the best gear is the
//! one whose operating point has the lowest BSFC. A gear is feasible when w is within the
//! drivetrain's [idle, max] and the map's speed axis, and T within the map's torque axis and
//! under the full-load curve. The map is never extrapolated.
//!
//! Below the idle speed of the lowest gear (v < idle r / i_t1: 1.32 m/s for the truck, and
//! below the map's first speed column, 1.51 m/s) no gear is feasible under Algorithm 1 as the
//! paper prints it; [`LowSpeed`] says what to do there.
//!
//! [`Sampling::PaperCode`] computes the samples as the authors' code did instead (no limits,
//! engine speed floored at idle, BSFC held at the map's edge): the sampling behind the
//! published fit quality.

use serde::{Deserialize, Serialize};

use super::drivetrain::Drivetrain;
use super::engine_map::EngineMap;

/// What the lowest gear does at vehicle speeds where its engine speed would fall below idle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LowSpeed {
    /// No gear serves: the sample is dropped (Algorithm 1 as printed). Default.
    #[default]
    Drop,
    /// The clutch slips in the lowest gear: the engine runs at its launch speed
    /// max(idle, the map's lowest speed) and delivers the clutch torque T = M u r / (i_t eta);
    /// the fuel is that of (launch speed, T). Samples down to v = 0 are served.
    SlipClutch,
}

/// How the samples' fuel rates are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Algorithm 1 with the engine's limits: a gear serves a sample only when its engine
    /// speed is within [idle, max] and the map, and its torque within the map and under the
    /// full-load curve (see [`LowSpeed`] below idle). Default: what the engine can do.
    #[default]
    Physical,
    /// As the authors' code computed the published fit's samples: no limit is checked, the
    /// engine speed is raised to idle when the gear would turn it slower (power = torque x
    /// that speed), and the BSFC beyond the map is the value at its nearest edge
    /// ([`EngineMap::bsfc_clamped`]); every sample is kept. On the truck most samples then
    /// run the engine above its full-load curve (up to 1.6 times the map's top torque), where
    /// the edge BSFC (224..245 g/kWh) is near the map's best. This reproduces the published
    /// fit quality (data/engines/README.md, "Reproducing the paper's fit"); it does not describe
    /// a real engine's high-power fuel use.
    PaperCode,
}

/// An engine operating point chosen for one (v, u).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// Gear number, 1 = lowest (largest ratio).
    pub gear: usize,
    /// Engine speed (rad/s).
    pub engine_speed: f64,
    /// Engine torque (N m).
    pub engine_torque: f64,
    /// BSFC there (g/kWh).
    pub bsfc: f64,
    /// Fuel rate (ml/s).
    pub rate: f64,
    /// Whether the clutch slips (see [`LowSpeed::SlipClutch`]).
    pub slipping: bool,
}

impl OperatingPoint {
    /// Gear `g` (0-based) at engine speed `w` and torque `torque` with its BSFC: the fuel rate
    /// follows from the drivetrain.
    fn at(dt: &Drivetrain, g: usize, w: f64, torque: f64, bsfc: f64, slipping: bool) -> Self {
        OperatingPoint {
            gear: g + 1,
            engine_speed: w,
            engine_torque: torque,
            bsfc,
            rate: dt.fuel_rate(bsfc, torque * w),
            slipping,
        }
    }
}

/// One sample of the gear optimisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GearSample {
    /// Vehicle speed (m/s).
    pub v: f64,
    /// Apparent acceleration (m/s^2).
    pub a: f64,
    /// Traction acceleration u = a + k1 v^2 + k2 (m/s^2).
    pub u: f64,
    /// The best operating point.
    pub point: OperatingPoint,
}

/// The operating point of gear `g` (0-based) at (v, u), if the gear can serve it.
pub fn gear_point(map: &EngineMap, dt: &Drivetrain, g: usize, v: f64, u: f64, low: LowSpeed) -> Option<OperatingPoint> {
    if !(u >= 0.0 && v >= 0.0) {
        return None;
    }
    let (mut w, torque) = dt.engine_point(g, v, u);
    let mut slipping = false;
    let launch = dt.idle_speed.max(map.speeds()[0]);
    if low == LowSpeed::SlipClutch && g == 0 && w < launch {
        w = launch;
        slipping = true;
    }
    if w < dt.idle_speed || w > dt.max_speed || torque > map.max_torque(w)? {
        return None;
    }
    let bsfc = map.bsfc(w, torque)?;
    Some(OperatingPoint::at(dt, g, w, torque, bsfc, slipping))
}

/// The operating point of gear `g` (0-based) at (v, u) as in [`Sampling::PaperCode`]: never
/// `None` for finite v, u >= 0.
pub fn paper_code_point(map: &EngineMap, dt: &Drivetrain, g: usize, v: f64, u: f64) -> Option<OperatingPoint> {
    if !(u >= 0.0 && v >= 0.0 && v.is_finite() && u.is_finite()) {
        return None;
    }
    let (w_gear, torque) = dt.engine_point(g, v, u);
    let w = w_gear.max(dt.idle_speed);
    let bsfc = map.bsfc_clamped(w, torque);
    Some(OperatingPoint::at(dt, g, w, torque, bsfc, w > w_gear))
}

/// The gear with the lowest fuel rate at (v, u) under `sampling` (the lowest such gear on a
/// tie); `low` applies to [`Sampling::Physical`] only.
pub fn best_gear_sampled(
    map: &EngineMap,
    dt: &Drivetrain,
    v: f64,
    u: f64,
    low: LowSpeed,
    sampling: Sampling,
) -> Option<OperatingPoint> {
    let mut best: Option<OperatingPoint> = None;
    for g in 0..dt.gear_ratios.len() {
        let p = match sampling {
            Sampling::Physical => gear_point(map, dt, g, v, u, low),
            Sampling::PaperCode => paper_code_point(map, dt, g, v, u),
        };
        if let Some(p) = p {
            match best {
                Some(b) if b.rate <= p.rate => {}
                _ => best = Some(p),
            }
        }
    }
    best
}

/// The feasible gear with the lowest fuel rate at (v, u) (the lowest such gear on a tie).
pub fn best_gear(map: &EngineMap, dt: &Drivetrain, v: f64, u: f64, low: LowSpeed) -> Option<OperatingPoint> {
    best_gear_sampled(map, dt, v, u, low, Sampling::Physical)
}

/// `n` evenly spaced values from `lo` to `hi` inclusive (just `lo` when n = 1).
pub(crate) fn linspace(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    let step = if n > 1 { (hi - lo) / (n - 1) as f64 } else { 0.0 };
    (0..n).map(move |k| if k + 1 == n && n > 1 { hi } else { lo + step * k as f64 })
}

/// Algorithm 1 over a (v, a) grid: the best gear for each sample that some gear can serve,
/// in speed-major order. Returns the kept samples and the number dropped.
pub fn optimise_gears(
    map: &EngineMap,
    dt: &Drivetrain,
    speeds: impl Iterator<Item = f64>,
    accelerations: &[f64],
    low: LowSpeed,
    sampling: Sampling,
) -> (Vec<GearSample>, usize) {
    let mut kept = Vec::new();
    let mut dropped = 0;
    for v in speeds {
        for &a in accelerations {
            let u = dt.traction(v, a);
            match best_gear_sampled(map, dt, v, u, low, sampling) {
                Some(point) => kept.push(GearSample { v, a, u, point }),
                None => dropped += 1,
            }
        }
    }
    (kept, dropped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operating_point_follows_the_drivetrain() {
        let (m, d) = (EngineMap::truck(), Drivetrain::truck());
        // 10 m/s in 5th gear (ratio 1.5): w = 10 * 1.5 * 3.1 / 0.5 = 93 rad/s.
        let p = gear_point(&m, &d, 4, 10.0, 0.5, LowSpeed::Drop).unwrap();
        assert!((p.engine_speed - 93.0).abs() < 1e-12);
        let torque = 4800.0 * 0.5 * 0.5 / (1.5 * 3.1 * 0.92);
        assert!((p.engine_torque - torque).abs() < 1e-9);
        let rate = m.bsfc(93.0, torque).unwrap() * torque * 93.0 / 3.6e6 / 0.85;
        assert!((p.rate - rate).abs() < 1e-12);
        // Power is the same in every gear: M u v / eta.
        assert!((p.engine_torque * p.engine_speed - 4800.0 * 0.5 * 10.0 / 0.92).abs() < 1e-6);
        // Top gear at 10 m/s: 46.5 rad/s is below idle.
        assert_eq!(gear_point(&m, &d, 6, 10.0, 0.5, LowSpeed::Drop), None);
        // Beyond the full-load curve.
        assert_eq!(gear_point(&m, &d, 6, 25.0, 2.0, LowSpeed::Drop), None);
    }

    #[test]
    fn below_idle_of_the_lowest_gear_is_dropped_or_slips() {
        let (m, d) = (EngineMap::truck(), Drivetrain::truck());
        for v in [0.0, 0.5, 1.0, 1.4] {
            assert_eq!(best_gear(&m, &d, v, 0.5, LowSpeed::Drop), None, "v = {v}");
            let p = best_gear(&m, &d, v, 0.5, LowSpeed::SlipClutch).unwrap();
            assert!(p.slipping && p.gear == 1 && p.engine_speed == m.speeds()[0], "{p:?}");
        }
        let p = best_gear(&m, &d, 5.0, 0.5, LowSpeed::SlipClutch).unwrap();
        assert!(!p.slipping);
    }

    /// At a fixed u the engine torque in each gear is fixed (T = M u r / (i_t eta)) and its
    /// speed rises with v: a higher gear becomes feasible once its engine speed reaches idle and
    /// the map, and the BSFC at the same power P = M u v / eta is lower at the lower engine
    /// speed, so the truck's choice only shifts up, at every sampled u (0.06..2.26 m/s^2). A
    /// gear can go back down only where the full-load torque falls with speed (above
    /// 420 rad/s on this curve: a higher gear may drop out while a lower, less loaded one
    /// still serves) or where a map's BSFC falls with speed at constant power.
    #[test]
    fn gear_choice_is_monotone_in_speed() {
        let (m, d) = (EngineMap::truck(), Drivetrain::truck());
        for u in (0..23).map(|k| 0.06 + 0.1 * k as f64) {
            let mut last = 0;
            for v in linspace(1.6, 30.0, 2000) {
                let Some(p) = best_gear(&m, &d, v, u, LowSpeed::Drop) else {
                    continue;
                };
                assert!(p.gear >= last, "u = {u}: gear {} after {last} at v = {v}", p.gear);
                last = p.gear;
            }
            assert!(last >= 3, "u = {u}: ends in gear {last}");
        }
    }
}
