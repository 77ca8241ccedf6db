//! The drivetrain and road load the fuel fit needs: gearbox, final drive, wheel, engine speed
//! limits, fuel density, idle fuel rate, vehicle mass and the flat-road resistance
//! u = a + k1 v^2 + k2.
//!
//! TOML file (every key required; units in the key names; see `data/engines/truck_drivetrain.toml`):
//! ```toml
//! gear_ratios = [7.59, 5.06, 3.38, 2.25, 1.5, 1.0, 0.75]
//! final_drive = 3.1
//! transmission_efficiency = 0.92
//! wheel_radius_m = 0.5
//! idle_speed_rad_s = 62.0
//! max_speed_rad_s = 630.0
//! fuel_density_g_per_ml = 0.85
//! idle_fuel_rate_ml_s = 0.058
//! mass_kg = 4800.0
//! k1_per_m = 1.85e-4
//! k2_m_s2 = 0.05886
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, EcoError, Result};
use crate::vehicle::Vehicle;

/// Gearbox, engine limits and road load of one vehicle. SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drivetrain {
    /// Gear ratios i_g (-), lowest gear (largest ratio) first. At least one.
    pub gear_ratios: Vec<f64>,
    /// Final-drive ratio i_f (-).
    pub final_drive: f64,
    /// Transmission efficiency eta (-), in (0, 1]: engine torque = wheel torque / (i_g i_f eta).
    pub transmission_efficiency: f64,
    /// Wheel radius r (m).
    #[serde(rename = "wheel_radius_m")]
    pub wheel_radius: f64,
    /// Lowest engine speed in gear, the idle speed (rad/s).
    #[serde(rename = "idle_speed_rad_s")]
    pub idle_speed: f64,
    /// Highest engine speed (rad/s).
    #[serde(rename = "max_speed_rad_s")]
    pub max_speed: f64,
    /// Fuel density (g/ml); diesel 0.85.
    #[serde(rename = "fuel_density_g_per_ml")]
    pub fuel_density: f64,
    /// Idle fuel rate (ml/s): the floor of the fitted model.
    #[serde(rename = "idle_fuel_rate_ml_s")]
    pub idle_fuel_rate: f64,
    /// Vehicle mass M (kg): traction force = M u.
    #[serde(rename = "mass_kg")]
    pub mass: f64,
    /// Aerodynamic coefficient k1 = C_d rho A_v / (2 M) (1/m).
    #[serde(rename = "k1_per_m")]
    pub k1: f64,
    /// Rolling coefficient k2 = mu g (m/s^2).
    #[serde(rename = "k2_m_s2")]
    pub k2: f64,
}

/// The truck's drivetrain as the TOML file shipped in eco-core (`data/engines/`, with comments
/// that name each key's meaning): a template for another vehicle's.
pub const TRUCK_TOML: &str = include_str!("../../data/engines/truck_drivetrain.toml");

impl Drivetrain {
    /// The paper's 7-speed diesel truck (data/README.md), mass and road load from
    /// [`Vehicle::truck`].
    pub fn truck() -> Self {
        let v = Vehicle::truck();
        Drivetrain {
            gear_ratios: vec![7.59, 5.06, 3.38, 2.25, 1.5, 1.0, 0.75],
            final_drive: 3.1,
            transmission_efficiency: 0.92,
            wheel_radius: 0.5,
            idle_speed: 62.0,
            max_speed: 630.0,
            fuel_density: 0.85,
            idle_fuel_rate: v.fuel.idle_rate,
            mass: v.mass,
            k1: v.k1(),
            k2: v.k2(),
        }
    }

    /// A preset by name: `truck`.
    pub fn preset(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "truck" => Ok(Self::truck()),
            _ => Err(EcoError::UnknownName { kind: "drivetrain", name: name.into(), known: "truck".into() }),
        }
    }

    /// Parses and validates a drivetrain TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self> {
        let d: Drivetrain = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].lines().count().max(1));
            EcoError::data(origin, line, e.message().to_string())
        })?;
        d.validate()?;
        Ok(d)
    }

    /// Reads and validates a drivetrain TOML file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        crate::error::parse_file(path.as_ref(), Self::from_toml_str)
    }

    /// The TOML text of this drivetrain.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a drivetrain serialises to TOML")
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.gear_ratios.is_empty() {
            return Err(EcoError::param("drivetrain.gear_ratios", "no gears: at least one gear ratio is needed"));
        }
        for (k, g) in self.gear_ratios.iter().enumerate() {
            positive(&format!("drivetrain.gear_ratios[{k}]"), *g)?;
        }
        positive("drivetrain.final_drive", self.final_drive)?;
        positive("drivetrain.transmission_efficiency", self.transmission_efficiency)?;
        if self.transmission_efficiency > 1.0 {
            return Err(EcoError::param(
                "drivetrain.transmission_efficiency",
                format!("must be at most 1, got {}", self.transmission_efficiency),
            ));
        }
        positive("drivetrain.wheel_radius", self.wheel_radius)?;
        positive("drivetrain.idle_speed", self.idle_speed)?;
        positive("drivetrain.max_speed", self.max_speed)?;
        if self.max_speed <= self.idle_speed {
            return Err(EcoError::param(
                "drivetrain.max_speed",
                format!("must exceed the idle speed {} rad/s, got {}", self.idle_speed, self.max_speed),
            ));
        }
        positive("drivetrain.fuel_density", self.fuel_density)?;
        non_negative("drivetrain.idle_fuel_rate", self.idle_fuel_rate)?;
        positive("drivetrain.mass", self.mass)?;
        non_negative("drivetrain.k1", self.k1)?;
        non_negative("drivetrain.k2", self.k2)
    }

    /// Overall ratio i_g i_f of gear `g` (0-based).
    #[inline]
    pub fn overall_ratio(&self, g: usize) -> f64 {
        self.gear_ratios[g] * self.final_drive
    }

    /// Traction acceleration on flat road for apparent acceleration `a` at speed `v`:
    /// u = a + k1 v^2 + k2 (m/s^2).
    #[inline]
    pub fn traction(&self, v: f64, a: f64) -> f64 {
        a + self.k1 * v * v + self.k2
    }

    /// Engine speed (rad/s) and torque (N m) in gear `g` (0-based) at vehicle speed `v` (m/s)
    /// and traction acceleration `u` (m/s^2): w = v i_t / r, T = M u r / (i_t eta).
    #[inline]
    pub fn engine_point(&self, g: usize, v: f64, u: f64) -> (f64, f64) {
        let it = self.overall_ratio(g);
        (v * it / self.wheel_radius, self.mass * u * self.wheel_radius / (it * self.transmission_efficiency))
    }

    /// Fuel rate (ml/s) of an engine at `bsfc` (g/kWh) delivering `power` (W).
    #[inline]
    pub fn fuel_rate(&self, bsfc: f64, power: f64) -> f64 {
        bsfc * power / 3.6e6 / self.fuel_density
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_toml_is_the_truck_preset() {
        let d = Drivetrain::from_toml_str(TRUCK_TOML, Path::new("truck_drivetrain.toml")).unwrap();
        let t = Drivetrain::truck();
        assert_eq!(d.gear_ratios, t.gear_ratios);
        assert!((d.k1 - t.k1).abs() < 1e-12 && (d.k2 - t.k2).abs() < 1e-12, "{} {} vs {} {}", d.k1, d.k2, t.k1, t.k2);
        let back = Drivetrain::from_toml_str(&t.to_toml_string(), Path::new("x.toml")).unwrap();
        assert_eq!(back, t);
    }

    #[test]
    fn a_drivetrain_with_no_gears_is_an_error() {
        let mut d = Drivetrain::truck();
        d.gear_ratios.clear();
        let e = d.validate().unwrap_err();
        assert!(matches!(e, EcoError::InvalidParameter { .. }));
        assert!(e.to_string().contains("no gears"), "{e}");
        let text = Drivetrain::truck().to_toml_string().replace("[7.59, 5.06, 3.38, 2.25, 1.5, 1.0, 0.75]", "[]");
        assert!(text.contains("gear_ratios = []"), "{text}");
        let e = Drivetrain::from_toml_str(&text, Path::new("d.toml")).unwrap_err().to_string();
        assert!(e.contains("no gears"), "{e}");
    }

    #[test]
    fn bad_toml_names_the_file_and_field() {
        let text = Drivetrain::truck().to_toml_string().replace("final_drive", "final_drvie");
        let e = Drivetrain::from_toml_str(&text, Path::new("d.toml")).unwrap_err().to_string();
        assert!(e.contains("d.toml") && e.contains("final_drvie"), "{e}");
        let mut d = Drivetrain::truck();
        d.max_speed = 50.0;
        assert!(d.validate().unwrap_err().to_string().contains("drivetrain.max_speed"));
        d = Drivetrain::truck();
        d.gear_ratios[2] = -1.0;
        assert!(d.validate().unwrap_err().to_string().contains("gear_ratios[2]"));
    }
}
