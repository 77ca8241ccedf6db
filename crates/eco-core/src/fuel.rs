//! The fitted fuel-rate polynomial F(v, u) (ml/s) and its analytic derivatives.
//!
//! F(v,u) = o0 + o1 v + o2 v^2 + o3 v^3 + o4 v^4 + (c0 + c1 v + c2 v^2) u, with v the speed
//! (m/s) and u the traction acceleration (m/s^2). The simulated (true) rate is floored at the
//! idle rate; the planners optimise the smooth polynomial.

use serde::{Deserialize, Serialize};

use crate::error::{finite, non_negative, EcoError, Result};
use crate::limits::MAX_FUEL_COEFFICIENT;

/// A coefficient of magnitude at most `MAX_FUEL_COEFFICIENT` (coefficients of 1e300 made
/// every fuel figure overflow to null).
fn bounded(name: &str, x: f64) -> Result<()> {
    if x.abs() <= MAX_FUEL_COEFFICIENT {
        Ok(())
    } else {
        Err(EcoError::param(name, format!("|{x}| exceeds {MAX_FUEL_COEFFICIENT} ml/s per unit")))
    }
}

/// Fuel-rate model: polynomial coefficients and the idle floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FuelModel {
    /// Speed polynomial o0..o4 (ml/s, ml/s per (m/s)^k).
    pub o: [f64; 5],
    /// Traction coefficients c0..c2 (ml/s per m/s^2, per (m/s)^k).
    pub c: [f64; 3],
    /// Idle fuel rate (ml/s): the floor of the simulated rate.
    pub idle_rate: f64,
}

/// Gradient (F_v, F_u) of the fuel polynomial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuelGradient {
    /// F_v, the derivative in speed (ml/s per m/s).
    pub dv: f64,
    /// F_u, the derivative in traction acceleration (ml/s per m/s²).
    pub du: f64,
}

/// Hessian of the fuel polynomial; F_uu is identically zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuelHessian {
    /// F_vv (ml/s per (m/s)²).
    pub vv: f64,
    /// F_vu (ml/s per m/s per m/s²).
    pub vu: f64,
    /// F_uu: always 0, as F is linear in u.
    pub uu: f64,
}

impl FuelModel {
    /// Checks that every coefficient is finite and the idle rate is >= 0.
    pub fn validate(&self) -> Result<()> {
        let names = (0..5).map(|k| format!("fuel.o{k}")).chain((0..3).map(|k| format!("fuel.c{k}")));
        for (name, x) in names.zip(self.o.iter().chain(&self.c)) {
            finite(&name, *x)?;
            bounded(&name, *x)?;
        }
        non_negative("fuel.idle_rate", self.idle_rate)?;
        bounded("fuel.idle_rate", self.idle_rate)
    }

    /// The smooth polynomial F(v, u) (ml/s).
    #[inline]
    pub fn rate(&self, v: f64, u: f64) -> f64 {
        let [o0, o1, o2, o3, o4] = self.o;
        let [c0, c1, c2] = self.c;
        o0 + v * (o1 + v * (o2 + v * (o3 + v * o4))) + (c0 + v * (c1 + v * c2)) * u
    }

    /// The simulated rate max(F, idle) (ml/s).
    #[inline]
    pub fn floored_rate(&self, v: f64, u: f64) -> f64 {
        self.rate(v, u).max(self.idle_rate)
    }

    /// (F_v, F_u).
    #[inline]
    pub fn gradient(&self, v: f64, u: f64) -> FuelGradient {
        let [_, o1, o2, o3, o4] = self.o;
        let [c0, c1, c2] = self.c;
        FuelGradient {
            dv: o1 + v * (2.0 * o2 + v * (3.0 * o3 + v * 4.0 * o4)) + (c1 + 2.0 * c2 * v) * u,
            du: c0 + v * (c1 + v * c2),
        }
    }

    /// (F_vv, F_vu, F_uu).
    #[inline]
    pub fn hessian(&self, v: f64, u: f64) -> FuelHessian {
        let [_, _, o2, o3, o4] = self.o;
        let [_, c1, c2] = self.c;
        FuelHessian { vv: 2.0 * o2 + v * (6.0 * o3 + v * 12.0 * o4) + 2.0 * c2 * u, vu: c1 + 2.0 * c2 * v, uu: 0.0 }
    }

    /// No fuel at all: the fuel model of a battery-electric vehicle.
    pub fn none() -> Self {
        FuelModel { o: [0.0; 5], c: [0.0; 3], idle_rate: 0.0 }
    }

    /// Sedan coefficients of the paper's appendix.
    pub fn sedan() -> Self {
        FuelModel {
            o: [1.46269884e-1, 1.02544085e-2, -9.2819697e-4, 2.154232e-5, -4.242666666666667e-7],
            c: [0.07224, 0.09681, 0.001075],
            idle_rate: 0.052,
        }
    }

    /// Truck coefficients as fitted by the authors' code (the appendix misprints o4, see
    /// data/README.md: it repeats c2).
    pub fn truck() -> Self {
        FuelModel {
            o: [3.35052784e-1, 9.09017093e-3, 3.75745106e-8, 3.49357492e-8, 6.97402869e-8],
            c: [1.65498859e-1, 3.60700787e-1, 2.42297665e-4],
            idle_rate: 0.058,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn central(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    proptest! {
        #[test]
        fn gradient_matches_central_differences(v in 0.0f64..35.0, u in -1.0f64..9.0, truck in any::<bool>()) {
            let m = if truck { FuelModel::truck() } else { FuelModel::sedan() };
            let g = m.gradient(v, u);
            let h = 1e-5;
            let dv = central(|x| m.rate(x, u), v, h);
            let du = central(|x| m.rate(v, x), u, h);
            prop_assert!((g.dv - dv).abs() <= 1e-6 * (1.0 + dv.abs()), "dv {} vs {}", g.dv, dv);
            prop_assert!((g.du - du).abs() <= 1e-6 * (1.0 + du.abs()), "du {} vs {}", g.du, du);
        }

        #[test]
        fn hessian_matches_central_differences(v in 0.0f64..35.0, u in -1.0f64..9.0, truck in any::<bool>()) {
            let m = if truck { FuelModel::truck() } else { FuelModel::sedan() };
            let hs = m.hessian(v, u);
            let h = 1e-4;
            let vv = central(|x| m.gradient(x, u).dv, v, h);
            let vu = central(|x| m.gradient(v, x).dv, u, h);
            let uv = central(|x| m.gradient(x, u).du, v, h);
            let uu = central(|x| m.gradient(v, x).du, u, h);
            prop_assert!((hs.vv - vv).abs() <= 1e-6 * (1.0 + vv.abs()));
            prop_assert!((hs.vu - vu).abs() <= 1e-6 * (1.0 + vu.abs()));
            prop_assert!((hs.vu - uv).abs() <= 1e-6 * (1.0 + uv.abs()), "symmetry");
            prop_assert!((hs.uu - uu).abs() <= 1e-9);
        }
    }

    #[test]
    fn floor_applies_where_the_sedan_polynomial_goes_negative() {
        let m = FuelModel::sedan();
        // data/README.md: the sedan polynomial goes negative at high speed with u = 0.
        assert!(m.rate(35.0, 0.0) < 0.0);
        assert_eq!(m.floored_rate(35.0, 0.0), 0.052);
        assert!(m.floored_rate(15.0, 0.5) > 0.052);
    }
}
