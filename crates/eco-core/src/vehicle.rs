//! Vehicle parameters, presets (sedan, truck) and the road-load resistance.

use serde::{Deserialize, Serialize};

use crate::error::{positive, EcoError, Result};
use crate::fuel::FuelModel;
use crate::problem::VehicleModel;

/// A vehicle: body, rolling resistance, actuator limits and fuel model. SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// Name shown in results.
    pub name: String,
    /// Mass M (kg).
    pub mass: f64,
    /// Frontal area A_v (m^2).
    pub frontal_area: f64,
    /// Air density rho (kg/m^3).
    pub air_density: f64,
    /// Drag coefficient C_d (-).
    pub drag_coefficient: f64,
    /// Rolling-resistance coefficient mu (-).
    pub rolling_resistance: f64,
    /// Gravitational acceleration g (m/s^2).
    pub gravity: f64,
    /// Speed limit v_max (m/s).
    pub v_max: f64,
    /// Traction acceleration limit u_max (m/s^2).
    pub u_max: f64,
    /// Brake deceleration limit b_max (m/s^2).
    pub b_max: f64,
    /// Fuel-rate model.
    pub fuel: FuelModel,
}

impl Vehicle {
    /// The paper's sedan (appendix; v_max 27 m/s as in the authors' code).
    pub fn sedan() -> Self {
        Vehicle {
            name: "sedan".into(),
            mass: 1200.0,
            frontal_area: 2.5,
            air_density: 1.184,
            drag_coefficient: 0.32,
            rolling_resistance: 0.015,
            gravity: 9.81,
            v_max: 27.0,
            u_max: 9.0,
            b_max: 5.0,
            fuel: FuelModel::sedan(),
        }
    }

    /// The paper's truck (appendix, o4 as fitted).
    pub fn truck() -> Self {
        Vehicle {
            name: "truck".into(),
            mass: 4800.0,
            frontal_area: 2.5,
            air_density: 1.184,
            drag_coefficient: 0.6,
            rolling_resistance: 0.006,
            gravity: 9.81,
            v_max: 27.0,
            u_max: 3.0,
            b_max: 5.0,
            fuel: FuelModel::truck(),
        }
    }

    /// A preset by name: `sedan` or `truck`.
    pub fn preset(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "sedan" => Ok(Self::sedan()),
            "truck" => Ok(Self::truck()),
            _ => Err(EcoError::UnknownName { kind: "vehicle", name: name.into(), known: "sedan, truck".into() }),
        }
    }

    /// Checks every parameter; a user-defined vehicle goes through this before use.
    pub fn validate(&self) -> Result<()> {
        positive("vehicle.mass", self.mass)?;
        positive("vehicle.frontal_area", self.frontal_area)?;
        positive("vehicle.air_density", self.air_density)?;
        positive("vehicle.drag_coefficient", self.drag_coefficient)?;
        crate::error::non_negative("vehicle.rolling_resistance", self.rolling_resistance)?;
        positive("vehicle.gravity", self.gravity)?;
        positive("vehicle.v_max", self.v_max)?;
        positive("vehicle.u_max", self.u_max)?;
        positive("vehicle.b_max", self.b_max)?;
        // Then the physical ranges (a 1e-300 kg car "uses" 4e303 L/100km).
        for (name, value) in [
            ("vehicle.mass", self.mass),
            ("vehicle.frontal_area", self.frontal_area),
            ("vehicle.air_density", self.air_density),
            ("vehicle.drag_coefficient", self.drag_coefficient),
            ("vehicle.rolling_resistance", self.rolling_resistance),
            ("vehicle.gravity", self.gravity),
            ("vehicle.v_max", self.v_max),
            ("vehicle.u_max", self.u_max),
            ("vehicle.b_max", self.b_max),
        ] {
            crate::limits::in_vehicle_range(name, value)?;
        }
        self.fuel.validate()
    }

    /// Aerodynamic coefficient k1 = C_d rho A_v / (2 M) (1/m).
    #[inline]
    pub fn k1(&self) -> f64 {
        self.drag_coefficient * self.air_density * self.frontal_area / (2.0 * self.mass)
    }

    /// Rolling coefficient k2 = mu g (m/s^2).
    #[inline]
    pub fn k2(&self) -> f64 {
        self.rolling_resistance * self.gravity
    }

    /// Grade coefficient k3 = g (m/s^2).
    #[inline]
    pub fn k3(&self) -> f64 {
        self.gravity
    }

    /// Resistance acceleration R(v, theta) = k1 v^2 + k2 cos(theta) + k3 sin(theta) (m/s^2).
    #[inline]
    pub fn resistance(&self, v: f64, theta: f64) -> f64 {
        VehicleModel::from(self).resistance(v, theta)
    }

    /// The grade part k2 cos(theta) + k3 sin(theta) of the resistance (m/s^2).
    #[inline]
    pub fn grade_resistance(&self, theta: f64) -> f64 {
        VehicleModel::from(self).grade_resistance(theta)
    }

    /// Traction and brake that realise apparent acceleration `a` at speed `v` on grade
    /// `theta`: u = max(0, a + R), b = max(0, -(a + R)).
    #[inline]
    pub fn actuation(&self, v: f64, a: f64, theta: f64) -> (f64, f64) {
        let need = a + self.resistance(v, theta);
        (need.max(0.0), (-need).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resistance_is_the_sum_of_drag_rolling_and_grade() {
        let t = Vehicle::truck();
        let k1 = 0.6 * 1.184 * 2.5 / (2.0 * 4800.0);
        let r = t.resistance(20.0, 0.03);
        let expected = k1 * 400.0 + 0.006 * 9.81 * 0.03f64.cos() + 9.81 * 0.03f64.sin();
        assert!((r - expected).abs() < 1e-14);
        // Downhill steep enough, the grade pulls: resistance negative.
        assert!(t.resistance(0.0, -0.05) < 0.0);
    }

    #[test]
    fn bad_mass_is_named() {
        let mut v = Vehicle::sedan();
        v.mass = 0.0;
        let e = v.validate().unwrap_err().to_string();
        assert!(e.contains("vehicle.mass"), "{e}");
    }
}
