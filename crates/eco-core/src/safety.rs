//! The terminal safe-stopping condition: at the last stage of a plan the ego must still be
//! able to stop, braking at comfort under the jerk limit, at least d_min behind the point
//! where the leader stops if it brakes from its predicted state at an assumed deceleration.
//! This is the responsibility-sensitive safety distance of Shalev-Shwartz, Shammah and
//! Shashua (2017, "On a formal model of safe and scalable self-driving cars") written as a
//! constraint on the end of the horizon, with the ego's response a jerk-limited ramp.
//!
//! The ego's stop. From speed V and apparent acceleration A (>= -b), the acceleration ramps
//! down at the jerk limit j to -b, taking t1 = (A + b) / j, then stays at -b:
//!
//! ```text
//!   v(t) = V + A t - j t^2 / 2                                   (0 <= t <= t1)
//!   v1   = v(t1) = V + (A^2 - b^2) / (2 j)
//!   x1   = V t1 + A t1^2 / 2 - j t1^3 / 6
//!   D(V, A) = x1 + v1^2 / (2 b)
//! ```
//!
//! with the analytic derivatives
//!
//! ```text
//!   D_V  = t1 + v1 / b              D_A  = (V + A t1 + A v1 / b) / j
//!   D_VV = 1 / b                    D_VA = t1 / b               D_AA = t1^2 / b + v1 / (j b)
//! ```
//!
//! whose Hessian is positive semidefinite (det = v1 / (j b^2) >= 0). Where v1 < 0 the ego stops
//! during the ramp, at t* = (A + w) / j with w = sqrt(A^2 + 2 j V):
//!
//! ```text
//!   D = V t* + A t*^2 / 2 - j t*^3 / 6,   D_V = t*,   D_A = t*^2 / 2,
//!   D_VV = 1 / w,   D_VA = t* / w,   D_AA = t*^2 / w      (rank one: PSD)
//! ```
//!
//! The two pieces meet at v1 = 0 with equal values and gradients, so D is continuously
//! differentiable and convex everywhere (convex along every line: its slope along the line is
//! continuous and grows within each piece). Its Hessian jumps across v1 = 0. Without a jerk
//! limit (j infinite) D = V^2 / (2 b).
//!
//! The leader's stop. From its predicted position SL and speed VL at the last stage, braking
//! at the assumed deceleration b_L: SL + VL^2 / (2 b_L), a constant of the problem.
//!
//! The margin. The ego must stop far enough behind the leader's stop that the band's lower
//! side, SL - (S + t_h V) >= d_min, holds while it brakes: braking at b with r = V^2 / (2 b)
//! still to go and a final distance f, it needs f + V^2 / (2 b) >= d_min + t_h V at every
//! speed V of the stop, whose worst case (V = t_h b) is f >= d_min + b t_h^2 / 2. A stop at
//! d_min alone would make the band infeasible over the last metres of every approach
//! (3.4 m short with b = 3 m/s^2, t_h = 1.5 s).
//!
//! The condition at the last stage N - 1:
//!
//! ```text
//!   S_{N-1} + D(V_{N-1}, A_{N-1}) <= SL_{N-1} + VL_{N-1}^2 / (2 b_L) - d_min - b t_h^2 / 2
//! ```
//!
//! It is softened under the same exact L1 penalty as the band's lower side: the planners
//! share the last stage's slack below d_min between the two rows.

use serde::{Deserialize, Serialize};

use crate::error::{positive, Result};

/// The terminal safe-stopping condition's setting.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TerminalStop {
    /// The deceleration the leader is assumed to brake at from the end of the horizon
    /// (m/s^2, > 0). Default 3, the ego's comfort deceleration: a leader that brakes no harder
    /// than an ACC may never forces it beyond its comfort limits.
    pub leader_decel: f64,
}

impl Default for TerminalStop {
    fn default() -> Self {
        TerminalStop { leader_decel: 3.0 }
    }
}

impl TerminalStop {
    /// Checks that `leader_decel` is finite and > 0.
    ///
    /// Errors: [`EcoError::InvalidParameter`](crate::EcoError::InvalidParameter) naming `leader_decel`.
    pub fn validate(&self) -> Result<()> {
        positive("leader_decel", self.leader_decel)
    }

    /// Where the leader stops from speed `v` at position `s`, braking at `leader_decel`.
    #[inline]
    pub fn leader_stop(&self, s: f64, v: f64) -> f64 {
        s + v.max(0.0).powi(2) / (2.0 * self.leader_decel)
    }
}

/// The jerk at which braking may be released from acceleration `a` at speed `v`: the comfort
/// limit `jerk`, or more where releasing at the comfort limit would not end before the vehicle
/// stops (after emergency braking at low speed: from -5 m/s^2 a release at 1 m/s^3 needs
/// 12.5 m/s of speed). Then 1.1 a^2 / (2 v), so that the release ends just above standstill,
/// and at most what releases it in one step of `dt`.
pub fn release_jerk(jerk: f64, a: f64, v: f64, dt: f64) -> f64 {
    if a >= 0.0 {
        return jerk;
    }
    let needed = if v > 0.0 { 1.1 * a * a / (2.0 * v) } else { f64::INFINITY };
    jerk.max(needed.min(-a / dt))
}

/// The ego's stopping distance D(V, A) and its derivatives (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StoppingDistance {
    /// D (m).
    pub d: f64,
    /// dD/dV (s).
    pub d_v: f64,
    /// dD/dA (s^2).
    pub d_a: f64,
    /// d^2 D / dV^2 (s^2/m).
    pub d_vv: f64,
    /// d^2 D / dV dA (s^3/m).
    pub d_va: f64,
    /// d^2 D / dA^2 (s^4/m).
    pub d_aa: f64,
}

/// The stopping distance from speed `v` and apparent acceleration `a` (>= -`decel`), braking
/// to `-decel` at the jerk limit `jerk` (None: at once) and holding it. `decel` > 0.
pub fn stopping_distance(v: f64, a: f64, decel: f64, jerk: Option<f64>) -> StoppingDistance {
    let b = decel;
    let Some(j) = jerk else {
        return StoppingDistance { d: v * v / (2.0 * b), d_v: v / b, d_vv: 1.0 / b, ..Default::default() };
    };
    let t1 = (a + b) / j;
    let v1 = v + (a * a - b * b) / (2.0 * j);
    if v1 >= 0.0 {
        let x1 = v * t1 + a * t1 * t1 / 2.0 - j * t1 * t1 * t1 / 6.0;
        return StoppingDistance {
            d: x1 + v1 * v1 / (2.0 * b),
            d_v: t1 + v1 / b,
            d_a: (v + a * t1 + a * v1 / b) / j,
            d_vv: 1.0 / b,
            d_va: t1 / b,
            d_aa: t1 * t1 / b + v1 / (j * b),
        };
    }
    // Stopped during the ramp. (w > 0 here but at V = A = 0; the floor keeps the curvature
    // finite there.)
    let w = (a * a + 2.0 * j * v).max(0.0).sqrt();
    let t = ((a + w) / j).max(0.0);
    let wf = w.max(1e-6);
    StoppingDistance {
        d: v * t + a * t * t / 2.0 - j * t * t * t / 6.0,
        d_v: t,
        d_a: t * t / 2.0,
        d_vv: 1.0 / wf,
        d_va: t / wf,
        d_aa: t * t / wf,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stop simulated in small time steps (exact for piecewise-constant jerk up to the
    /// step's round-off).
    fn simulated_stop(v0: f64, a0: f64, b: f64, j: f64) -> f64 {
        let h = 1e-5;
        let (mut v, mut a, mut x) = (v0, a0, 0.0);
        while v > 0.0 {
            let a_next = (a - j * h).max(-b);
            let a_mid = 0.5 * (a + a_next);
            x += v * h + 0.5 * a_mid * h * h;
            v += a_mid * h;
            a = a_next;
        }
        x
    }

    #[test]
    fn the_stopping_distance_is_the_simulated_stop() {
        let (b, j) = (3.0, 1.0);
        // Ramps that end in motion, and stops within the ramp (v1 < 0).
        for &(v, a) in &[
            (27.0, 0.0),
            (20.0, 2.0),
            (10.0, -1.0),
            (30.0, -3.0),
            (5.0, 0.5),
            (0.5, 0.0),
            (2.0, 0.0),
            (4.0, 0.0),
            (1.0, 1.0),
            (1.0, -2.5),
        ] {
            let d = stopping_distance(v, a, b, Some(j)).d;
            let sim = simulated_stop(v, a, b, j);
            assert!((d - sim).abs() < 1e-3, "({v}, {a}): formula {d}, simulated {sim}");
        }
        // 27 m/s at comfort: 3 s of ramp, then 3 m/s^2: about 161 m (and 121.5 m without the ramp).
        assert!((stopping_distance(27.0, 0.0, 3.0, Some(1.0)).d - 160.875).abs() < 1e-9);
        assert!((stopping_distance(27.0, 0.0, 3.0, None).d - 121.5).abs() < 1e-12);
        assert_eq!(stopping_distance(0.0, -1.0, 3.0, Some(1.0)).d, 0.0);
    }

    #[test]
    fn the_two_pieces_meet_with_equal_value_and_slope() {
        let (b, j, a) = (3.0, 1.0, 0.5);
        let v_edge = (b * b - a * a) / (2.0 * j);
        let (lo, hi) =
            (stopping_distance(v_edge - 1e-9, a, b, Some(j)), stopping_distance(v_edge + 1e-9, a, b, Some(j)));
        for (x, y) in [(lo.d, hi.d), (lo.d_v, hi.d_v), (lo.d_a, hi.d_a)] {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1e-5;
        for &(v, a, jerk) in &[
            (25.0, 0.3, Some(1.0)),
            (12.0, -2.0, Some(1.0)),
            (3.0, 1.5, Some(10.0)),
            (1.0, 0.2, Some(1.0)),
            (20.0, 0.0, None),
        ] {
            let b = 3.0;
            let s = stopping_distance(v, a, b, jerk);
            let fv = |dv: f64, da: f64| stopping_distance(v + dv, a + da, b, jerk);
            let cd = |f: &dyn Fn(&StoppingDistance) -> f64, dv: f64, da: f64| {
                (f(&fv(dv, da)) - f(&fv(-dv, -da))) / (2.0 * h)
            };
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-6 * (1.0 + y.abs());
            assert!(close(s.d_v, cd(&|s| s.d, h, 0.0)), "D_V at ({v}, {a})");
            assert!(close(s.d_a, cd(&|s| s.d, 0.0, h)), "D_A at ({v}, {a})");
            assert!(close(s.d_vv, cd(&|s| s.d_v, h, 0.0)), "D_VV at ({v}, {a})");
            assert!(close(s.d_va, cd(&|s| s.d_v, 0.0, h)), "D_VA at ({v}, {a})");
            assert!(close(s.d_va, cd(&|s| s.d_a, h, 0.0)), "D_AV at ({v}, {a})");
            assert!(close(s.d_aa, cd(&|s| s.d_a, 0.0, h)), "D_AA at ({v}, {a})");
        }
    }
}
