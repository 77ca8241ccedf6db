//! The safety scenario library: leader traces built in code, each with what an ACC must do on
//! it. Any planner, the Rust ones or a Python planner through the bindings, can be run on
//! them and checked (`SafetyScenario::failures`).
//!
//! Where the leader brakes within the ego's comfort limits, a run has no emergency step, a
//! distance of at least d_min on every step, and executed jerk and deceleration within the
//! comfort limits. Where it does not, there is no collision, at most one emergency episode
//! (each scenario has one hard stop) and no alternation between the modes.

use crate::cycle::Cycle;
use crate::error::Result;
use crate::simulate::SimResult;

/// Sampling interval of the scenario leaders (s).
const DT: f64 = 0.1;
/// A speed cap above every vehicle's v_max: the leaders are not limited by the ego's.
const V_CAP: f64 = 40.0;

/// One leader trace and its expectation.
#[derive(Debug, Clone)]
pub struct SafetyScenario {
    /// A short label, unique in the library.
    pub name: &'static str,
    /// The leader's speed trace.
    pub cycle: Cycle,
    /// Initial distance to the leader (m); the ego starts at the leader's speed, capped at its
    /// v_max.
    pub d_init: f64,
    /// Whether the leader brakes within the ego's comfort limits (then no emergency braking
    /// is allowed).
    pub within_comfort: bool,
}

/// A leader trace from segments of constant acceleration, (duration s, acceleration m/s²),
/// sampled every 0.1 s from speed `v0` (m/s), the speed floored at 0 and capped at `v_cap`.
pub fn leader_from_segments(name: &str, v0: f64, segments: &[(f64, f64)], v_cap: f64) -> Result<Cycle> {
    let (mut t, mut v) = (0.0, v0);
    let (mut time, mut speed) = (vec![0.0], vec![v0]);
    for &(duration, a) in segments {
        for _ in 0..(duration / DT).round() as usize {
            v = (v + a * DT).clamp(0.0, v_cap);
            t += DT;
            time.push(t);
            speed.push(v);
        }
    }
    Cycle::new(name, time, speed)
}

/// The library: a leader above v_max that then stops gently, braking at the comfort limit
/// from 30 m/s, a cut-in, stop-and-go, and a stop harder than the ego's comfort braking.
pub fn safety_scenarios() -> Vec<SafetyScenario> {
    let scenario =
        |name: &'static str, v0: f64, segments: &[(f64, f64)], d_init: f64, within_comfort: bool| SafetyScenario {
            name,
            cycle: leader_from_segments(name, v0, segments, V_CAP).expect("the library's traces are valid cycles"),
            d_init,
            within_comfort,
        };
    vec![
        // Cruises above the vehicles' v_max (27 m/s), then slows to a stop at 1.5 m/s².
        scenario("above-vmax-then-stop", 25.0, &[(8.0, 1.0), (60.0, 0.0), (22.0, -1.5), (10.0, 0.0)], 60.0, true),
        scenario("comfort-brake-from-30", 30.0, &[(20.0, 0.0), (10.0, -3.0), (10.0, 0.0)], 60.0, true),
        // The moment after a cut-in: a new leader 15 m ahead at the ego's speed.
        scenario("cut-in-15m", 20.0, &[(40.0, 0.0)], 15.0, true),
        scenario(
            "stop-and-go-2",
            0.0,
            &[(7.5, 2.0), (8.0, 0.0), (7.5, -2.0), (5.0, 0.0), (6.0, 2.0), (6.0, 0.0), (6.0, -2.0), (6.0, 0.0)],
            15.0,
            true,
        ),
        scenario("hard-stop-8.5", 20.0, &[(15.0, 0.0), (2.4, -8.5), (12.0, 0.0)], 50.0, false),
    ]
}

/// Changes of a run's emergency flag (entries and exits).
pub fn mode_changes(r: &SimResult) -> usize {
    r.trajectory.emergency.windows(2).filter(|w| w[0] != w[1]).count()
}

impl SafetyScenario {
    /// The scenario's expectations that run `r` breaks, one line each (empty: it passes).
    pub fn failures(&self, r: &SimResult) -> Vec<String> {
        let (e, ctl) = (&r.ego, &r.config.controller);
        let d_min = ctl.band.d_min;
        let mut out = Vec::new();
        let mut expect = |ok: bool, what: String| {
            if !ok {
                out.push(what);
            }
        };
        expect(e.collisions == 0, format!("{} collisions", e.collisions));
        expect(e.planner_failures == 0, format!("{} failed plans", e.planner_failures));
        expect(e.clamped_actions == 0, format!("{} actions beyond the vehicle's limits", e.clamped_actions));
        if self.within_comfort {
            expect(e.emergency_steps == 0, format!("{} emergency steps", e.emergency_steps));
            expect(e.min_gap_m >= d_min - 1e-6, format!("min gap {:.3} m below d_min {d_min} m", e.min_gap_m));
            expect(
                e.comfort_jerk_violations == 0,
                format!("{} steps above the comfort jerk", e.comfort_jerk_violations),
            );
            expect(e.max_jerk_m_s3 <= ctl.jerk_max + 1e-6, format!("jerk {:.3} m/s^3", e.max_jerk_m_s3));
            expect(e.max_decel_m_s2 <= -ctl.a_min + 1e-6, format!("deceleration {:.3} m/s^2", e.max_decel_m_s2));
        } else {
            expect(e.emergency_episodes <= 1, format!("{} emergency episodes", e.emergency_episodes));
            expect(mode_changes(r) <= 2, format!("the mode alternates ({} changes)", mode_changes(r)));
            expect(e.min_gap_m > 0.0, format!("min gap {:.3} m", e.min_gap_m));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_integrate_to_the_hand_computed_speeds() {
        let c = leader_from_segments("t", 2.0, &[(1.0, 1.0), (10.0, -1.0)], 2.5).unwrap();
        let v = &c.speed;
        assert_eq!(v.len(), 111);
        assert!((v[5] - 2.5).abs() < 1e-12, "capped at v_cap: {}", v[5]);
        assert!((v[20] - 1.5).abs() < 1e-9, "{}", v[20]);
        assert_eq!(v[110], 0.0, "floored at zero");
    }

    #[test]
    fn the_library_has_unique_names_and_one_hard_stop() {
        let lib = safety_scenarios();
        let mut names: Vec<_> = lib.iter().map(|s| s.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), lib.len());
        assert_eq!(lib.iter().filter(|s| !s.within_comfort).count(), 1);
    }
}
