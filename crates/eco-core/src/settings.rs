//! Controller settings shared by every planner, and the named presets.
//!
//! Two kinds of presets. The default presets `qp`, `sqp` and `nlp` are the ones a user
//! drives with: their plans carry the jerk limit (what is planned is what is executed) and
//! the terminal safe-stopping condition (`safety`), and `sqp` and `nlp` credit the energy
//! the plan ends with ([`SQP_TERMINAL_COST`]). `ev` is the `sqp` preset's problem with a
//! battery-electric vehicle's energy weight and terminal cost ([`EV_WEIGHTS`],
//! [`EV_TERMINAL_COST`]). `v2v` is the `sqp` preset's problem for a leader that tells the
//! ego its future (vehicle-to-vehicle communication): the perfect-preview forecast and a
//! small speed-tracking weight ([`V2V_WEIGHTS`]). It is non-causal in the closed loop, which
//! reads the recorded leader's future; a host passes the leader's communicated plan as the
//! forecast.
//! The paper presets `paper-qp`,
//! `paper-nlp` and `paper-sqp` are the paper's problems exactly, without either; the
//! reproduction of its Table I uses them.

use serde::{Deserialize, Serialize};

use crate::error::{positive, EcoError, Result};
use crate::forecast::Forecast;
use crate::problem::{GapBand, Weights};
use crate::safety::{stopping_distance, TerminalStop};
use crate::terminal_cost::TerminalCost;

/// Emergency braking: a mode of the closed loop with hysteresis and a jerk limit of its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EmergencySettings {
    /// Jerk limit on the executed acceleration while braking in an emergency (m/s^3).
    /// Default 10. None: no limit.
    pub jerk_max: Option<f64>,
    /// The mode is left only after this many consecutive steps whose comfort plan keeps
    /// d_min. Default 10 (1 s at dt = 0.1 s).
    pub release_steps: usize,
}

impl Default for EmergencySettings {
    fn default() -> Self {
        EmergencySettings { jerk_max: Some(10.0), release_steps: 10 }
    }
}

/// What the closed loop asks of every planner: weights, gap band, comfort limits, and the
/// safety terms of the plan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerSettings {
    /// Objective weights. Default (the `sqp` preset) w1 = 0.1, w2 = 5, w3 = 10; the `qp`
    /// preset 0.1, 2, 0.
    pub weights: Weights,
    /// Gap band, [d_min, d_max] on SL - (S + t_h V) (m). Default 10..110 m, t_h = 1.5 s.
    pub band: GapBand,
    /// Apparent-acceleration comfort floor (m/s^2), < 0. Default -3.
    pub a_min: f64,
    /// Apparent-acceleration comfort ceiling (m/s^2), > 0. Default 2.
    pub a_max: f64,
    /// Jerk limit on the executed acceleration (m/s^3). Default 1.
    pub jerk_max: f64,
    /// The plan itself keeps `jerk_max` (jerk rows from a_prev on). Default presets: true;
    /// paper presets: false.
    #[serde(default)]
    pub plan_jerk: bool,
    /// The terminal safe-stopping condition. Default presets: the default `TerminalStop`;
    /// paper presets: none.
    #[serde(default)]
    pub terminal: Option<TerminalStop>,
    /// Emergency braking beyond the comfort limits. Default [`EmergencySettings::default`].
    #[serde(default)]
    pub emergency: EmergencySettings,
    /// How the leader is predicted over the horizon. Default: constant acceleration (the
    /// paper's; every preset but `v2v`, whose is the perfect preview).
    #[serde(default)]
    pub forecast: Forecast,
    /// The terminal cost on the plan's end state ([`crate::terminal_cost`]). The `sqp` and
    /// `nlp` (and `v2v`) presets: `energy-credit:0.5` ([`SQP_TERMINAL_COST`]); `ev`: `end-speed:10`
    /// ([`EV_TERMINAL_COST`]); the others: none.
    #[serde(default)]
    pub terminal_cost: Option<TerminalCost>,
    /// The forecast fade tau (s), > 0: the speed-tracking weight of the stage at time t
    /// ahead is w1 exp(-t / tau) ([`crate::problem::tracking_weight`]). Default: none (w1 on
    /// every stage; every preset).
    #[serde(default)]
    pub tracking_fade: Option<f64>,
}

/// The `sqp` and `nlp` presets' terminal cost: half the fuel value of the energy the plan
/// ends with, credited. Chosen on the tuning cycles (HWFET, MANHATTAN, NYCC, INDIA_URBAN) among
/// scales 0.25, 0.5 and 1 at H = 5 s (RESULTS.md, "The terminal cost in the SQP"): the full
/// credit overpays for speed that later braking throws away, a quarter leaves the sedan most
/// of its gap.
pub const SQP_TERMINAL_COST: TerminalCost = TerminalCost::EnergyCredit { scale: 0.5 };

/// The `ev` preset's weights: w1 = 0.1, w2 = 5 (the `sqp` preset's) and w3 = 0.05 per kW of
/// battery power. Chosen with [`EV_TERMINAL_COST`] on the tuning cycles (HWFET, MANHATTAN,
/// NYCC, INDIA_URBAN; bev-sedan and bev-van, flat and steep, H = 5 s; checked at H = 10 s)
/// among w3 = 0 to 1, w2 = 2, 5, 10, energy credits at scales 0.5 to 3 and end-speed weights
/// 0.5 to 50, as the largest mean saving against the `qp` preset over both EVs of the
/// settings with which the safety scenario library passes (RESULTS.md, "Weights and a
/// terminal cost for EVs"). A larger w3 buys a lower battery power inside the horizon with a
/// plan that ends slower than the leader and falls behind, which costs after the horizon.
pub const EV_WEIGHTS: Weights = Weights { w1: 0.1, w2: 5.0, w3: 0.05 };

/// The `ev` preset's terminal cost: `end-speed:10`, the plan's end speed drawn to the
/// forecast leader's (which a stopping leader's forecast brings to 0). The energy credit
/// does not serve an EV: at scales up to 1.1 the plans still end slow and use more energy
/// than the QP's, from 1.15 up the credit pays more for the end speed than the battery
/// energy that buys it, and behind a leader stopping at 8.5 m/s^2 the plan then holds its
/// speed into two emergency episodes.
pub const EV_TERMINAL_COST: TerminalCost = TerminalCost::EndSpeed { weight: 10.0 };

/// The `v2v` preset's weights: w1 = 0.001, w2 = 5 and w3 = 10 (the `sqp` preset's but w1).
/// With the leader's future known, tracking its speed only costs fuel: the band keeps the
/// gap. Chosen with perfect preview and the preset's terminal cost at H = 50 s on the tuning
/// cycles (HWFET, MANHATTAN, NYCC, INDIA_URBAN; sedan and truck, flat and steep) among
/// w1 = 0.1, 0.03, 0.01, 0.003 and 0.001, as the smallest mean gap to the clairvoyant bound
/// over both vehicles: +0.73 % (sedan) and +1.26 % (truck) at 0.001, against +1.26 and +1.73 %
/// at the `sqp` preset's 0.1 (RESULTS.md, "V2V preview: the `v2v` preset"). The small
/// weight costs the SQP: at H = 20-50 s up to one plan in 200 (behind a leader that stops
/// within the horizon) ends short of its tolerance, most of them stalled after a few QPs
/// (`SqpSettings::stall_iterations`); none at 5-10 s.
pub const V2V_WEIGHTS: Weights = Weights { w1: 0.001, w2: 5.0, w3: 10.0 };

/// The preset names, default presets first.
pub const PRESET_NAMES: &[&str] = &["qp", "sqp", "nlp", "ev", "v2v", "paper-qp", "paper-nlp", "paper-sqp"];

/// A named preset (see the module docs).
pub fn preset(name: &str) -> Result<ControllerSettings> {
    let band = |d_max| GapBand::new(10.0, d_max, 1.5);
    let qp = Weights { w1: 0.1, w2: 2.0, w3: 0.0 };
    let nlp = Weights { w1: 0.1, w2: 5.0, w3: 10.0 };
    let (weights, band, safe) = match name {
        "qp" => (qp, band(110.0), true),
        "sqp" | "nlp" => (nlp, band(110.0), true),
        "ev" => (EV_WEIGHTS, band(110.0), true),
        "v2v" => (V2V_WEIGHTS, band(110.0), true),
        "paper-qp" => (qp, band(110.0), false),
        "paper-nlp" => (nlp, band(110.0), false),
        "paper-sqp" => (Weights { w1: 0.1, w2: 5.0, w3: 2.0 }, band(210.0), false),
        _ => return Err(EcoError::UnknownName { kind: "preset", name: name.into(), known: PRESET_NAMES.join(", ") }),
    };
    Ok(ControllerSettings {
        weights,
        band,
        a_min: -3.0,
        a_max: 2.0,
        jerk_max: 1.0,
        plan_jerk: safe,
        terminal: safe.then(TerminalStop::default),
        emergency: EmergencySettings::default(),
        forecast: if name == "v2v" { Forecast::Preview } else { Forecast::default() },
        terminal_cost: match name {
            "sqp" | "nlp" | "v2v" => Some(SQP_TERMINAL_COST),
            "ev" => Some(EV_TERMINAL_COST),
            _ => None,
        },
        tracking_fade: None,
    })
}

/// The preset a planner runs with unless told otherwise: its own name where a preset has
/// it (`qp`, `sqp`, `nlp`), else `sqp`. With `paper`, the paper preset of the same problem:
/// `paper-qp` for the QP and `paper-nlp` for the SQP and the NLP, which solve the NLP's
/// problem (the paper's SQP agent's own settings are `paper-sqp`).
pub fn default_preset(planner: &str, paper: bool) -> &'static str {
    match (planner, paper) {
        ("qp", false) => "qp",
        ("nlp", false) => "nlp",
        (_, false) => "sqp",
        ("qp", true) => "paper-qp",
        (_, true) => "paper-nlp",
    }
}

impl Default for ControllerSettings {
    fn default() -> Self {
        preset("sqp").expect("the sqp preset exists")
    }
}

impl ControllerSettings {
    /// Checks every setting: weights finite and >= 0, the band ([`GapBand::validate`]),
    /// a_min < 0 < a_max, the jerk limits finite and > 0, the terminal condition and cost,
    /// the forecast fade (finite and > 0 s).
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [("w1", self.weights.w1), ("w2", self.weights.w2), ("w3", self.weights.w3)] {
            crate::error::non_negative(name, w)?;
        }
        self.band.validate()?;
        if !(self.a_min < 0.0 && self.a_max > 0.0 && self.a_min.is_finite() && self.a_max.is_finite()) {
            return Err(EcoError::param(
                "a_min",
                format!("need a_min < 0 < a_max, got {} and {}", self.a_min, self.a_max),
            ));
        }
        positive("jerk_max", self.jerk_max)?;
        if let Some(t) = &self.terminal {
            t.validate()?;
        }
        if let Some(j) = self.emergency.jerk_max {
            positive("emergency_jerk_max", j)?;
        }
        if let Some(c) = &self.terminal_cost {
            c.validate()?;
        }
        crate::problem::validate_tracking_fade(self.tracking_fade)?;
        self.forecast.validate()
    }

    /// The plan's jerk limit, if the plan carries one.
    pub fn plan_jerk_max(&self) -> Option<f64> {
        self.plan_jerk.then_some(self.jerk_max)
    }

    /// The distance (m) an ego at speed `v` (m/s) and acceleration `a` (m/s^2) needs to stop
    /// under comfort braking as the closed loop executes it: a ramp to `a_min` at `jerk_max`,
    /// then `a_min` to standstill. A host deciding whether to stop for a stop line (a yellow
    /// light) asks this, so that the decision to stop needs no emergency braking.
    pub fn comfort_stopping_distance(&self, v: f64, a: f64) -> f64 {
        stopping_distance(v.max(0.0), a.max(self.a_min), -self.a_min, Some(self.jerk_max)).d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_presets_are_the_default_problems_without_the_safety_terms() {
        for (safe, paper) in [("qp", "paper-qp"), ("sqp", "paper-nlp"), ("nlp", "paper-nlp")] {
            let (s, p) = (preset(safe).unwrap(), preset(paper).unwrap());
            assert_eq!((s.weights, s.band), (p.weights, p.band), "{safe} vs {paper}");
            assert!(s.plan_jerk && s.terminal.is_some(), "{safe}");
            assert!(!p.plan_jerk && p.terminal.is_none(), "{paper}");
        }
        let ps = preset("paper-sqp").unwrap();
        assert_eq!((ps.weights.w3, ps.band.d_max), (2.0, 210.0));
        // `ev` is the `sqp` problem with an EV's energy weight and terminal cost.
        let (ev, sqp) = (preset("ev").unwrap(), preset("sqp").unwrap());
        assert_eq!((ev.weights, ev.terminal_cost), (EV_WEIGHTS, Some(EV_TERMINAL_COST)));
        assert_eq!((ev.band, ev.plan_jerk, ev.terminal), (sqp.band, sqp.plan_jerk, sqp.terminal));
        // `v2v` is the `sqp` problem with perfect preview and its own w1; no other preset
        // reads the leader's future.
        let v2v = preset("v2v").unwrap();
        assert_eq!((v2v.weights, v2v.forecast), (V2V_WEIGHTS, Forecast::Preview));
        assert_eq!((v2v.weights.w2, v2v.weights.w3), (sqp.weights.w2, sqp.weights.w3));
        assert_eq!((v2v.band, v2v.terminal, v2v.terminal_cost), (sqp.band, sqp.terminal, sqp.terminal_cost));
        for name in PRESET_NAMES.iter().filter(|n| **n != "v2v") {
            assert!(preset(name).unwrap().forecast.is_causal(), "{name}");
        }
        for name in PRESET_NAMES {
            preset(name).unwrap().validate().unwrap();
        }
        assert!(matches!(preset("fast"), Err(EcoError::UnknownName { .. })));
    }
}
