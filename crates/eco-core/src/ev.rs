//! The battery-electric powertrain: motor and inverter losses, the regenerative-braking
//! limits and the battery.
//!
//! The motor turns at w = v G / r_w (rad/s) and gives the torque T = M u r_w / G (N m) for
//! the specific force u (m/s^2) at the wheels, G the reduction ratio, r_w the wheel radius.
//! u < 0 is regenerative braking; the friction brake B >= 0 takes whatever the motor does not.
//!
//! Electric power on the DC bus (W):
//!   P_e(v, u) = M v u + P_loss(w, T) + P_aux,
//!   P_loss = k1 w + k2 w^2 + T^2 (k3 + k4 w + k5 w^2),
//! the wheel power plus the motor, inverter and reduction losses plus the auxiliaries (drawn
//! at standstill too). The loss model is smooth through zero torque: traction and regen
//! efficiency both follow from it, so there is no kink at zero power to smooth or split
//! (copper losses ~ T^2, growing with speed through the inverter's switching and the
//! winding's AC losses; iron and friction losses ~ w, w^2; nothing at standstill, where the
//! auxiliaries are the draw). It is fitted by least squares with every k >= 0 to an
//! efficiency map ([`fit_motor_loss`]); a map that is a function of |T w| alone (FASTSim's)
//! has a kink at zero power that the fit rounds off: README says by how much.
//!
//! Battery power (W), with the internal resistance R_i at the nominal voltage V_n:
//!   P_b = P_e + c P_e^2,   c = R_i / V_n^2,
//! the first-order expansion of the exact P_b = V_n I, P_e = V_n I - R_i I^2 (relative error
//! about 2 (c P_e)^2: 0.5 % at the bev-sedan's peak power). P_b is a polynomial in (v, u): smooth, with exact
//! derivatives ([`EvModel::power_derivatives`]).
//!
//! Regen limit: the motor's regen torque T_r (scaled by a C1 fade-out below a speed, the
//! low-speed cut-out) and its regen power P_r bound the regen specific force,
//!   u >= -(T_r G / (r_w M)) fade(v)   and   M v u >= -P_r.

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, EcoError, Result};

/// Motor, inverter and reduction losses P_loss = k1 w + k2 w^2 + T^2 (k3 + k4 w + k5 w^2)
/// (W), w the motor speed (rad/s), T the motor torque (N m), negative in regen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorLoss {
    /// Speed loss k1 (W per rad/s).
    pub k1: f64,
    /// Quadratic speed loss k2 (W per (rad/s)^2).
    pub k2: f64,
    /// Copper loss k3 (W per (N m)^2).
    pub k3: f64,
    /// Its growth with speed k4 (W per (N m)^2 per rad/s).
    pub k4: f64,
    /// Its quadratic growth with speed k5 (W per (N m)^2 per (rad/s)^2).
    pub k5: f64,
}

impl MotorLoss {
    /// Loss at motor speed `w` (rad/s) and torque `t` (N m) (W).
    #[inline]
    pub fn power(&self, w: f64, t: f64) -> f64 {
        w * (self.k1 + self.k2 * w) + t * t * self.copper(w)
    }

    /// The coefficient of T^2 at motor speed w: k3 + k4 w + k5 w^2.
    #[inline]
    fn copper(&self, w: f64) -> f64 {
        self.k3 + w * (self.k4 + self.k5 * w)
    }

    /// The coefficients k1..k5 in order.
    pub fn coefficients(&self) -> [f64; 5] {
        [self.k1, self.k2, self.k3, self.k4, self.k5]
    }

    fn validate(&self) -> Result<()> {
        for (k, x) in self.coefficients().into_iter().enumerate() {
            non_negative(&format!("vehicle.electric.loss.k{}", k + 1), x)?;
        }
        // Without copper losses regen would be lossless and the energy term linear in u.
        positive("vehicle.electric.loss.k3", self.k3)
    }
}

/// The traction battery.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Battery {
    /// Usable energy (kWh), > 0.
    pub capacity_kwh: f64,
    /// Nominal voltage V_n (V), > 0.
    pub voltage_v: f64,
    /// Internal resistance R_i (ohm), >= 0.
    pub internal_resistance_ohm: f64,
    /// State of charge at the start of a run (0..1].
    pub initial_soc: f64,
}

/// A battery-electric powertrain (the `electric` block of a vehicle).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElectricDrive {
    /// Motor peak power in traction (W).
    pub motor_power_w: f64,
    /// Motor peak torque in traction (N m).
    pub motor_torque_nm: f64,
    /// Regen power limit P_r (W), at most the motor's peak power.
    pub regen_power_w: f64,
    /// Regen torque limit T_r (N m), at most the motor's peak torque.
    pub regen_torque_nm: f64,
    /// Below this speed there is no regen (m/s).
    pub regen_cutout_m_s: f64,
    /// From this speed up regen has its full torque (m/s); between the two a C1 ramp.
    pub regen_full_m_s: f64,
    /// Reduction ratio G, motor to wheel (-).
    pub gear_ratio: f64,
    /// Wheel radius r_w (m).
    pub wheel_radius_m: f64,
    /// Auxiliary load P_aux (W), drawn at standstill too.
    pub aux_power_w: f64,
    /// The motor, inverter and reduction losses; None is refused (a vehicle without
    /// efficiency data cannot be planned for).
    #[serde(default)]
    pub loss: Option<MotorLoss>,
    /// The traction battery.
    pub battery: Battery,
}

impl ElectricDrive {
    /// Checks every parameter; `u_max` (m/s^2) and `mass` (kg) are the vehicle's.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the field (`vehicle.electric.*`).
    pub fn validate(&self, mass: f64, u_max: f64) -> Result<()> {
        positive("vehicle.electric.motor_power_w", self.motor_power_w)?;
        positive("vehicle.electric.motor_torque_nm", self.motor_torque_nm)?;
        non_negative("vehicle.electric.regen_power_w", self.regen_power_w)?;
        non_negative("vehicle.electric.regen_torque_nm", self.regen_torque_nm)?;
        if self.regen_power_w > self.motor_power_w {
            return Err(EcoError::param(
                "vehicle.electric.regen_power_w",
                format!("{} W exceeds the motor's peak power {} W", self.regen_power_w, self.motor_power_w),
            ));
        }
        if self.regen_torque_nm > self.motor_torque_nm {
            return Err(EcoError::param(
                "vehicle.electric.regen_torque_nm",
                format!("{} N m exceeds the motor's peak torque {} N m", self.regen_torque_nm, self.motor_torque_nm),
            ));
        }
        non_negative("vehicle.electric.regen_cutout_m_s", self.regen_cutout_m_s)?;
        if !(self.regen_full_m_s.is_finite() && self.regen_full_m_s > self.regen_cutout_m_s) {
            return Err(EcoError::param(
                "vehicle.electric.regen_full_m_s",
                format!(
                    "must be finite and above regen_cutout_m_s ({} <= {})",
                    self.regen_full_m_s, self.regen_cutout_m_s
                ),
            ));
        }
        positive("vehicle.electric.gear_ratio", self.gear_ratio)?;
        positive("vehicle.electric.wheel_radius_m", self.wheel_radius_m)?;
        non_negative("vehicle.electric.aux_power_w", self.aux_power_w)?;
        match &self.loss {
            None => {
                return Err(EcoError::param(
                    "vehicle.electric.loss",
                    "missing: the motor's efficiency data (loss coefficients k1..k5; fit them from an \
                     efficiency map with `ecotraj fit --motor-map`)",
                ))
            }
            Some(l) => l.validate()?,
        }
        let b = &self.battery;
        positive("vehicle.electric.battery.capacity_kwh", b.capacity_kwh)?;
        positive("vehicle.electric.battery.voltage_v", b.voltage_v)?;
        non_negative("vehicle.electric.battery.internal_resistance_ohm", b.internal_resistance_ohm)?;
        if !(b.initial_soc > 0.0 && b.initial_soc <= 1.0) {
            return Err(EcoError::param(
                "vehicle.electric.battery.initial_soc",
                format!("must lie in (0, 1], got {}", b.initial_soc),
            ));
        }
        // The traction limit may not ask more torque of the motor than it has.
        let u_torque = self.motor_torque_nm * self.gear_ratio / (self.wheel_radius_m * mass);
        if u_max > u_torque * (1.0 + 1e-9) {
            return Err(EcoError::param(
                "vehicle.u_max",
                format!("{u_max} m/s^2 exceeds what the motor's peak torque gives ({u_torque:.4} m/s^2)"),
            ));
        }
        Ok(())
    }
}

/// Battery power and its derivatives in (v, u) (W, W per unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerDerivatives {
    /// P_b (W).
    pub p: f64,
    /// dP_b/dv (W per m/s).
    pub dv: f64,
    /// dP_b/du (W per m/s^2).
    pub du: f64,
    /// d2P_b/dv2.
    pub vv: f64,
    /// d2P_b/dv du.
    pub vu: f64,
    /// d2P_b/du2 (> 0: copper losses).
    pub uu: f64,
}

/// The electric powertrain with the vehicle's mass: what planners, the simulator and the
/// metrics evaluate. Validated through the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvModel {
    /// Vehicle mass M (kg).
    pub mass: f64,
    /// The powertrain.
    pub drive: ElectricDrive,
}

impl EvModel {
    fn loss(&self) -> MotorLoss {
        // Validation refuses a drive without losses; a zero model keeps this total.
        self.drive.loss.unwrap_or(MotorLoss { k1: 0.0, k2: 0.0, k3: 0.0, k4: 0.0, k5: 0.0 })
    }

    /// Motor speed per vehicle speed, G / r_w (rad/s per m/s).
    #[inline]
    pub fn speed_factor(&self) -> f64 {
        self.drive.gear_ratio / self.drive.wheel_radius_m
    }

    /// Motor torque per specific force, M r_w / G (N m per m/s^2).
    #[inline]
    pub fn torque_factor(&self) -> f64 {
        self.mass * self.drive.wheel_radius_m / self.drive.gear_ratio
    }

    /// Electric power on the DC bus P_e(v, u) (W).
    pub fn bus_power(&self, v: f64, u: f64) -> f64 {
        let w = v * self.speed_factor();
        let t = u * self.torque_factor();
        self.mass * v * u + self.loss().power(w, t) + self.drive.aux_power_w
    }

    /// Battery power P_b(v, u) (W): positive discharging, negative charging.
    pub fn battery_power(&self, v: f64, u: f64) -> f64 {
        self.power_derivatives(v, u).p
    }

    /// P_b and its first and second derivatives at (v, u).
    pub fn power_derivatives(&self, v: f64, u: f64) -> PowerDerivatives {
        let l = self.loss();
        let (g, h, m) = (self.speed_factor(), self.torque_factor(), self.mass);
        let pe = self.bus_power(v, u);
        let w = g * v;
        // d/dv of the copper coefficient k3 + k4 w + k5 w^2, and its second derivative.
        let (cw, cwv, cwvv) = (l.copper(w), g * (l.k4 + 2.0 * l.k5 * w), 2.0 * l.k5 * g * g);
        let hu2 = h * h * u * u;
        let ev = m * u + g * (l.k1 + 2.0 * l.k2 * w) + hu2 * cwv;
        let eu = m * v + 2.0 * h * h * u * cw;
        let evv = 2.0 * l.k2 * g * g + hu2 * cwvv;
        let evu = m + 2.0 * h * h * u * cwv;
        let euu = 2.0 * h * h * cw;
        let c = self.resistance_factor();
        let s = 1.0 + 2.0 * c * pe;
        PowerDerivatives {
            p: pe + c * pe * pe,
            dv: s * ev,
            du: s * eu,
            vv: s * evv + 2.0 * c * ev * ev,
            vu: s * evu + 2.0 * c * ev * eu,
            uu: s * euu + 2.0 * c * eu * eu,
        }
    }

    /// c = R_i / V_n^2 (1/W).
    #[inline]
    pub fn resistance_factor(&self) -> f64 {
        let b = &self.drive.battery;
        b.internal_resistance_ohm / (b.voltage_v * b.voltage_v)
    }

    /// The low-speed fade of regen torque, 0 below the cut-out, 1 from `regen_full_m_s`,
    /// smoothstep between, and its derivative in v.
    pub fn regen_fade(&self, v: f64) -> (f64, f64) {
        let (lo, hi) = (self.drive.regen_cutout_m_s, self.drive.regen_full_m_s);
        if v <= lo {
            return (0.0, 0.0);
        }
        if v >= hi {
            return (1.0, 0.0);
        }
        let x = (v - lo) / (hi - lo);
        (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x) / (hi - lo))
    }

    /// The torque side of the regen limit, r_T(v) = T_r fade(v) / (M r_w / G) (m/s^2, >= 0),
    /// and its derivative in v.
    pub fn regen_torque_limit(&self, v: f64) -> (f64, f64) {
        let (f, df) = self.regen_fade(v);
        let full = self.drive.regen_torque_nm / self.torque_factor();
        (full * f, full * df)
    }

    /// The torque side's second derivative in v (m/s^2 per (m/s)^2): the smoothstep's
    /// (6 - 12 x) / (hi - lo)^2 on the ramp, 0 off it (the fade is C1, not C2, at its ends).
    pub fn regen_torque_curvature(&self, v: f64) -> f64 {
        let (lo, hi) = (self.drive.regen_cutout_m_s, self.drive.regen_full_m_s);
        if v <= lo || v >= hi {
            return 0.0;
        }
        let x = (v - lo) / (hi - lo);
        self.drive.regen_torque_nm / self.torque_factor() * (6.0 - 12.0 * x) / ((hi - lo) * (hi - lo))
    }

    /// P_r / M (W/kg): the power side of the regen limit is v u >= -P_r / M.
    #[inline]
    pub fn regen_power_limit(&self) -> f64 {
        self.drive.regen_power_w / self.mass
    }

    /// The largest regen specific force at speed v (m/s^2, >= 0): both limits.
    pub fn regen_limit(&self, v: f64) -> f64 {
        let torque = self.regen_torque_limit(v).0;
        if v > 0.0 {
            torque.min(self.regen_power_limit() / v)
        } else {
            torque
        }
    }

    /// The executed split of the force asked for, `need` = a + R (m/s^2): motor u (regen down
    /// to the limit) and friction brake b >= 0, u - b = need.
    pub fn actuation(&self, v: f64, need: f64) -> (f64, f64) {
        if need >= 0.0 {
            return (need, 0.0);
        }
        let u = need.max(-self.regen_limit(v));
        (u, u - need)
    }
}

/// A motor efficiency map's points: motor speed (rad/s), torque (N m, negative in regen) and
/// the loss there (W).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MotorMap {
    /// Motor speed per point (rad/s), >= 0.
    pub speed_rad_s: Vec<f64>,
    /// Motor torque per point (N m).
    pub torque_nm: Vec<f64>,
    /// Loss per point (W), >= 0.
    pub loss_w: Vec<f64>,
}

impl MotorMap {
    /// Reads a map CSV with the columns `speed_rad_s,torque_nm` and either `loss_w` or
    /// `efficiency` (0..1]. An efficiency is turned into the loss at the mechanical power
    /// P = T w: |P| (1/eta - 1) in traction, |P| (1 - eta) in regen.
    ///
    /// Errors: [`EcoError::Io`], [`EcoError::InvalidData`] naming the file, line and column.
    pub fn from_csv(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| EcoError::Io { path: path.into(), source: e })?;
        Self::from_csv_text(&text, path)
    }

    /// As [`MotorMap::from_csv`], from the text of the file `origin`.
    pub fn from_csv_text(text: &str, origin: &std::path::Path) -> Result<Self> {
        let mut rd = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
        let headers = rd.headers().map_err(|e| EcoError::data(origin, None, e.to_string()))?.clone();
        let col = |name: &str| headers.iter().position(|h| h == name);
        let (Some(iw), Some(it)) = (col("speed_rad_s"), col("torque_nm")) else {
            return Err(EcoError::data(origin, Some(1), "needs the columns speed_rad_s and torque_nm"));
        };
        let (loss_col, eff_col) = (col("loss_w"), col("efficiency"));
        if loss_col.is_none() && eff_col.is_none() {
            return Err(EcoError::data(
                origin,
                Some(1),
                "needs a loss_w or an efficiency column (the efficiency data)",
            ));
        }
        let mut map = MotorMap::default();
        for (k, rec) in rd.records().enumerate() {
            let line = k + 2;
            let rec = rec.map_err(|e| EcoError::data(origin, Some(line), e.to_string()))?;
            let num = |i: usize, name: &str| -> Result<f64> {
                let cell = rec.get(i).unwrap_or("");
                cell.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                    EcoError::data(origin, Some(line), format!("{name} `{cell}` is not a finite number"))
                })
            };
            let (w, t) = (num(iw, "speed_rad_s")?, num(it, "torque_nm")?);
            if w < 0.0 {
                return Err(EcoError::data(origin, Some(line), format!("speed_rad_s {w} is negative")));
            }
            let loss = match (loss_col, eff_col) {
                (Some(i), _) => num(i, "loss_w")?,
                (None, Some(i)) => {
                    let eta = num(i, "efficiency")?;
                    if !(eta > 0.0 && eta <= 1.0) {
                        return Err(EcoError::data(origin, Some(line), format!("efficiency {eta} is not in (0, 1]")));
                    }
                    let p = (t * w).abs();
                    if t >= 0.0 {
                        p * (1.0 / eta - 1.0)
                    } else {
                        p * (1.0 - eta)
                    }
                }
                (None, None) => unreachable!("checked above"),
            };
            if loss < 0.0 {
                return Err(EcoError::data(origin, Some(line), format!("loss_w {loss} is negative")));
            }
            map.speed_rad_s.push(w);
            map.torque_nm.push(t);
            map.loss_w.push(loss);
        }
        if map.loss_w.len() < 8 {
            return Err(EcoError::data(origin, None, format!("{} points; a fit needs at least 8", map.loss_w.len())));
        }
        Ok(map)
    }
}

/// The loss model's least-squares fit to a map and how well it matches it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorLossFit {
    /// The fitted coefficients (each >= 0).
    pub loss: MotorLoss,
    /// Points fitted.
    pub points: usize,
    /// Root mean square of the loss error (W).
    pub rms_error_w: f64,
    /// Largest loss error (W).
    pub max_error_w: f64,
    /// Largest loss in the map (W), the scale of the errors.
    pub max_loss_w: f64,
}

/// Fits k1..k5 to a map by least squares with every coefficient >= 0 (a negative loss
/// coefficient would let the planner gain energy from losses): plain least squares, then
/// the ones that come out negative are fixed at 0 and the rest refitted, until none is.
///
/// Errors: [`EcoError::InvalidData`] if the map cannot determine the coefficients.
pub fn fit_motor_loss(map: &MotorMap, origin: &std::path::Path) -> Result<MotorLossFit> {
    let n = map.loss_w.len();
    const K: usize = 5;
    let feature = |k: usize, i: usize| {
        let (w, t) = (map.speed_rad_s[i], map.torque_nm[i]);
        [w, w * w, t * t, w * t * t, w * w * t * t][k]
    };
    let mut free = [true; K];
    let mut coef = [0.0; K];
    for _ in 0..K {
        let idx: Vec<usize> = (0..K).filter(|&k| free[k]).collect();
        let a = nalgebra::DMatrix::from_fn(n, idx.len(), |i, j| feature(idx[j], i));
        let b = nalgebra::DVector::from_column_slice(&map.loss_w);
        let sol = a
            .clone()
            .svd(true, true)
            .solve(&b, 1e-12)
            .map_err(|e| EcoError::data(origin, None, format!("the map cannot determine the loss model: {e}")))?;
        coef = [0.0; K];
        for (j, &k) in idx.iter().enumerate() {
            coef[k] = sol[j];
        }
        let negative: Vec<usize> = idx.iter().copied().filter(|&k| coef[k] < 0.0).collect();
        if negative.is_empty() {
            break;
        }
        for k in negative {
            free[k] = false;
            coef[k] = 0.0;
        }
    }
    let loss = MotorLoss { k1: coef[0], k2: coef[1], k3: coef[2], k4: coef[3], k5: coef[4] };
    if loss.k3 <= 0.0 {
        return Err(EcoError::data(origin, None, "the fitted copper loss k3 is 0: the map has no torque dependence"));
    }
    let errors: Vec<f64> = (0..n).map(|i| loss.power(map.speed_rad_s[i], map.torque_nm[i]) - map.loss_w[i]).collect();
    Ok(MotorLossFit {
        loss,
        points: n,
        rms_error_w: (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt(),
        max_error_w: errors.iter().fold(0.0f64, |m, e| m.max(e.abs())),
        max_loss_w: map.loss_w.iter().copied().fold(0.0, f64::max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;
    use proptest::prelude::*;

    fn model(van: bool) -> EvModel {
        let v = if van { Vehicle::bev_van() } else { Vehicle::bev_sedan() };
        EvModel { mass: v.mass, drive: v.electric.expect("an EV preset") }
    }

    fn central(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    proptest! {
        #[test]
        fn power_derivatives_match_central_differences(v in 0.0f64..40.0, u in -6.0f64..4.0, van in any::<bool>()) {
            let m = model(van);
            let d = m.power_derivatives(v, u);
            let h = 1e-4;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * (1.0 + b.abs());
            prop_assert!(close(d.dv, central(|x| m.battery_power(x, u), v, h)));
            prop_assert!(close(d.du, central(|x| m.battery_power(v, x), u, h)));
            prop_assert!(close(d.vv, central(|x| m.power_derivatives(x, u).dv, v, h)));
            prop_assert!(close(d.vu, central(|x| m.power_derivatives(v, x).dv, u, h)));
            prop_assert!(close(d.vu, central(|x| m.power_derivatives(x, u).du, v, h)), "symmetry");
            prop_assert!(close(d.uu, central(|x| m.power_derivatives(v, x).du, u, h)));
            prop_assert!(d.uu > 0.0);
        }

        #[test]
        fn regen_torque_limit_derivative_matches_central_differences(v in 0.0f64..10.0, van in any::<bool>()) {
            let m = model(van);
            let (_, d) = m.regen_torque_limit(v);
            let fd = central(|x| m.regen_torque_limit(x).0, v, 1e-6);
            prop_assert!((d - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "{d} vs {fd}");
        }

        #[test]
        fn regen_torque_curvature_matches_central_differences(v in 0.0f64..10.0, van in any::<bool>()) {
            let m = model(van);
            let (lo, hi) = (m.drive.regen_cutout_m_s, m.drive.regen_full_m_s);
            // Off the ramp's ends, where the second derivative jumps.
            prop_assume!((v - lo).abs() > 1e-3 && (v - hi).abs() > 1e-3);
            let d = m.regen_torque_curvature(v);
            let fd = central(|x| m.regen_torque_limit(x).1, v, 1e-6);
            prop_assert!((d - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "{d} vs {fd}");
        }

        #[test]
        fn actuation_splits_the_force_within_the_regen_limit(v in 0.0f64..40.0, need in -8.0f64..4.0, van in any::<bool>()) {
            let m = model(van);
            let (u, b) = m.actuation(v, need);
            prop_assert!((u - b - need).abs() < 1e-12 && b >= 0.0);
            prop_assert!(u >= -m.regen_limit(v) - 1e-12);
            prop_assert!(m.mass * v * u >= -m.drive.regen_power_w * (1.0 + 1e-12));
        }
    }

    #[test]
    fn battery_power_is_wheel_power_plus_losses_plus_auxiliaries() {
        let m = model(false);
        let (v, u) = (20.0, 0.5);
        let l = m.drive.loss.unwrap();
        let w = v * m.drive.gear_ratio / m.drive.wheel_radius_m;
        let t = u * m.mass * m.drive.wheel_radius_m / m.drive.gear_ratio;
        let copper = l.k3 + l.k4 * w + l.k5 * w * w;
        let pe = m.mass * v * u + l.k1 * w + l.k2 * w * w + copper * t * t + m.drive.aux_power_w;
        // The exact battery power: V I - R I^2 = P_e.
        let (vn, r) = (m.drive.battery.voltage_v, m.drive.battery.internal_resistance_ohm);
        let current = (vn - (vn * vn - 4.0 * r * pe).sqrt()) / (2.0 * r);
        let exact = vn * current;
        assert!(
            (m.battery_power(v, u) - exact).abs() < 3.0 * m.resistance_factor() * pe * (exact - pe),
            "{} vs {exact}",
            m.battery_power(v, u)
        );
        // At standstill only the auxiliaries draw (and the battery's resistance on them).
        let idle = m.battery_power(0.0, 0.0);
        assert!(idle >= m.drive.aux_power_w && idle < m.drive.aux_power_w + 1.0);
        // Regen: less comes back than the wheels give.
        let wheel = -m.mass * v;
        let p = m.battery_power(v, -1.0);
        assert!(p < 0.0 && -p < -wheel);
    }

    #[test]
    fn regen_fades_out_at_low_speed_and_is_power_limited_at_high_speed() {
        let m = model(false);
        assert_eq!(m.regen_limit(0.0), 0.0);
        assert_eq!(m.regen_limit(m.drive.regen_cutout_m_s), 0.0);
        let full = m.drive.regen_torque_nm * m.drive.gear_ratio / (m.drive.wheel_radius_m * m.mass);
        let v_corner = m.drive.regen_power_w / (m.mass * full);
        assert!(v_corner > m.drive.regen_full_m_s);
        assert!((m.regen_limit(m.drive.regen_full_m_s) - full).abs() < 1e-12);
        let v = 2.0 * v_corner;
        assert!((m.regen_limit(v) - m.drive.regen_power_w / (m.mass * v)).abs() < 1e-12);
    }

    #[test]
    fn the_fit_recovers_a_loss_model_from_its_own_map() {
        let truth = MotorLoss { k1: 0.8, k2: 2e-3, k3: 0.05, k4: 1e-5, k5: 2e-7 };
        let mut map = MotorMap::default();
        for i in 0..20 {
            for j in 0..21 {
                let (w, t) = (50.0 * i as f64, -300.0 + 30.0 * j as f64);
                map.speed_rad_s.push(w);
                map.torque_nm.push(t);
                map.loss_w.push(truth.power(w, t));
            }
        }
        let f = fit_motor_loss(&map, std::path::Path::new("synthetic")).unwrap();
        assert!(f.rms_error_w < 1e-6 * f.max_loss_w, "{f:?}");
        assert!((f.loss.k3 - truth.k3).abs() < 1e-9 && (f.loss.k1 - truth.k1).abs() < 1e-6);
    }

    #[test]
    fn an_efficiency_column_becomes_the_loss_at_the_mechanical_power() {
        let csv = "speed_rad_s,torque_nm,efficiency\n100,100,0.9\n100,-100,0.9\n0,0,0.8\n1,1,0.5\n2,2,0.5\n3,3,0.5\n4,4,0.5\n5,5,0.5\n";
        let m = MotorMap::from_csv_text(csv, std::path::Path::new("m.csv")).unwrap();
        assert!((m.loss_w[0] - 1e4 * (1.0 / 0.9 - 1.0)).abs() < 1e-9);
        assert!((m.loss_w[1] - 1e4 * 0.1).abs() < 1e-9);
        let e = MotorMap::from_csv_text("speed_rad_s,torque_nm\n1,2\n", std::path::Path::new("m.csv")).unwrap_err();
        assert!(e.to_string().contains("efficiency"), "{e}");
    }
}
