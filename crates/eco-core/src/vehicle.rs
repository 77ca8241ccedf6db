//! Vehicle parameters, presets (sedan, truck; the battery-electric bev-sedan, bev-van) and
//! the road-load resistance.

use serde::{Deserialize, Serialize};

use crate::error::{positive, EcoError, Result};
use crate::ev::{ElectricDrive, EvModel};
use crate::fuel::FuelModel;
use crate::problem::VehicleModel;

/// The preset names, in the order errors list them.
pub const PRESETS: &str = "sedan, truck, bev-sedan, bev-van";

/// A vehicle: body, rolling resistance, actuator limits and fuel model, or for a
/// battery-electric vehicle its electric powertrain (`electric`). SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// Name shown in results. Default `custom`.
    #[serde(default = "defaults::name")]
    pub name: String,
    /// Mass M (kg).
    pub mass: f64,
    /// Frontal area A_v (m^2).
    pub frontal_area: f64,
    /// Air density rho (kg/m^3). Default 1.184 (sea level, 25 C).
    #[serde(default = "defaults::air_density")]
    pub air_density: f64,
    /// Drag coefficient C_d (-).
    pub drag_coefficient: f64,
    /// Rolling-resistance coefficient mu (-).
    pub rolling_resistance: f64,
    /// Gravitational acceleration g (m/s^2). Default 9.81.
    #[serde(default = "defaults::gravity")]
    pub gravity: f64,
    /// Speed limit v_max (m/s).
    pub v_max: f64,
    /// Traction acceleration limit u_max (m/s^2).
    pub u_max: f64,
    /// Brake deceleration limit b_max (m/s^2). Default 5.
    #[serde(default = "defaults::b_max")]
    pub b_max: f64,
    /// Fuel-rate model (of a combustion vehicle; all zero for a battery-electric one).
    #[serde(default = "FuelModel::none")]
    pub fuel: FuelModel,
    /// The battery-electric powertrain; None: a combustion vehicle (the fuel model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub electric: Option<ElectricDrive>,
}

/// The defaults of a vehicle given without them (a custom vehicle, a JSON file).
mod defaults {
    pub fn name() -> String {
        "custom".into()
    }
    pub fn air_density() -> f64 {
        1.184
    }
    pub fn gravity() -> f64 {
        9.81
    }
    pub fn b_max() -> f64 {
        5.0
    }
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
            electric: None,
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
            electric: None,
        }
    }

    /// A battery-electric sedan: the 2020 Chevrolet Bolt EV, after FASTSim 3's resource and
    /// GM's specification (`data/vehicles/bev_sedan.toml` gives each figure's source).
    pub fn bev_sedan() -> Self {
        Self::shipped(BEV_SEDAN_TOML)
    }

    /// A battery-electric delivery van after the Ford E-Transit (2022), from Ford's
    /// specification and assumed figures (`data/vehicles/bev_van.toml` says which are which).
    pub fn bev_van() -> Self {
        Self::shipped(BEV_VAN_TOML)
    }

    /// A preset shipped as a TOML file of `data/vehicles/` (its figures with their sources).
    fn shipped(toml_text: &str) -> Self {
        toml::from_str(toml_text).expect("the shipped vehicle files parse (tested)")
    }

    /// The electric powertrain with this vehicle's mass, if it is battery-electric.
    pub fn ev_model(&self) -> Option<EvModel> {
        self.electric.map(|drive| EvModel { mass: self.mass, drive })
    }

    /// A preset by name: `sedan`, `truck`, `bev-sedan` or `bev-van`.
    pub fn preset(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "sedan" => Ok(Self::sedan()),
            "truck" => Ok(Self::truck()),
            "bev-sedan" => Ok(Self::bev_sedan()),
            "bev-van" => Ok(Self::bev_van()),
            _ => Err(EcoError::UnknownName { kind: "vehicle", name: name.into(), known: PRESETS.into() }),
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
        self.fuel.validate()?;
        match &self.electric {
            Some(e) => e.validate(self.mass, self.u_max),
            None => Ok(()),
        }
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
    /// `theta`: u = max(0, a + R), b = max(0, -(a + R)); for a battery-electric vehicle u
    /// goes negative down to the regen limit and the friction brake b takes the rest.
    #[inline]
    pub fn actuation(&self, v: f64, a: f64, theta: f64) -> (f64, f64) {
        let need = a + self.resistance(v, theta);
        match self.ev_model() {
            Some(ev) => ev.actuation(v, need),
            None => (need.max(0.0), (-need).max(0.0)),
        }
    }
}

/// The battery-electric presets, as shipped in eco-core.
const BEV_SEDAN_TOML: &str = include_str!("../data/vehicles/bev_sedan.toml");
const BEV_VAN_TOML: &str = include_str!("../data/vehicles/bev_van.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_ev_presets_validate_and_carry_their_published_figures() {
        for (v, mass, power_w, torque_nm, kwh) in [
            (Vehicle::bev_sedan(), 1626.0, 149_140.0, 360.0, 66.0),
            (Vehicle::bev_van(), 3500.0, 198_000.0, 430.0, 68.0),
        ] {
            v.validate().unwrap();
            let drive = v.electric.unwrap();
            assert_eq!((v.mass, drive.motor_power_w, drive.motor_torque_nm), (mass, power_w, torque_nm), "{}", v.name);
            assert_eq!((drive.battery.capacity_kwh, drive.regen_torque_nm), (kwh, torque_nm), "{}", v.name);
            assert_eq!(v.fuel, FuelModel::none(), "{}: no fuel model", v.name);
            assert_eq!(Vehicle::preset(&v.name).unwrap(), v);
        }
    }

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

#[cfg(test)]
mod ev_preset_tests {
    use super::*;
    use crate::ev::{fit_motor_loss, MotorMap};

    fn refit(file: &str) -> crate::ev::MotorLossFit {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/motors").join(file);
        fit_motor_loss(&MotorMap::from_csv(&path).unwrap(), &path).unwrap()
    }

    #[test]
    fn ev_presets_carry_the_loss_fitted_to_their_maps() {
        for (v, file) in
            [(Vehicle::bev_sedan(), "bolt_ev_motor_map.csv"), (Vehicle::bev_van(), "e_transit_motor_map.csv")]
        {
            v.validate().unwrap();
            let fit = refit(file);
            let have = v.electric.unwrap().loss.unwrap();
            // The smooth model rounds off the map's kink at zero power; its error stays
            // within a sixth of the map's largest loss.
            assert!(fit.max_error_w < fit.max_loss_w / 6.0 && fit.rms_error_w < fit.max_loss_w / 20.0, "{fit:?}");
            for (a, b) in have.coefficients().into_iter().zip(fit.loss.coefficients()) {
                assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-9), "{}: {a} vs {b}", v.name);
            }
        }
    }
}
