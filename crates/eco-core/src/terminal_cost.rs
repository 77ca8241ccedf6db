//! The terminal cost: what the horizon problem charges (or credits) for the state the plan
//! ends in, an approximation of the cost-to-go beyond the horizon that a receding horizon
//! does not see.
//!
//! It is a function T(s_N, v_N) of the end state after the last stage, s_N = S_{N-1} +
//! V_{N-1} dt + A_{N-1} dt^2 / 2 and v_N = V_{N-1} + A_{N-1} dt, added to the horizon
//! objective. Every kind is linear in s_N and at most quadratic in v_N, so that it adds to the
//! SQP's (V, B) Hessian and nothing else. The NLP reference (`nlp.py`) writes the same
//! expressions in CasADi.
//!
//! Units: the objective sums fuel *rates* over the stages (w3 F_i, ml/s), so an amount of
//! fuel E (ml) is worth w3 E / dt in it (and a battery-electric vehicle's energy E (kJ),
//! whose rate is the battery power in kW, the same).

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{EcoError, Result};
use crate::problem::HorizonProblem;

/// The terminal-cost names, for messages and help texts.
pub const TERMINAL_COST_NAMES: &[&str] = &["none", "energy-credit[:SCALE]", "end-speed:WEIGHT"];

/// A terminal cost on the end state of the horizon (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum TerminalCost {
    /// The fuel value of the energy the ego carries at the horizon's end, credited:
    ///
    ///   T = -scale w3 / dt * c1 * (v_N^2 / 2 + k3 sin(G_{N-1}) (s_N - s0)),
    ///
    /// with c1 the fuel model's traction coefficient (ml per J/kg: F's fuel per unit traction
    /// work u v at any speed; for a battery-electric vehicle M / 1000, kJ per J/kg: the wheel
    /// work, [`crate::problem::VehicleModel::traction_work_value`]) and k3 = g. A plan that
    /// ends slow (or low) has to buy that energy back after the horizon (an EV that regenerates
    /// it within the horizon is credited for it there); at scale 1 the credit repays it at
    /// c1, at 0 it is off. It scales with w3, so it is nothing to an energy-blind objective
    /// (w3 = 0).
    EnergyCredit {
        /// Share of the energy's fuel value credited, >= 0 (1: all of it).
        scale: f64,
    },
    /// A quadratic around the forecast's end speed: T = weight (v_N - VL_{N-1})^2.
    EndSpeed {
        /// Weight per (m/s)^2, >= 0 (on the scale of w1, which weighs each stage).
        weight: f64,
    },
}

/// The value of a terminal cost at an end state and its derivatives in (s_N, v_N). The cost
/// is linear in s_N, so d2T/ds2 and d2T/(ds dv) are 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TerminalValue {
    /// T (objective units).
    pub value: f64,
    /// dT/ds_N (per m).
    pub d_s: f64,
    /// dT/dv_N (per m/s).
    pub d_v: f64,
    /// d2T/dv_N^2 (per (m/s)^2).
    pub d_vv: f64,
}

impl TerminalCost {
    /// The cost's name as `FromStr` reads it.
    pub fn label(&self) -> String {
        match self {
            TerminalCost::EnergyCredit { scale } => format!("energy-credit:{scale}"),
            TerminalCost::EndSpeed { weight } => format!("end-speed:{weight}"),
        }
    }

    /// Checks the parameter: finite and >= 0.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming `terminal_cost`.
    pub fn validate(&self) -> Result<()> {
        let (what, x) = match self {
            TerminalCost::EnergyCredit { scale } => ("energy-credit's scale", *scale),
            TerminalCost::EndSpeed { weight } => ("end-speed's weight", *weight),
        };
        if x.is_finite() && x >= 0.0 {
            Ok(())
        } else {
            Err(EcoError::param("terminal_cost", format!("{what} must be finite and >= 0, got {x}")))
        }
    }

    /// T and its derivatives at the end state (s_end, v_end) of problem `p`.
    pub fn evaluate(&self, p: &HorizonProblem, s_end: f64, v_end: f64) -> TerminalValue {
        let last = p.stages() - 1;
        match *self {
            TerminalCost::EnergyCredit { scale } => {
                let k = scale * p.weights.w3 / p.dt * p.vehicle.traction_work_value();
                let climb = p.vehicle.k3 * p.grade[last].sin();
                TerminalValue {
                    value: -k * (0.5 * v_end * v_end + climb * (s_end - p.s0)),
                    d_s: -k * climb,
                    d_v: -k * v_end,
                    d_vv: -k,
                }
            }
            TerminalCost::EndSpeed { weight } => {
                let dv = v_end - p.leader_v[last];
                TerminalValue { value: weight * dv * dv, d_s: 0.0, d_v: 2.0 * weight * dv, d_vv: 2.0 * weight }
            }
        }
    }
}

impl FromStr for TerminalCost {
    type Err = EcoError;

    /// `energy-credit[:SCALE]` (default scale 1) or `end-speed:WEIGHT`. (`none` is no terminal
    /// cost: the callers map it to `None`.)
    fn from_str(text: &str) -> Result<Self> {
        let cost = match crate::error::name_and_number("terminal_cost", text)? {
            ("energy-credit", scale) => TerminalCost::EnergyCredit { scale: scale.unwrap_or(1.0) },
            ("end-speed", Some(weight)) => TerminalCost::EndSpeed { weight },
            _ => {
                return Err(EcoError::UnknownName {
                    kind: "terminal cost",
                    name: text.into(),
                    known: TERMINAL_COST_NAMES.join(", "),
                })
            }
        };
        cost.validate()?;
        Ok(cost)
    }
}

/// Parses a terminal-cost name, `none` giving no terminal cost.
pub fn parse_terminal_cost(text: &str) -> Result<Option<TerminalCost>> {
    if text == "none" {
        Ok(None)
    } else {
        text.parse().map(Some)
    }
}

/// The label of an optional terminal cost (`none` for none).
pub fn terminal_cost_label(cost: &Option<TerminalCost>) -> String {
    cost.as_ref().map_or_else(|| "none".into(), TerminalCost::label)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{GapBand, VehicleModel, Weights};
    use crate::vehicle::Vehicle;
    use proptest::prelude::*;

    fn problem(grade: f64, leader_v: f64) -> HorizonProblem {
        let n = 50;
        HorizonProblem {
            dt: 0.1,
            s0: 120.0,
            v0: 15.0,
            a_prev: 0.0,
            leader_s: (0..n).map(|i| 180.0 + 1.5 * i as f64).collect(),
            leader_v: vec![leader_v; n],
            grade: vec![grade; n],
            weights: Weights { w1: 0.1, w2: 5.0, w3: 10.0 },
            band: GapBand::new(10.0, 110.0, 1.5),
            a_min: -3.0,
            a_max: 2.0,
            vehicle: VehicleModel::from(&Vehicle::truck()),
            jerk_max: None,
            terminal: None,
            terminal_cost: None,
            tracking_fade: None,
        }
    }

    fn central(f: impl Fn(f64) -> f64, x: f64) -> f64 {
        let h = 1e-4 * (1.0 + x.abs());
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    proptest! {
        #[test]
        fn derivatives_match_central_differences(
            s in 100.0..400.0f64, v in 0.0..35.0f64, grade in -0.08..0.08f64, vl in 0.0..30.0f64,
            scale in 0.0..2.0f64, weight in 0.0..5.0f64,
        ) {
            let p = problem(grade, vl);
            for cost in [TerminalCost::EnergyCredit { scale }, TerminalCost::EndSpeed { weight }] {
                let t = cost.evaluate(&p, s, v);
                let tol = |x: f64| 1e-6 * (1.0 + x.abs());
                let ds = central(|x| cost.evaluate(&p, x, v).value, s);
                let dv = central(|x| cost.evaluate(&p, s, x).value, v);
                let dvv = central(|x| cost.evaluate(&p, s, x).d_v, v);
                let dsv = central(|x| cost.evaluate(&p, x, v).d_v, s);
                let dss = central(|x| cost.evaluate(&p, x, v).d_s, s);
                prop_assert!((t.d_s - ds).abs() <= tol(ds), "{cost:?} d_s {} vs {ds}", t.d_s);
                prop_assert!((t.d_v - dv).abs() <= tol(dv), "{cost:?} d_v {} vs {dv}", t.d_v);
                prop_assert!((t.d_vv - dvv).abs() <= tol(dvv), "{cost:?} d_vv {} vs {dvv}", t.d_vv);
                // Linear in s: no curvature along s, none across.
                prop_assert!(dsv.abs() <= 1e-6 && dss.abs() <= 1e-6, "{cost:?} {dsv} {dss}");
            }
        }
    }

    #[test]
    fn the_energy_credit_is_the_fuel_value_of_kinetic_and_potential_energy() {
        // Truck c1 = 0.3607 ml per J/kg; w3 = 10, dt = 0.1: 1 ml is worth 100 in the objective.
        let grade = 0.02_f64;
        let p = problem(grade, 20.0);
        let (s_end, v_end) = (p.s0 + 100.0, 20.0);
        let kinetic = 0.5 * 20.0 * 20.0; // J/kg
        let potential = 9.81 * grade.sin() * 100.0; // J/kg over the 100 m climbed on the last grade
        let fuel_ml = 0.360700787 * (kinetic + potential);
        let t = TerminalCost::EnergyCredit { scale: 0.5 }.evaluate(&p, s_end, v_end);
        assert!((t.value - (-0.5 * 100.0 * fuel_ml)).abs() < 1e-9 * fuel_ml, "{}", t.value);
        // No credit without fuel in the objective.
        let mut blind = p.clone();
        blind.weights.w3 = 0.0;
        assert_eq!(TerminalCost::EnergyCredit { scale: 1.0 }.evaluate(&blind, s_end, v_end).value, 0.0);
    }

    #[test]
    fn an_evs_energy_credit_is_the_wheel_work_in_kj() {
        // bev-sedan, 1626 kg; w3 = 0.3 per kW, dt = 0.1: 1 kJ is worth 3 in the objective.
        let grade = 0.02_f64;
        let mut p = problem(grade, 20.0);
        p.vehicle = VehicleModel::from(&Vehicle::bev_sedan());
        p.weights.w3 = 0.3;
        let (s_end, v_end) = (p.s0 + 100.0, 20.0);
        let work_kj = 1626.0 * (0.5 * 20.0 * 20.0 + 9.81 * grade.sin() * 100.0) / 1e3;
        let t = TerminalCost::EnergyCredit { scale: 1.0 }.evaluate(&p, s_end, v_end);
        assert!((t.value - (-3.0 * work_kj)).abs() < 1e-9 * work_kj, "{} vs {}", t.value, -3.0 * work_kj);
    }

    #[test]
    fn names_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_terminal_cost("none").unwrap(), None);
        assert_eq!(parse_terminal_cost("energy-credit").unwrap(), Some(TerminalCost::EnergyCredit { scale: 1.0 }));
        let c = parse_terminal_cost("end-speed:0.5").unwrap();
        assert_eq!(c, Some(TerminalCost::EndSpeed { weight: 0.5 }));
        assert_eq!(terminal_cost_label(&c), "end-speed:0.5");
        assert_eq!(terminal_cost_label(&None), "none");
        assert!(matches!(parse_terminal_cost("cost-to-go"), Err(EcoError::UnknownName { .. })));
        assert!(matches!(parse_terminal_cost("end-speed"), Err(EcoError::UnknownName { .. })));
        for bad in ["energy-credit:-1", "energy-credit:x", "end-speed:nan"] {
            assert!(matches!(parse_terminal_cost(bad), Err(EcoError::InvalidParameter { .. })), "{bad}");
        }
    }
}
