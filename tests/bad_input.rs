//! Bad input gets a typed `EcoError` naming the file and line, or the parameter; never a
//! panic. Files are written to a per-process temporary folder.

use std::path::{Path, PathBuf};

use eco_core::*;

/// A temporary file with `text`, removed when dropped.
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, text: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("ecotraj-bad-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        TempFile(path)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Asserts an `InvalidData` error for `file` at `line`, whose message names both and holds
/// every one of `words`.
#[track_caller]
fn assert_data_error(e: EcoError, file: &Path, line: Option<usize>, words: &[&str]) {
    let msg = e.to_string();
    match &e {
        EcoError::InvalidData { path, line: l, .. } => {
            assert_eq!(path, file, "{msg}");
            assert_eq!(*l, line, "{msg}");
        }
        other => panic!("expected InvalidData, got {other:?}"),
    }
    assert!(msg.contains(&file.display().to_string()), "the message does not name the file: {msg}");
    if let Some(l) = line {
        assert!(msg.contains(&format!("line {l}")), "the message does not name line {l}: {msg}");
    }
    for w in words {
        assert!(msg.contains(w), "`{w}` missing from: {msg}");
    }
}

/// Asserts an `InvalidParameter` error naming `param` (in the variant and the message).
#[track_caller]
fn assert_param_error(e: EcoError, param: &str, words: &[&str]) {
    let msg = e.to_string();
    match &e {
        EcoError::InvalidParameter { name, .. } => assert_eq!(name, param, "{msg}"),
        other => panic!("expected InvalidParameter `{param}`, got {other:?}"),
    }
    assert!(msg.contains(&format!("`{param}`")), "the message does not name `{param}`: {msg}");
    for w in words {
        assert!(msg.contains(w), "`{w}` missing from: {msg}");
    }
}

fn cycle_file(name: &str, text: &str) -> (TempFile, EcoError) {
    let f = TempFile::new(name, text);
    let e = Cycle::from_csv(f.path()).expect_err("bad cycle accepted");
    (f, e)
}

// --- cycle CSV ---------------------------------------------------------------------------

#[test]
fn cycle_missing_speed_column() {
    let (f, e) = cycle_file("no_speed.csv", "time_s,velocity\n0,0\n1,5\n");
    assert_data_error(e, f.path(), Some(1), &["missing column", "speed_m_s", "speed_mph"]);
}

#[test]
fn cycle_missing_time_column() {
    let (f, e) = cycle_file("no_time.csv", "t,speed_mph\n0,0\n1,5\n");
    assert_data_error(e, f.path(), Some(1), &["missing column", "time_s"]);
}

#[test]
fn cycle_nan_speed() {
    let (f, e) = cycle_file("nan.csv", "time_s,speed_mph\n0,0\n1,NaN\n2,3\n");
    assert_data_error(e, f.path(), Some(3), &["speed_mph", "not finite"]);
}

#[test]
fn cycle_infinite_time() {
    let (f, e) = cycle_file("inf.csv", "time_s,speed_m_s\n0,0\ninf,1\n");
    assert_data_error(e, f.path(), Some(3), &["time_s", "not finite"]);
}

#[test]
fn cycle_negative_speed() {
    let (f, e) = cycle_file("negative.csv", "time_s,speed_m_s\n0,0\n1,2\n2,-0.5\n3,1\n");
    assert_data_error(e, f.path(), Some(4), &["negative speed"]);
}

#[test]
fn cycle_non_increasing_time() {
    let (f, e) = cycle_file("repeat.csv", "time_s,speed_mph\n0,0\n1,2\n1,3\n2,4\n");
    assert_data_error(e, f.path(), Some(4), &["time_s", "increase"]);
    let (f, e) = cycle_file("backwards.csv", "time_s,speed_mph\n0,0\n2,2\n1,3\n");
    assert_data_error(e, f.path(), Some(4), &["time_s", "increase"]);
}

#[test]
fn cycle_text_in_a_number_field() {
    let (f, e) = cycle_file("text.csv", "time_s,speed_mph\n0,0\n1,fast\n");
    assert_data_error(e, f.path(), Some(3), &["speed_mph", "not a number", "fast"]);
}

#[test]
fn cycle_not_a_csv_at_all() {
    let (f, e) = cycle_file("prose.csv", "This is not a driving cycle.\nJust words.\n");
    assert_data_error(e, f.path(), Some(1), &["missing column", "time_s"]);
}

#[test]
fn cycle_with_no_rows() {
    let (f, e) = cycle_file("header_only.csv", "time_s,speed_mph\n");
    assert_data_error(e, f.path(), None, &["no data rows"]);
    let (f, e) = cycle_file("empty.csv", "");
    // An empty file has no header either.
    let msg = e.to_string();
    assert!(matches!(e, EcoError::InvalidData { .. }), "{msg}");
    assert!(msg.contains(&f.path().display().to_string()), "{msg}");
}

#[test]
fn cycle_with_a_single_row() {
    let (f, e) = cycle_file("one_row.csv", "time_s,speed_mph\n0,10\n");
    assert_data_error(e, f.path(), None, &["at least 2 rows"]);
}

#[test]
fn cycle_row_with_a_missing_field() {
    let (f, e) = cycle_file("ragged.csv", "time_s,speed_mph\n0,0\n1\n2,3\n");
    let msg = e.to_string();
    assert!(matches!(e, EcoError::InvalidData { line: Some(3), .. }), "{msg}");
    assert!(msg.contains(&f.path().display().to_string()) && msg.contains("line 3"), "{msg}");
}

#[test]
fn cycle_file_that_does_not_exist() {
    let path = std::env::temp_dir().join("ecotraj-no-such-dir/no-such-cycle.csv");
    let e = Cycle::from_csv(&path).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(&e, EcoError::Io { path: p, .. } if p == &path), "{msg}");
    assert!(msg.contains("no-such-cycle.csv"), "{msg}");
}

#[test]
fn cycle_from_text_names_its_origin() {
    let e = Cycle::from_csv_text("x", "time_s,speed_m_s\n0,1\n1,oops\n", "my/origin.csv").unwrap_err();
    assert_data_error(e, Path::new("my/origin.csv"), Some(3), &["speed_m_s", "oops"]);
}

#[test]
fn a_good_cycle_file_loads() {
    // The reader is not just rejecting everything: spaces, blank lines, extra columns.
    let f = TempFile::new("good.csv", "time_s, speed_mph, note\n0, 0, a\n\n1, 10, b\n2, 20, c\n");
    let c = Cycle::from_csv(f.path()).unwrap();
    assert_eq!(c.time, vec![0.0, 1.0, 2.0]);
    assert!((c.speed[2] - 20.0 * cycle::MPH).abs() < 1e-12);
    assert_eq!(c.name, "good");
}

#[test]
fn cycle_from_arrays() {
    assert_param_error(
        Cycle::new("c", vec![0.0, 1.0], vec![1.0]).unwrap_err(),
        "cycle.speed",
        &["2 times but 1 speeds"],
    );
    assert_param_error(Cycle::new("c", vec![0.0], vec![1.0]).unwrap_err(), "cycle.time", &["at least 2"]);
    assert_param_error(
        Cycle::new("c", vec![0.0, 1.0], vec![1.0, f64::NAN]).unwrap_err(),
        "cycle",
        &["point 1", "not finite"],
    );
    assert_param_error(
        Cycle::new("c", vec![0.0, 1.0], vec![1.0, -1.0]).unwrap_err(),
        "cycle.speed",
        &["point 1", "negative"],
    );
    assert_param_error(Cycle::new("c", vec![0.0, 0.0], vec![1.0, 1.0]).unwrap_err(), "cycle.time", &["point 1"]);
}

#[test]
fn unknown_names() {
    for e in [
        Cycle::standard("NOPE").unwrap_err(),
        Vehicle::preset("bicycle").unwrap_err(),
        Road::preset("cobbles").unwrap_err(),
        settings::preset("fastest").unwrap_err(),
        planner::by_name("magic").map(|_| ()).unwrap_err(),
    ] {
        let msg = e.to_string();
        assert!(matches!(e, EcoError::UnknownName { .. }), "{msg}");
        assert!(msg.contains("known:"), "{msg}");
    }
    let msg = Cycle::standard("NOPE").unwrap_err().to_string();
    assert!(msg.contains("NOPE") && msg.contains("HWFET"), "{msg}");
}

// --- road CSV ----------------------------------------------------------------------------

fn road_file(name: &str, text: &str) -> (TempFile, EcoError) {
    let f = TempFile::new(name, text);
    let e = Road::from_csv(f.path()).expect_err("bad road accepted");
    (f, e)
}

#[test]
fn road_missing_columns() {
    let (f, e) = road_file("road_no_grade.csv", "distance_m,slope_pct\n0,1\n100,2\n");
    assert_data_error(e, f.path(), Some(1), &["missing column", "grade_rad", "elevation_m"]);
    let (f, e) = road_file("road_no_distance.csv", "s,grade_rad\n0,0.01\n100,0.02\n");
    assert_data_error(e, f.path(), Some(1), &["missing column", "distance_m"]);
}

#[test]
fn road_bad_values() {
    let (f, e) = road_file("road_text.csv", "distance_m,grade_rad\n0,0.01\n100,uphill\n");
    assert_data_error(e, f.path(), Some(3), &["grade_rad", "uphill"]);
    let (f, e) = road_file("road_nan.csv", "distance_m,elevation_m\n0,1\n100,nan\n");
    assert_data_error(e, f.path(), Some(3), &["elevation_m", "not finite"]);
    let (f, e) = road_file("road_order.csv", "distance_m,grade_rad\n0,0.01\n100,0.02\n100,0.03\n");
    assert_data_error(e, f.path(), Some(4), &["distance_m", "increasing"]);
    let (f, e) = road_file("road_empty.csv", "distance_m,grade_rad\n");
    assert_data_error(e, f.path(), None, &["no data rows"]);
}

#[test]
fn road_grade_out_of_range_is_named() {
    // A grade of 1.5 rad is no road: the error names the file and the line.
    let (f, e) = road_file("road_cliff.csv", "distance_m,grade_rad\n0,0.01\n100,1.5\n");
    assert_data_error(e, f.path(), Some(3), &["grade_rad", "1.5"]);
    // An elevation table needs two points.
    let (f, e) = road_file("road_one_point.csv", "distance_m,elevation_m\n0,100\n");
    assert_data_error(e, f.path(), None, &["at least 2 rows"]);
}

#[test]
fn road_from_sines() {
    assert_param_error(
        Road::sines("r", 0.0, vec![0.1], vec![]).unwrap_err(),
        "road.amplitudes",
        &["1 amplitudes but 0 wavelengths"],
    );
    assert_param_error(Road::sines("r", 0.0, vec![0.1], vec![0.0]).unwrap_err(), "road.wavelengths", &["> 0"]);
    assert_param_error(Road::sines("r", 0.5, vec![0.6], vec![100.0]).unwrap_err(), "road.amplitudes", &["1.1 rad"]);
    assert_param_error(Road::sines("r", f64::NAN, vec![], vec![]).unwrap_err(), "road.theta0", &["finite"]);
}

// --- parameters --------------------------------------------------------------------------

fn hwfet() -> Cycle {
    Cycle::standard("HWFET").unwrap()
}

fn sim(vehicle: &Vehicle, cfg: &SimConfig) -> Result<SimResult> {
    let mut p = QpPlanner::new(QpSettings::default()).unwrap();
    simulate(vehicle, &Road::flat(), &hwfet(), cfg, &mut p)
}

fn short_config() -> SimConfig {
    SimConfig { controller: settings::preset("qp").unwrap(), window: Some((12.0, 13.0)), ..Default::default() }
}

#[test]
fn a_short_valid_run_works() {
    let r = sim(&Vehicle::truck(), &short_config()).unwrap();
    assert_eq!(r.trajectory.time.len(), 10);
}

#[test]
fn vehicle_mass_not_positive() {
    for mass in [0.0, -1200.0, f64::NAN] {
        let mut v = Vehicle::sedan();
        v.mass = mass;
        assert_param_error(v.validate().unwrap_err(), "vehicle.mass", &["> 0"]);
        assert_param_error(sim(&v, &short_config()).unwrap_err(), "vehicle.mass", &["> 0"]);
    }
}

#[test]
fn other_vehicle_parameters() {
    let mut v = Vehicle::truck();
    v.b_max = -5.0;
    assert_param_error(sim(&v, &short_config()).unwrap_err(), "vehicle.b_max", &["-5"]);
    let mut v = Vehicle::truck();
    v.fuel.c[1] = f64::INFINITY;
    assert_param_error(sim(&v, &short_config()).unwrap_err(), "fuel.c1", &["finite"]);
    let mut v = Vehicle::truck();
    v.fuel.idle_rate = -0.1;
    assert_param_error(sim(&v, &short_config()).unwrap_err(), "fuel.idle_rate", &[">= 0"]);
}

#[test]
fn dt_not_positive() {
    for dt in [0.0, -0.1, f64::NAN] {
        let mut cfg = short_config();
        cfg.dt = dt;
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "dt", &["> 0"]);
        assert_param_error(LeaderTrace::from_cycle(&hwfet(), dt).unwrap_err(), "dt", &["> 0"]);
    }
}

#[test]
fn horizon_under_two_steps() {
    for horizon in [0.1, 0.14, 0.0, -5.0] {
        let mut cfg = short_config();
        cfg.horizon = horizon;
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "horizon", &[]);
    }
    let mut cfg = short_config();
    cfg.horizon = 0.1;
    let msg = sim(&Vehicle::truck(), &cfg).unwrap_err().to_string();
    assert!(msg.contains("1 stage") && msg.contains("at least 2"), "{msg}");
    // Two stages are enough.
    cfg.horizon = 0.2;
    sim(&Vehicle::truck(), &cfg).unwrap();
}

#[test]
fn a_planner_handed_a_one_stage_problem() {
    let mut cfg = short_config();
    cfg.record_problems_every = 1;
    let r = sim(&Vehicle::truck(), &cfg).unwrap();
    let mut p = r.problems[0].clone();
    p.leader_s.truncate(1);
    p.leader_v.truncate(1);
    p.grade.truncate(1);
    let mut qp = QpPlanner::new(QpSettings::default()).unwrap();
    let mut plan = Plan::with_stages(1);
    assert_param_error(qp.plan(&p, &mut plan).unwrap_err(), "horizon", &["at least 2 stages"]);
    let mut p = r.problems[0].clone();
    p.grade.pop();
    assert_param_error(qp.plan(&p, &mut plan).unwrap_err(), "horizon", &["differ in length"]);
    let mut p = r.problems[0].clone();
    p.leader_v[3] = f64::NAN;
    assert_param_error(qp.plan(&p, &mut plan).unwrap_err(), "horizon", &["non-finite"]);
    let mut p = r.problems[0].clone();
    p.v0 = -1.0;
    assert_param_error(qp.plan(&p, &mut plan).unwrap_err(), "v0", &[]);
}

#[test]
fn d_min_not_below_d_max() {
    for (d_min, d_max) in [(110.0, 110.0), (120.0, 110.0)] {
        let mut cfg = short_config();
        cfg.controller.band.d_min = d_min;
        cfg.controller.band.d_max = d_max;
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "d_min", &["d_max"]);
    }
    let mut cfg = short_config();
    cfg.controller.band.d_max = f64::NAN;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "d_max", &["finite"]);
}

#[test]
fn other_controller_settings() {
    let mut cfg = short_config();
    cfg.controller.weights.w2 = -1.0;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "w2", &[">= 0"]);
    let mut cfg = short_config();
    cfg.controller.a_min = 0.5;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "a_min", &["a_min < 0 < a_max"]);
    let mut cfg = short_config();
    cfg.controller.jerk_max = 0.0;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "jerk_max", &["> 0"]);
    let mut cfg = short_config();
    cfg.d_init = -1.0;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "d_init", &[">= 0"]);
    let mut cfg = short_config();
    cfg.controller.band.time_headway = -1.5;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "time_headway", &[">= 0"]);
}

#[test]
fn planner_settings() {
    let s = QpSettings { penalty_below: 0.0, ..Default::default() };
    assert_param_error(QpPlanner::new(s).err().unwrap(), "penalty_below", &["> 0"]);
}

#[test]
fn window_outside_the_cycle() {
    // HWFET runs 0..765 s.
    for (window, words) in [
        ((700.0, 800.0), vec!["700..800", "outside", "HWFET"]),
        ((-10.0, 100.0), vec!["-10..100", "outside", "HWFET"]),
        ((1000.0, 1100.0), vec!["outside"]),
    ] {
        let mut cfg = short_config();
        cfg.window = Some(window);
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &words);
    }
    for window in [(100.0, 100.0), (200.0, 100.0), (f64::NAN, 100.0), (0.0, f64::INFINITY)] {
        let mut cfg = short_config();
        cfg.window = Some(window);
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &[]);
    }
    // A window shorter than one step holds no step.
    let mut cfg = short_config();
    cfg.window = Some((100.0, 100.04));
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &["no full step"]);
    // The whole cycle up to its last point is a valid window; a hair beyond is not.
    let mut cfg = short_config();
    cfg.window = Some((760.0, 765.0));
    assert_eq!(sim(&Vehicle::truck(), &cfg).unwrap().trajectory.time.len(), 50);
    cfg.window = Some((760.0, 765.05));
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &["outside"]);
}
