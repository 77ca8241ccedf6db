//! The banded (V, B) Hessian of the SQP models (the speeds and brakes, stage by stage, each
//! coupled to its neighbours only), its positive-definiteness test by a banded LDL^T, and its
//! convexification for the QP steps.

use clarabel::algebra::CscMatrix;

use crate::solver::sqp::StageEval;
use crate::sparse::Triplets;

/// Position of V_i / B_i in the banded (V, B) ordering B_0, V_1, B_1, V_2, ..., V_n.
#[inline]
pub(crate) fn band_v(i: usize) -> usize {
    2 * i - 1
}
#[inline]
pub(crate) fn band_b(i: usize) -> usize {
    2 * i
}

/// A symmetric banded matrix of half-bandwidth 2 (the (V, B) Hessian) and its LDL^T check.
#[derive(Debug, Clone, Default)]
pub(crate) struct Band2 {
    /// h[k] = [H(k,k), H(k,k-1), H(k,k-2)].
    pub h: Vec<[f64; 3]>,
    /// The unmodified Hessian while convexifying (kept to avoid allocating per solve).
    pub base: Vec<[f64; 3]>,
    /// Work for the factorisation: [d_k, L(k,k-1), L(k,k-2)].
    f: Vec<[f64; 3]>,
}

impl Band2 {
    pub fn resize(&mut self, m: usize) {
        self.h.resize(m, [0.0; 3]);
        self.base.resize(m, [0.0; 3]);
        self.f.resize(m, [0.0; 3]);
    }
    pub fn clear(&mut self) {
        self.h.iter_mut().for_each(|x| *x = [0.0; 3]);
    }
    /// Adds `value` at (r, c), |r - c| <= 2 (one triangle only).
    #[inline]
    pub fn add(&mut self, r: usize, c: usize, value: f64) {
        let (hi, lo) = if r >= c { (r, c) } else { (c, r) };
        self.h[hi][hi - lo] += value;
    }
    /// Whether the matrix is positive definite (LDL^T pivots above a relative floor).
    pub fn is_positive_definite(&mut self) -> bool {
        let m = self.h.len();
        for k in 0..m {
            let mut l1 = self.h[k][1];
            let l2 = if k >= 2 { self.h[k][2] / self.f[k - 2][0] } else { 0.0 };
            if k >= 2 {
                // L(k,k-1) d_{k-1} = H(k,k-1) - L(k,k-2) L(k-1,k-2) d_{k-2}
                l1 -= l2 * self.f[k - 1][1] * self.f[k - 2][0];
            }
            let l1 = if k >= 1 { l1 / self.f[k - 1][0] } else { 0.0 };
            let mut d = self.h[k][0];
            if k >= 1 {
                d -= l1 * l1 * self.f[k - 1][0];
            }
            if k >= 2 {
                d -= l2 * l2 * self.f[k - 2][0];
            }
            if d.is_nan() || d <= 1e-9 * (1.0 + self.h[k][0].abs()) {
                return false;
            }
            self.f[k] = [d, l1, l2];
        }
        true
    }

    /// Writes the band into P through its slots.
    pub fn write(&self, slots: &BandSlots, pm: &mut CscMatrix<f64>) {
        for k in 0..self.h.len() {
            for off in 0..3 {
                if let Some(slot) = slots[k][off] {
                    pm.nzval[slot] = self.h[k][off];
                }
            }
        }
    }
}

/// P slots of the (V, B) band: for band position k, the slots of (k,k), (k-1,k), (k-2,k).
pub(crate) type BandSlots = Vec<[Option<usize>; 3]>;

/// Pushes the (V, B) band's pattern for `n` stages into `pt`; `var(k)` is the variable of
/// band position k. Returns the push handles (map them through `to_csc`'s slots).
pub(crate) fn push_band_pattern(pt: &mut Triplets, m: usize, var: impl Fn(usize) -> usize) -> Vec<[Option<usize>; 3]> {
    let is_b = |k: usize| k % 2 == 0;
    let mut handles: Vec<[Option<usize>; 3]> = vec![[None; 3]; m];
    for k in 0..m {
        for off in 0..3 {
            if off > k {
                continue;
            }
            let j = k - off;
            if off == 2 && is_b(k) {
                continue; // B-B pairs never couple
            }
            let (r, c) = (var(j).min(var(k)), var(j).max(var(k)));
            handles[k][off] = Some(pt.push(r, c, 0.0));
        }
    }
    handles
}

/// Band slots from push handles and `to_csc`'s slot map.
pub(crate) fn band_slots(handles: &[[Option<usize>; 3]], slot: &[usize]) -> BandSlots {
    handles.iter().map(|h| [h[0].map(|x| slot[x]), h[1].map(|x| slot[x]), h[2].map(|x| slot[x])]).collect()
}

/// The (V, B) terms of the Lagrangian's Hessian for stages whose objective is
/// w1(i) (V_i - VL_i)^2 + w2 (A_i^2 + B_i^2) + fw(i) F(V_i, U_i), A_i = (V_{i+1} - V_i) / dt,
/// U_i = A_i + B_i + k1 V_i^2 + (grade), with `zu(i)` the net multiplier of the traction rows
/// (upper minus lower) and V_0 fixed. F's curvature in U (an EV's F_uu > 0; the fuel
/// polynomial has none) enters as fw F_uu grad U grad U^T over (V_i, V_{i+1}, B_i).
#[inline]
pub(crate) fn add_band_hessian(
    band: &mut Band2,
    stages: &[StageEval],
    dt: f64,
    k1: f64,
    w1: impl Fn(usize) -> f64,
    w2: f64,
    fw: impl Fn(usize) -> f64,
    zu: impl Fn(usize) -> f64,
) {
    let c2 = 2.0 * w2 / (dt * dt);
    band.clear();
    for (i, e) in stages.iter().enumerate() {
        let vn = band_v(i + 1);
        let bi = band_b(i);
        band.add(vn, vn, c2);
        band.add(bi, bi, 2.0 * w2);
        if i > 0 {
            let w3 = fw(i);
            let vi = band_v(i);
            let pdu = -1.0 / dt + 2.0 * k1 * e.v;
            let h_vv = 2.0 * w1(i)
                + c2
                + w3 * (e.energy.f_vv + 2.0 * e.energy.f_vu * pdu + 2.0 * k1 * e.energy.f_u)
                + 2.0 * k1 * zu(i);
            band.add(vi, vi, h_vv);
            band.add(vi, vn, -c2 + w3 * e.energy.f_vu / dt);
            band.add(vi, bi, w3 * e.energy.f_vu);
        }
        if e.energy.f_uu != 0.0 {
            add_along_traction(band, i, e, dt, k1, fw(i) * e.energy.f_uu);
        }
    }
}

/// Adds c g g^T, g = grad U_i over (V_i, V_{i+1}, B_i) (V_0 is fixed: no V_0 terms).
#[inline]
fn add_along_traction(band: &mut Band2, i: usize, e: &StageEval, dt: f64, k1: f64, c: f64) {
    let (bi, vn) = (band_b(i), band_v(i + 1));
    let gn = 1.0 / dt;
    band.add(vn, vn, c * gn * gn);
    band.add(bi, bi, c);
    band.add(bi, vn, c * gn);
    if i > 0 {
        let vi = band_v(i);
        let gi = -1.0 / dt + 2.0 * k1 * e.v;
        band.add(vi, vi, c * gi * gi);
        band.add(vi, vn, c * gi * gn);
        band.add(vi, bi, c * gi);
    }
}

/// Adds curvature along each stage's active-bound direction (B_i in traction, U_i in
/// braking: where U_i lies closer to its floor than B_i to 0; an EV's floor is its regen
/// limit, whose rows' gradients U's approximates) until the band is positive definite. With `prox`, each attempt also adds
/// curvature along the accelerations (V_{i+1} - V_i)^2, scaled like the fuel's bilinear
/// term, which nothing else bounds when the objective has no acceleration weight. A last
/// resort shifts the diagonal.
pub(crate) fn convexify(
    band: &mut Band2,
    stages: &[StageEval],
    dt: f64,
    k1: f64,
    w1: f64,
    fw: impl Fn(usize) -> f64,
    prox: bool,
) {
    band.base.copy_from_slice(&band.h);
    let floor = 2.0 * w1 + 1e-3;
    for scale in [2.0, 20.0, 200.0, 2000.0] {
        band.h.copy_from_slice(&band.base);
        for (i, e) in stages.iter().enumerate() {
            let w3 = fw(i);
            let delta = scale * (w3 * e.energy.f_vu).powi(2) / floor + 1e-6;
            let bi = band_b(i);
            let vn = band_v(i + 1);
            if prox {
                // rho (V_{i+1} - V_i)^2 with rho just above |fw F_vu| / dt: the fuel's
                // bilinear term is fw F_vu / dt [[-2, 1], [1, 0]] in (V_i, V_{i+1}), which
                // rho [[1, -1], [-1, 1]] turns into rho (V_{i+1}^2 - V_i^2), telescoping to
                // nearly nothing; more would only shorten the steps.
                let rho = (1.0 + 0.05 * scale) * (w3 * e.energy.f_vu).abs() / dt + 1e-6;
                band.add(vn, vn, rho);
                if i > 0 {
                    let vi = band_v(i);
                    band.add(vi, vi, rho);
                    band.add(vi, vn, -rho);
                }
            }
            if e.b <= e.u - e.u_floor {
                band.add(bi, bi, delta);
            } else {
                add_along_traction(band, i, e, dt, k1, delta);
            }
        }
        if band.is_positive_definite() {
            return;
        }
    }
    let mut tau = 1e-3 * (1.0 + band.base.iter().fold(0.0f64, |m, h| m.max(h[0].abs())));
    loop {
        band.h.copy_from_slice(&band.base);
        for k in 0..band.h.len() {
            band.h[k][0] += tau;
        }
        if band.is_positive_definite() || tau > 1e12 {
            return;
        }
        tau *= 10.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_ldl_detects_definiteness() {
        let mut b = Band2::default();
        b.resize(4);
        // Tridiagonal [2 -1; -1 2 -1; ...]: positive definite.
        for k in 0..4 {
            b.add(k, k, 2.0);
            if k > 0 {
                b.add(k, k - 1, -1.0);
            }
        }
        assert!(b.is_positive_definite());
        b.clear();
        for k in 0..4 {
            b.add(k, k, 1.0);
            if k > 1 {
                b.add(k, k - 2, 1.5);
            }
        }
        assert!(!b.is_positive_definite());
    }
}
