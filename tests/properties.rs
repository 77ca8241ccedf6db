//! Property tests of the input parsers and the closed loop: whatever the text or the small
//! valid scenario, no panic, and every successful result is finite. Fixed seeds and a few
//! dozen cases each, so that CI runs the same cases in a few seconds.

use std::path::Path;

use eco_core::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config(cases: u32) -> Config {
    Config { cases, rng_seed: RngSeed::Fixed(25), failure_persistence: None, ..Config::default() }
}

/// CSV-like text from the pieces a table file is made of (and some it should not hold).
fn table_text(headers: &'static [&'static str]) -> impl Strategy<Value = String> {
    let field = prop_oneof![
        (-1e3f64..1e3).prop_map(|x| format!("{x}")),
        (0u32..2000).prop_map(|x| x.to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("1e300".to_string()),
        Just("-0".to_string()),
        Just(String::new()),
        Just("x".to_string()),
        Just("\"1\"".to_string()),
    ];
    let header = proptest::sample::subsequence(headers.to_vec(), 0..=headers.len()).prop_map(|h| h.join(","));
    let row = proptest::collection::vec(field, 0..4).prop_map(|f| f.join(","));
    (header, proptest::collection::vec(row, 0..12)).prop_map(|(h, rows)| {
        let mut t = h;
        for r in rows {
            t.push('\n');
            t.push_str(&r);
        }
        t
    })
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn cycle_csv_never_panics(text in table_text(&["time_s", "speed_mph", "speed_m_s", "other"])) {
        if let Ok(c) = Cycle::from_csv_text("p", &text, "p.csv") {
            prop_assert!(c.time.len() >= 2);
            prop_assert!(c.time.windows(2).all(|w| w[1] > w[0]));
            prop_assert!(c.speed.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
    }

    #[test]
    fn road_csv_never_panics(text in table_text(&["distance_m", "grade_rad", "elevation_m", "other"])) {
        if let Ok(r) = Road::from_csv_text("p", &text, "p.csv") {
            for s in [-10.0, 0.0, 5.0, 1e4] {
                prop_assert!(r.grade(s).is_finite() && r.grade(s).abs() < 1.0);
                prop_assert!(r.elevation(s).is_finite());
            }
        }
    }

    #[test]
    fn fuel_model_json_never_panics(
        o in proptest::collection::vec(prop_oneof![-2e3f64..2e3, Just(1e300), Just(-1e300)], 0..7),
        c in proptest::collection::vec(-2e3f64..2e3, 0..5),
        idle in prop_oneof![Just("0.05".to_string()), Just("true".to_string()), Just("-1".to_string()),
                            Just("\"a\"".to_string()), (0f64..2e3).prop_map(|x| x.to_string())],
        junk in proptest::option::of("[\\[\\]{},:0-9a-z\" ]{0,12}"),
    ) {
        let list = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(",");
        let text = format!("{{\"o\": [{}], \"c\": [{}], \"idle_rate\": {idle}{}}}", list(&o), list(&c),
                           junk.map(|j| format!(", {j}")).unwrap_or_default());
        if let Ok(m) = FuelModel::from_json_str(&text, Path::new("m.json")) {
            prop_assert!(m.validate().is_ok());
            prop_assert!(m.floored_rate(150.0, 50.0).is_finite());
        }
    }

    #[test]
    fn vehicle_json_never_panics(
        key in proptest::sample::select(vec!["mass", "v_max", "u_max", "b_max", "gravity", "name", "fuel"]),
        value in prop_oneof![Just("true".to_string()), Just("null".to_string()), Just("\"x\"".to_string()),
                             Just("1e300".to_string()), Just("[]".to_string()), (-1e6f64..1e6).prop_map(|x| x.to_string())],
    ) {
        let mut json = serde_json::to_value(Vehicle::truck()).unwrap();
        json[key] = serde_json::from_str(&value).unwrap();
        if let Ok(v) = serde_json::from_value::<Vehicle>(json) {
            if v.validate().is_ok() {
                prop_assert!(v.resistance(v.v_max, 0.5).is_finite() && v.k1() > 0.0);
            }
        }
    }
}

/// A small valid scenario: a preset vehicle scaled within its ranges, a short cycle, a
/// gentle road, a short horizon.
#[derive(Debug, Clone)]
struct Scenario {
    truck: bool,
    mass_scale: f64,
    speeds: Vec<f64>,
    road: (f64, f64, f64),
    planner: &'static str,
    horizon: f64,
    d_init: f64,
    slope_prediction: bool,
}

fn scenario() -> impl Strategy<Value = Scenario> {
    (
        any::<bool>(),
        0.5f64..2.0,
        proptest::collection::vec(0f64..26.0, 2..6),
        (-0.03f64..0.03, 0f64..0.05, 200f64..3000.0),
        proptest::sample::select(vec!["qp", "sqp"]),
        0.3f64..3.0,
        10f64..120.0,
        any::<bool>(),
    )
        .prop_map(|(truck, mass_scale, speeds, road, planner, horizon, d_init, slope_prediction)| Scenario {
            truck,
            mass_scale,
            speeds,
            road,
            planner,
            horizon,
            d_init,
            slope_prediction,
        })
}

proptest! {
    #![proptest_config(config(24))]

    #[test]
    fn simulate_on_small_valid_scenarios_is_finite(sc in scenario()) {
        let mut v = if sc.truck { Vehicle::truck() } else { Vehicle::sedan() };
        v.mass *= sc.mass_scale;
        let n = sc.speeds.len();
        let time: Vec<f64> = (0..n).map(|i| 3.0 * i as f64).collect();
        let cycle = Cycle::new("random", time, sc.speeds.clone()).unwrap();
        let road = Road::sines("random", sc.road.0, vec![sc.road.1], vec![sc.road.2]).unwrap();
        let cfg = SimConfig {
            horizon: sc.horizon,
            d_init: sc.d_init,
            slope_prediction: sc.slope_prediction,
            window: None,
            ..Default::default()
        };
        let mut p = planner::by_name(sc.planner).unwrap();
        match simulate(&v, &road, &cycle, &cfg, p.as_mut()) {
            Ok(r) => {
                let t = &r.trajectory;
                for (name, x) in [("s", &t.s), ("v", &t.v), ("a", &t.a), ("u", &t.u), ("b", &t.b),
                                  ("fuel_rate", &t.fuel_rate), ("gap", &t.gap)] {
                    prop_assert!(x.iter().all(|y| y.is_finite()), "{name} holds a non-finite value");
                }
                prop_assert!(t.v.iter().all(|&y| y >= 0.0 && y <= v.v_max + 1e-9));
                let e = &r.ego;
                for x in [e.travel.distance_m, e.travel.fuel_ml, e.travel.l_per_100km, e.travel.mean_speed_m_s, e.improvement_pct, e.min_gap_m,
                          r.leader.travel.l_per_100km] {
                    prop_assert!(x.is_finite());
                }
            }
            // The only refusal of a valid scenario: a leader that never moves has no L/100km.
            Err(EcoError::InvalidParameter { name, reason }) => {
                prop_assert_eq!(name.as_str(), "window", "{}", reason);
                prop_assert!(reason.contains("does not move"), "{}", reason);
            }
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}
