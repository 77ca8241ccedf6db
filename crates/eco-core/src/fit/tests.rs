//! The truck fit against the paper's published quality, and the fit's contracts.

use super::least_squares::basis;
use super::*;

fn truck_fit(settings: &FitSettings) -> FitReport {
    fit(&EngineMap::truck(), &Drivetrain::truck(), settings).unwrap()
}

/// Mean absolute and RMS error of `model` over a report's samples, all and general region.
fn errors(r: &FitReport, model: &FuelModel) -> (f64, f64, f64) {
    let g = &r.gear_map;
    let (mut sum, mut sum2, mut gsum, mut gn) = (0.0, 0.0, 0.0, 0);
    for k in 0..g.v.len() {
        let e = (model.rate(g.v[k], g.u[k]) - g.rate_ml_s[k]).abs();
        sum += e;
        sum2 += e * e;
        if g.v[k] > 5.0 && g.v[k] < 25.0 && g.u[k] > 0.1 && g.u[k] < 1.0 {
            gsum += e;
            gn += 1;
        }
    }
    let n = g.v.len() as f64;
    (sum / n, gsum / gn as f64, (sum2 / n).sqrt())
}

/// The paper's sampling grid (300 x 20), constrained, on the shipped truck map, with the
/// engine's limits (the default, [`Sampling::Physical`]). The published quality (mean |error|
/// 0.1047 ml/s, 0.0596 in the general region) is NOT reached here, and cannot be: the
/// published figures come from samples computed without the engine's limits (see
/// `paper_code_sampling_reproduces_the_published_fit_quality` and data/engines/README.md). With
/// the limits, the high-power samples (up to 33 ml/s at 28 m/s and u = 2.2 m/s^2) are convex
/// in u, which the model's linear u term cannot follow: even the unconstrained least-squares
/// optimum has 0.370 / 0.155 ml/s. The bounds below are the measured figures (regression
/// guards); the authors' coefficients do worse on these samples overall (mean 0.609, RMS
/// 1.39) though better in the general region (0.105).
#[test]
fn truck_fit_with_the_papers_sampling() {
    let r = truck_fit(&FitSettings::default());
    assert_eq!((r.samples, r.dropped), (5620, 380));
    assert_eq!(r.general_samples, 1682);
    let general = r.mean_abs_error_general_ml_s.unwrap();
    assert!(r.mean_abs_error_ml_s <= 0.418, "mean {}", r.mean_abs_error_ml_s);
    assert!(general <= 0.236, "general {general}");
    assert!(r.max_abs_error_ml_s <= 5.21, "max {}", r.max_abs_error_ml_s);
    let (p_mean, p_general, p_rms) = errors(&r, &FuelModel::truck());
    eprintln!(
        "ours: mean {:.4} general {general:.4} rms {:.4} max {:.3}; authors' coefficients: mean {p_mean:.4} general {p_general:.4} rms {p_rms:.4}\no {:?}\nc {:?}",
        r.mean_abs_error_ml_s, r.rms_error_ml_s, r.max_abs_error_ml_s, r.o, r.c
    );
    // Least squares: no feasible coefficients have a smaller RMS error, the authors' included.
    assert!(r.rms_error_ml_s < p_rms);
    assert!(r.mean_abs_error_ml_s < p_mean);
    // The unconstrained optimum bounds what any coefficients can do in RMS.
    let u = truck_fit(&FitSettings { constrained: false, ..FitSettings::default() });
    assert!(u.rms_error_ml_s <= r.rms_error_ml_s);
    assert!(
        (u.mean_abs_error_ml_s - 0.3704).abs() < 1e-3 && (u.mean_abs_error_general_ml_s.unwrap() - 0.1549).abs() < 1e-3
    );
    // The slipping-clutch variant serves the 320 samples below 1.51 m/s too.
    let s = truck_fit(&FitSettings { low_speed: LowSpeed::SlipClutch, ..FitSettings::default() });
    assert_eq!((s.samples, s.dropped), (5940, 60));
    assert!(s.mean_abs_error_ml_s <= 0.408 && s.mean_abs_error_general_ml_s.unwrap() <= 0.224);
}

#[test]
fn the_constrained_fit_satisfies_its_constraints_exactly() {
    for low in [LowSpeed::Drop, LowSpeed::SlipClutch] {
        let r = truck_fit(&FitSettings { low_speed: low, ..FitSettings::default() });
        assert_eq!(r.solver_status.as_deref(), Some("Solved"));
        assert!(r.o.iter().chain(r.c.iter()).all(|&x| x >= 0.0), "{:?} {:?}", r.o, r.c);
        assert!(r.min_fitted_rate_ml_s >= r.idle_rate - 1e-9, "{}", r.min_fitted_rate_ml_s);
        assert_eq!(r.idle_rate, 0.058);
        // Optimality against feasible perturbations of the coefficients.
        let m = r.model();
        let sse = |m: &FuelModel| -> f64 {
            let g = &r.gear_map;
            (0..g.v.len()).map(|k| (m.rate(g.v[k], g.u[k]) - g.rate_ml_s[k]).powi(2)).sum()
        };
        let base = sse(&m);
        for k in 0..8 {
            for step in [1e-6, -1e-6] {
                let mut p = m;
                let scale = basis(20.0, 1.0)[k];
                if k < 5 {
                    p.o[k] += step / scale
                } else {
                    p.c[k - 5] += step / scale
                }
                let feasible = p.o.iter().chain(p.c.iter()).all(|&x| x >= 0.0)
                    && r.gear_map.v.iter().zip(&r.gear_map.u).all(|(&v, &u)| p.rate(v, u) >= p.idle_rate);
                if feasible {
                    assert!(sse(&p) >= base - 1e-9 * base, "coefficient {k} step {step}: {} < {base}", sse(&p));
                }
            }
        }
    }
}

#[test]
fn report_json_has_the_keys_and_a_model_file_round_trips() {
    let r = truck_fit(&FitSettings::default());
    let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    // The keys the model loader and the Python summary read, each with the report's value.
    assert_eq!(v["o"], serde_json::json!(r.o));
    assert_eq!(v["c"], serde_json::json!(r.c));
    assert_eq!(v["idle_rate"], r.idle_rate);
    assert_eq!(v["samples"], r.samples);
    assert_eq!(v["mean_abs_error_ml_s"], r.mean_abs_error_ml_s);
    assert_eq!(v["mean_abs_error_general_ml_s"], serde_json::json!(r.mean_abs_error_general_ml_s));
    assert_eq!(v["max_abs_error_ml_s"], r.max_abs_error_ml_s);
    assert_eq!(v["gear_map"]["gear"].as_array().unwrap().len(), r.samples);
    let dir = std::env::temp_dir().join(format!("ecotraj-fit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("MODEL.json");
    r.save_model(&path).unwrap();
    assert_eq!(FuelModel::load_json(&path).unwrap(), r.model());
    // The whole report loads as a model too, and so does a bare model.
    std::fs::write(&path, r.to_json()).unwrap();
    assert_eq!(FuelModel::load_json(&path).unwrap(), r.model());
    FuelModel::truck().save_json(&path).unwrap();
    assert_eq!(FuelModel::load_json(&path).unwrap(), FuelModel::truck());
    // Bad files.
    std::fs::write(&path, "{\"o\": [1, 2], \"c\": [0, 0, 0], \"idle_rate\": 0.05}").unwrap();
    let e = FuelModel::load_json(&path).unwrap_err().to_string();
    assert!(e.contains("MODEL.json"), "{e}");
    std::fs::write(&path, "{\"o\": [0, 0, 0, 0, 0], \"c\": [0, 0, 0]}").unwrap();
    let e = FuelModel::load_json(&path).unwrap_err().to_string();
    assert!(e.contains("idle_rate"), "{e}");
    let e = FuelModel::load_json(dir.join("absent.json")).unwrap_err();
    assert!(matches!(e, EcoError::Io { .. }));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fit_from_the_shipped_files_matches_the_presets() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/engines");
    let r = fit_from_files(
        &root.join("truck_bsfc_map.csv"),
        &root.join("truck_max_torque.csv"),
        Some(&root.join("truck_drivetrain.toml")),
        true,
    )
    .unwrap();
    let p = truck_fit(&FitSettings::default());
    assert_eq!(r.samples, p.samples);
    for k in 0..3 {
        assert!((r.c[k] - p.c[k]).abs() <= 1e-9 * p.c[k].abs().max(1e-6));
    }
    let e = fit_from_files(&root.join("absent.csv"), &root.join("truck_max_torque.csv"), None, true).unwrap_err();
    assert!(e.to_string().contains("absent.csv"));
}

#[test]
fn bad_settings_and_an_empty_gearbox_are_errors() {
    let mut d = Drivetrain::truck();
    d.gear_ratios.clear();
    let e = fit(&EngineMap::truck(), &d, &FitSettings::default()).unwrap_err();
    assert!(e.to_string().contains("no gears"), "{e}");
    let e = fit(&EngineMap::truck(), &Drivetrain::truck(), &FitSettings { speed_points: 0, ..FitSettings::default() })
        .unwrap_err();
    assert!(matches!(e, EcoError::InvalidParameter { .. }));
    // A sampling no gear can serve.
    let s = FitSettings { speed_range: (0.0, 1.0), ..FitSettings::default() };
    let e = fit(&EngineMap::truck(), &Drivetrain::truck(), &s).unwrap_err();
    assert!(e.to_string().contains("can be served"), "{e}");
}

/// The sampling of the authors' code ([`Sampling::PaperCode`]: no engine limits, engine speed
/// floored at idle, BSFC held at the map's edge): every one of the 6000 samples is kept, the
/// authors' published coefficients score exactly the published figures on them, and our
/// constrained least squares does at least as well in both.
#[test]
fn paper_code_sampling_reproduces_the_published_fit_quality() {
    let r = truck_fit(&FitSettings { sampling: Sampling::PaperCode, ..FitSettings::default() });
    assert_eq!((r.samples, r.dropped), (6000, 0));
    assert_eq!(r.general_samples, 1682);
    let (p_mean, p_general, _) = errors(&r, &FuelModel::truck());
    assert!(
        (p_mean - 0.1047).abs() < 2e-4 && (p_general - 0.0596).abs() < 5e-4,
        "authors' coefficients: mean {p_mean} general {p_general}"
    );
    let general = r.mean_abs_error_general_ml_s.unwrap();
    eprintln!(
        "paper-code sampling: mean {:.4} general {general:.4} max {:.3}; authors' {p_mean:.4} / {p_general:.4}\no {:?}\nc {:?}",
        r.mean_abs_error_ml_s, r.max_abs_error_ml_s, r.o, r.c
    );
    assert!(r.mean_abs_error_ml_s <= 0.1047, "mean {}", r.mean_abs_error_ml_s);
    assert!(general <= 0.0596, "general {general}");
    assert_eq!(r.solver_status.as_deref(), Some("Solved"));
    // Most chosen operating points lie above the full-load curve: not a real engine.
    let m = EngineMap::truck();
    let g = &r.gear_map;
    let above = (0..r.samples).filter(|&k| g.engine_torque[k] > m.max_torque(g.engine_speed[k]).unwrap_or(0.0)).count();
    assert!(above > r.samples / 2, "{above} of {}", r.samples);
    // The coefficients are close to the authors' (same samples, same constraints).
    let a = FuelModel::truck();
    assert!((r.c[1] - a.c[1]).abs() < 0.02 && (r.o[0] - a.o[0]).abs() < 0.1, "{:?} {:?}", r.o, r.c);
}
