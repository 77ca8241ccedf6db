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

/// A bad file: its name, its text, the line the error must name and words it must hold.
type BadFile = (&'static str, &'static str, Option<usize>, &'static [&'static str]);

/// Writes and reads each of `files` with `read` ([`cycle_file`], [`road_file`]): each must be
/// a data error naming the file, its line and its words.
#[track_caller]
fn assert_bad_files(files: &[BadFile], read: fn(&str, &str) -> (TempFile, EcoError)) {
    for &(name, text, line, words) in files {
        let (f, e) = read(name, text);
        assert_data_error(e, f.path(), line, words);
    }
}

fn cycle_file(name: &str, text: &str) -> (TempFile, EcoError) {
    let f = TempFile::new(name, text);
    let e = Cycle::from_csv(f.path()).expect_err("bad cycle accepted");
    (f, e)
}

// --- cycle CSV ---------------------------------------------------------------------------

/// Bad cycle files: a name, the text, the line the error must name and words it must hold.
const BAD_CYCLES: &[BadFile] = &[
    ("no_speed.csv", "time_s,velocity\n0,0\n1,5\n", Some(1), &["missing column", "speed_m_s", "speed_mph"]),
    ("no_time.csv", "t,speed_mph\n0,0\n1,5\n", Some(1), &["missing column", "time_s"]),
    ("nan.csv", "time_s,speed_mph\n0,0\n1,NaN\n2,3\n", Some(3), &["speed_mph", "not finite"]),
    ("inf.csv", "time_s,speed_m_s\n0,0\ninf,1\n", Some(3), &["time_s", "not finite"]),
    ("negative.csv", "time_s,speed_m_s\n0,0\n1,2\n2,-0.5\n3,1\n", Some(4), &["negative speed"]),
    ("repeat.csv", "time_s,speed_mph\n0,0\n1,2\n1,3\n2,4\n", Some(4), &["time_s", "increase"]),
    ("backwards.csv", "time_s,speed_mph\n0,0\n2,2\n1,3\n", Some(4), &["time_s", "increase"]),
    ("text.csv", "time_s,speed_mph\n0,0\n1,fast\n", Some(3), &["speed_mph", "not a number", "fast"]),
    ("prose.csv", "This is not a driving cycle.\nJust words.\n", Some(1), &["missing column", "time_s"]),
];

#[test]
fn bad_cycle_files_are_data_errors_naming_the_file_and_line() {
    assert_bad_files(BAD_CYCLES, cycle_file);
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

/// Bad road files, as [`BAD_CYCLES`]: a grade of 1.5 rad is no road; an elevation table needs
/// two points.
const BAD_ROADS: &[BadFile] = &[
    (
        "road_no_grade.csv",
        "distance_m,slope_pct\n0,1\n100,2\n",
        Some(1),
        &["missing column", "grade_rad", "elevation_m"],
    ),
    ("road_no_distance.csv", "s,grade_rad\n0,0.01\n100,0.02\n", Some(1), &["missing column", "distance_m"]),
    ("road_text.csv", "distance_m,grade_rad\n0,0.01\n100,uphill\n", Some(3), &["grade_rad", "uphill"]),
    ("road_nan.csv", "distance_m,elevation_m\n0,1\n100,nan\n", Some(3), &["elevation_m", "not finite"]),
    ("road_order.csv", "distance_m,grade_rad\n0,0.01\n100,0.02\n100,0.03\n", Some(4), &["distance_m", "increasing"]),
    ("road_empty.csv", "distance_m,grade_rad\n", None, &["no data rows"]),
    ("road_cliff.csv", "distance_m,grade_rad\n0,0.01\n100,1.5\n", Some(3), &["grade_rad", "1.5"]),
    ("road_one_point.csv", "distance_m,elevation_m\n0,100\n", None, &["at least 2 rows"]),
];

#[test]
fn bad_road_files_are_data_errors_naming_the_file_and_line() {
    assert_bad_files(BAD_ROADS, road_file);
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

/// The short run with `change` made to its settings must be refused, naming `name`.
fn refused(change: impl FnOnce(&mut SimConfig), name: &str, words: &[&str]) {
    let mut cfg = short_config();
    change(&mut cfg);
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), name, words);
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
        refused(|c| c.dt = dt, "dt", &["> 0"]);
        assert_param_error(LeaderTrace::from_cycle(&hwfet(), dt).unwrap_err(), "dt", &["> 0"]);
    }
}

#[test]
fn horizon_under_two_steps() {
    for horizon in [0.1, 0.14, 0.0, -5.0] {
        refused(|c| c.horizon = horizon, "horizon", &[]);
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
        refused(|c| (c.controller.band.d_min, c.controller.band.d_max) = (d_min, d_max), "d_min", &["d_max"]);
    }
    refused(|c| c.controller.band.d_max = f64::NAN, "d_max", &["finite"]);
}

#[test]
fn other_controller_settings() {
    refused(|c| c.controller.weights.w2 = -1.0, "w2", &[">= 0"]);
    refused(|c| c.controller.a_min = 0.5, "a_min", &["a_min < 0 < a_max"]);
    refused(|c| c.controller.jerk_max = 0.0, "jerk_max", &["> 0"]);
    refused(|c| c.d_init = -1.0, "d_init", &[">= 0"]);
    refused(|c| c.controller.band.time_headway = -1.5, "time_headway", &[">= 0"]);
    refused(|c| c.controller.band.penalty_below = 0.0, "penalty_below", &["> 0"]);
    refused(|c| c.controller.band.penalty_above = f64::NAN, "penalty_above", &["> 0"]);
}

#[test]
fn planner_settings() {
    let s = QpSettings { violation_tolerance: 0.0, ..Default::default() };
    assert_param_error(QpPlanner::new(s).err().unwrap(), "violation_tolerance", &["> 0"]);
    let kkt = KktSettings { regularisation: -1e-9, ..QpSettings::default().kkt };
    assert_param_error(
        QpPlanner::new(QpSettings { kkt, ..Default::default() }).err().unwrap(),
        "kkt.regularisation",
        &["> 0"],
    );
    // The SQP engine's knobs, each named where it is out of range.
    let sqp =
        |s: SqpSettings, name: &str, words: &[&str]| assert_param_error(SqpPlanner::new(s).err().unwrap(), name, words);
    sqp(SqpSettings { max_newton_passes: 0, ..Default::default() }, "max_newton_passes", &["at least 1"]);
    sqp(SqpSettings { linear_solve_accuracy: 1.5, ..Default::default() }, "linear_solve_accuracy", &["[0, 1]"]);
    sqp(SqpSettings { linear_solve_accuracy: f64::NAN, ..Default::default() }, "linear_solve_accuracy", &[]);
    sqp(SqpSettings { stall_decrease: -1e-5, ..Default::default() }, "stall_decrease", &[">= 0"]);
    sqp(SqpSettings { stall_decrease: f64::NAN, ..Default::default() }, "stall_decrease", &["finite"]);
    sqp(SqpSettings { stall_kkt: 0.0, ..Default::default() }, "stall_kkt", &["> 0"]);
    let kkt = KktSettings { active_set_passes: 0, ..Default::default() };
    sqp(SqpSettings { kkt, ..Default::default() }, "kkt.active_set_passes", &["at least 1"]);
    let kkt = KktSettings { pivot_floor: f64::INFINITY, ..Default::default() };
    sqp(SqpSettings { kkt, ..Default::default() }, "kkt.pivot_floor", &[]);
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
    // A window shorter than two steps has no travel time (its mean speed would be 0 / 0).
    for end in [100.04, 100.1] {
        let mut cfg = short_config();
        cfg.window = Some((100.0, end));
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &["fewer than 2 steps"]);
    }
    // The whole cycle up to its last point is a valid window; a hair beyond is not.
    let mut cfg = short_config();
    cfg.window = Some((760.0, 765.0));
    assert_eq!(sim(&Vehicle::truck(), &cfg).unwrap().trajectory.time.len(), 50);
    cfg.window = Some((760.0, 765.05));
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &["outside"]);
}

// --- sizes: checked before anything is allocated (no abort, no panic) ----------------------

#[test]
fn sizes_beyond_the_limits_are_refused_before_allocating() {
    // A cycle ending at 1e12 s asked for 80 TB; one at 1e300 s indexed out of bounds.
    for last in [1e12, 1e300] {
        let c = Cycle::new("long", vec![0.0, last], vec![10.0, 10.0]).unwrap();
        assert_param_error(LeaderTrace::from_cycle(&c, 0.1).unwrap_err(), "dt", &["at most 1000000"]);
        let mut cfg = short_config();
        cfg.window = None;
        let mut p = QpPlanner::new(QpSettings::default()).unwrap();
        let e = simulate(&Vehicle::truck(), &Road::flat(), &c, &cfg, &mut p).unwrap_err();
        assert_param_error(e, "dt", &["at most 1000000"]);
    }
    // dt = 1e-7 s on HWFET (61 GB).
    let mut cfg = short_config();
    cfg.dt = 1e-7;
    cfg.horizon = 1e-6;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "dt", &["at most 1000000"]);
    // A horizon of 1e6 s (3 GB in one allocation).
    let mut cfg = short_config();
    cfg.horizon = 1e6;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "horizon", &["at most 2000"]);
    // Every problem of a long run with a long horizon.
    let mut cfg = short_config();
    cfg.window = Some((12.0, 750.0));
    cfg.horizon = 150.0;
    cfg.record_problems_every = 1;
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "record_problems_every", &["at most"]);
    // The whole-window optimum's window.
    let c = Cycle::new("long", vec![0.0, 20_000.0], vec![10.0, 10.0]).unwrap();
    let cfg = SimConfig { window: None, ..Default::default() };
    let e = optimum(&Vehicle::truck(), &Road::flat(), &c, &cfg, &OptimumSettings::default()).unwrap_err();
    assert_param_error(e, "window", &["at most 100000"]);
}

#[test]
fn a_table_beyond_the_row_limit_is_refused() {
    let mut text = String::from("time_s,speed_m_s\n");
    for i in 0..=limits::MAX_TABLE_ROWS {
        text.push_str(&format!("{i},1\n"));
    }
    let e = Cycle::from_csv_text("big", &text, "big.csv").unwrap_err();
    assert_data_error(e, Path::new("big.csv"), Some(limits::MAX_TABLE_ROWS + 2), &["more than 1000000"]);
    let n = limits::MAX_TABLE_ROWS + 1;
    let e = Cycle::new("big", (0..n).map(|i| i as f64).collect(), vec![1.0; n]).unwrap_err();
    assert_param_error(e, "cycle.time", &["at most"]);
}

// --- physically meaningless input is refused (results never turn to null) ------------------

#[test]
fn meaningless_settings_are_refused() {
    // dt 50 s over a 28 s window (travel time 0, mean speed null).
    let mut cfg = short_config();
    (cfg.dt, cfg.horizon, cfg.window) = (50.0, 200.0, Some((12.0, 40.0)));
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "dt", &["at most 1 s"]);
    let mut cfg = short_config();
    (cfg.dt, cfg.horizon, cfg.window) = (1.0, 4.0, Some((12.0, 13.4)));
    assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "window", &["fewer than 2 steps"]);
    // --d-min -40 --d-max 10: the ego drove through the leader.
    for d_min in [-40.0, 0.0] {
        let mut cfg = short_config();
        cfg.controller.band.d_min = d_min;
        cfg.controller.band.d_max = 10.0;
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "d_min", &["> 0"]);
    }
    // d_init = 0 starts in collision; below d_min, next to one.
    for d_init in [0.0, 9.9] {
        let mut cfg = short_config();
        cfg.d_init = d_init;
        assert_param_error(sim(&Vehicle::truck(), &cfg).unwrap_err(), "d_init", &["below d_min"]);
    }
}

#[test]
fn vehicle_parameters_outside_their_physical_ranges() {
    type Change = fn(&mut Vehicle);
    let cases: [(&str, Change); 8] = [
        ("vehicle.mass", |v| v.mass = 1e-300),
        ("vehicle.mass", |v| v.mass = 1e9),
        ("vehicle.drag_coefficient", |v| v.drag_coefficient = 1e6),
        ("vehicle.rolling_resistance", |v| v.rolling_resistance = 3.0),
        ("vehicle.gravity", |v| v.gravity = 1e-9),
        ("vehicle.v_max", |v| v.v_max = 1e5),
        ("fuel.o0", |v| v.fuel.o[0] = 1e300),
        ("fuel.c2", |v| v.fuel.c[2] = -1e300),
    ];
    for (name, change) in cases {
        let mut v = Vehicle::truck();
        change(&mut v);
        assert_param_error(v.validate().unwrap_err(), name, &[]);
        assert_param_error(sim(&v, &short_config()).unwrap_err(), name, &[]);
    }
    // Coefficients of 1e300 gave null fuel for ego and leader; in JSON they are refused too.
    let e = FuelModel::from_json_str(
        r#"{"o": [1e300, 0, 0, 0, 0], "c": [0, 0, 0], "idle_rate": 0.1}"#,
        Path::new("m.json"),
    )
    .unwrap_err();
    assert_param_error(e, "fuel.o0", &["exceeds"]);
    // `"mass": true` is a type error, not a 1 kg vehicle.
    let mut json = serde_json::to_value(Vehicle::truck()).unwrap();
    json["mass"] = serde_json::Value::Bool(true);
    assert!(serde_json::from_value::<Vehicle>(json).is_err());
}

#[test]
fn a_cycle_with_both_speed_columns_is_refused() {
    let (f, e) = cycle_file("both.csv", "time_s,speed_mph,speed_m_s\n0,10,4.47\n1,10,4.47\n");
    assert_data_error(e, f.path(), Some(1), &["speed_m_s", "speed_mph", "only one"]);
    let (f, e) = road_file("both_road.csv", "distance_m,grade_rad,elevation_m\n0,0,0\n10,0,0\n");
    assert_data_error(e, f.path(), Some(1), &["grade_rad", "elevation_m", "only one"]);
}

// --- a stop request ends every long computation ---------------------------------------------

fn stop_now() -> Interrupt {
    Interrupt::new(|| true)
}

#[test]
fn an_interrupt_stops_the_closed_loop_and_the_optimum() {
    let cfg = SimConfig { window: Some((100.0, 130.0)), ..short_config() };
    for name in ["qp", "sqp"] {
        let mut p = planner::by_name(name).unwrap();
        let e = simulate_interruptible(
            &Vehicle::truck(),
            &Road::flat(),
            &hwfet(),
            &cfg,
            p.as_mut(),
            &mut |_, _| true,
            &stop_now(),
        )
        .unwrap_err();
        assert!(matches!(e, EcoError::Interrupted { step: 0, .. }), "{name}: {e:?}");
    }
    // During the warm start: an error; during the SQP: the start iterate, status interrupted.
    let st = OptimumSettings::default();
    let e = optimum_interruptible(&Vehicle::truck(), &Road::flat(), &hwfet(), &cfg, &st, &stop_now()).unwrap_err();
    assert!(matches!(e, EcoError::Interrupted { .. }), "{e:?}");
    let mut qp = QpPlanner::new(QpSettings::default()).unwrap();
    let warm = simulate(&Vehicle::truck(), &Road::flat(), &hwfet(), &cfg, &mut qp).unwrap();
    let r = optimum_from(&Vehicle::truck(), &Road::flat(), &hwfet(), &cfg, &st, &warm.trajectory, &stop_now()).unwrap();
    assert_eq!(r.status, OptimumStatus::Interrupted);
    assert_eq!(r.status.as_str(), "interrupted");
    assert_eq!(r.qp_solves, 0);
    assert!(
        (r.ego.travel.fuel_ml - warm.ego.travel.fuel_ml).abs() < 1e-6 * warm.ego.travel.fuel_ml,
        "the kept iterate is the start"
    );
    assert!(r.ego.travel.l_per_100km.is_finite() && r.trajectory.v.iter().all(|v| v.is_finite()));
}

#[test]
fn an_interrupt_cuts_a_long_solve_short() {
    // A run of SQP plans of 2000 stages; a stop requested 0.3 s in is seen within about
    // the hook's 50 ms period (1 s allowed on a loaded machine).
    let cfg = SimConfig { horizon: 200.0, window: Some((100.0, 200.0)), ..Default::default() };
    let t0 = std::time::Instant::now();
    let stop = Interrupt::new(move || t0.elapsed().as_secs_f64() > 0.3);
    let mut p = planner::by_name("sqp").unwrap();
    let e =
        simulate_interruptible(&Vehicle::truck(), &Road::steep(), &hwfet(), &cfg, p.as_mut(), &mut |_, _| true, &stop)
            .unwrap_err();
    let took = t0.elapsed().as_secs_f64();
    assert!(matches!(e, EcoError::Interrupted { .. }), "{e:?}");
    assert!(took < 1.3, "stopped {took:.2} s after the start (requested at 0.3 s)");
}
