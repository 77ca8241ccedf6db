//! The fuel model from an engine map (the paper's offline fuel modelling, Algorithm 1):
//! sample (v, a) on flat road, pick the best feasible gear for each sample
//! ([`gears`]), then fit F(v, u) = o0 + ... + o4 v^4 + (c0 + c1 v + c2 v^2) u by least squares,
//! optionally with every coefficient >= 0 and every fitted rate >= the idle rate
//! ([`least_squares`]).
//!
//! The samples respect the engine's limits by default ([`Sampling::Physical`]);
//! [`Sampling::PaperCode`] computes them as the authors' code did and reproduces the
//! published fit quality (data/engines/README.md, "Reproducing the paper's fit").
//!
//! Entry points: [`fit`] (a map, a drivetrain, [`FitSettings`]) and [`fit_from_files`] (the
//! command line's); a [`FitReport`] gives the coefficients, the error statistics, the gear map
//! and the [`FuelModel`]; fitted models are saved and loaded as JSON (`o`, `c`, `idle_rate`,
//! see [`FuelModel::load_json`]).

pub mod drivetrain;
pub mod engine_map;
pub mod gears;
pub mod least_squares;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use drivetrain::Drivetrain;
pub use engine_map::EngineMap;
pub use gears::{best_gear, best_gear_sampled, optimise_gears, GearSample, LowSpeed, OperatingPoint, Sampling};
pub use least_squares::QpOutcome;

use crate::error::{finite, non_negative, EcoError, Result};
use crate::fuel::FuelModel;
use crate::sparse::ClarabelSettings;

/// How to sample and fit. Defaults are the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitSettings {
    /// Vehicle speeds sampled, evenly from `speed_range.0` to `.1` inclusive (m/s). Default 0..30.
    pub speed_range: (f64, f64),
    /// Number of speeds. Default 300.
    pub speed_points: usize,
    /// Apparent accelerations sampled, inclusive (m/s^2). Default 0..2.
    pub accel_range: (f64, f64),
    /// Number of accelerations. Default 20.
    pub accel_points: usize,
    /// Below the idle speed of the lowest gear ([`Sampling::Physical`] only). Default
    /// [`LowSpeed::Drop`].
    pub low_speed: LowSpeed,
    /// How the samples' fuel rates are computed: with the engine's limits
    /// ([`Sampling::Physical`], default) or as the authors' code did
    /// ([`Sampling::PaperCode`], which reproduces the published fit quality).
    pub sampling: Sampling,
    /// Coefficients >= 0 and fitted rates >= `rate_floor`. Default true (as the paper).
    pub constrained: bool,
    /// Floor of the fitted rates (ml/s) and the model's idle rate; `None`: the drivetrain's
    /// idle fuel rate (0.058 ml/s for the truck). Default None.
    pub rate_floor: Option<f64>,
    /// The general working region where the error is also reported, open intervals of speed
    /// (m/s) and traction (m/s^2). Default (5, 25) and (0.1, 1.0), the paper's.
    pub general_speed: (f64, f64),
    /// See `general_speed`.
    pub general_traction: (f64, f64),
    /// The constrained fit's interior-point settings.
    pub clarabel: ClarabelSettings,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            speed_range: (0.0, 30.0),
            speed_points: 300,
            accel_range: (0.0, 2.0),
            accel_points: 20,
            low_speed: LowSpeed::Drop,
            sampling: Sampling::Physical,
            constrained: true,
            rate_floor: None,
            general_speed: (5.0, 25.0),
            general_traction: (0.1, 1.0),
            clarabel: ClarabelSettings::default(),
        }
    }
}

impl FitSettings {
    /// Checks the ranges and counts.
    pub fn validate(&self) -> Result<()> {
        let range = |name: &str, (lo, hi): (f64, f64)| -> Result<()> {
            finite(name, lo)?;
            finite(name, hi)?;
            if hi < lo {
                return Err(EcoError::param(name, format!("range ({lo}, {hi}) is reversed")));
            }
            Ok(())
        };
        range("fit.speed_range", self.speed_range)?;
        non_negative("fit.speed_range", self.speed_range.0)?;
        range("fit.accel_range", self.accel_range)?;
        range("fit.general_speed", self.general_speed)?;
        range("fit.general_traction", self.general_traction)?;
        if self.speed_points == 0 || self.accel_points == 0 {
            return Err(EcoError::param("fit.speed_points", "speed_points and accel_points must be at least 1"));
        }
        if let Some(f) = self.rate_floor {
            non_negative("fit.rate_floor", f)?;
        }
        self.clarabel.validate()
    }
}

/// The samples of a fit, column-wise (for a plot of the gear map and the fitted surface).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GearMap {
    /// Speed (m/s).
    pub v: Vec<f64>,
    /// Traction acceleration (m/s^2).
    pub u: Vec<f64>,
    /// Apparent acceleration (m/s^2).
    pub a: Vec<f64>,
    /// Chosen gear, 1 = lowest.
    pub gear: Vec<usize>,
    /// Engine speed in the chosen gear (rad/s).
    pub engine_speed: Vec<f64>,
    /// Engine torque in the chosen gear (N m).
    pub engine_torque: Vec<f64>,
    /// Fuel rate of the best gear (ml/s): the fit's data.
    pub rate_ml_s: Vec<f64>,
    /// Fitted polynomial F(v, u) (ml/s).
    pub fitted_ml_s: Vec<f64>,
}

/// A fit's result: coefficients, error statistics, the samples with their gears.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    /// o0..o4.
    pub o: [f64; 5],
    /// c0..c2.
    pub c: [f64; 3],
    /// Idle rate of the model (ml/s), the floor used by the constrained fit.
    pub idle_rate: f64,
    /// Whether the fit was constrained.
    pub constrained: bool,
    /// Samples kept (some gear could serve them).
    pub samples: usize,
    /// Samples dropped (no gear could serve them).
    pub dropped: usize,
    /// Mean |F - rate| over the samples (ml/s).
    pub mean_abs_error_ml_s: f64,
    /// Mean |F - rate| over the samples in the general region (ml/s); None if none is there.
    pub mean_abs_error_general_ml_s: Option<f64>,
    /// Samples in the general region.
    pub general_samples: usize,
    /// Largest |F - rate| (ml/s).
    pub max_abs_error_ml_s: f64,
    /// Root-mean-square error (ml/s): what least squares minimises.
    pub rms_error_ml_s: f64,
    /// Smallest fitted rate over the samples (ml/s).
    pub min_fitted_rate_ml_s: f64,
    /// The constrained fit's solver outcome.
    pub solver_status: Option<String>,
    /// The settings the fit ran with.
    pub settings: FitSettings,
    /// Every kept sample with its gear, rate and fitted rate.
    pub gear_map: GearMap,
}

/// The summary written as MODEL.json: a [`FuelModel`] plus how it was fitted.
#[derive(Serialize)]
struct ModelJson<'a> {
    o: [f64; 5],
    c: [f64; 3],
    idle_rate: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    fit: Option<FitSummary<'a>>,
}

#[derive(Serialize)]
struct FitSummary<'a> {
    constrained: bool,
    samples: usize,
    dropped: usize,
    mean_abs_error_ml_s: f64,
    mean_abs_error_general_ml_s: Option<f64>,
    max_abs_error_ml_s: f64,
    rms_error_ml_s: f64,
    settings: &'a FitSettings,
}

impl FitReport {
    /// The fitted model, floored at the idle rate.
    pub fn model(&self) -> FuelModel {
        FuelModel { o: self.o, c: self.c, idle_rate: self.idle_rate }
    }

    /// MODEL.json text: `o`, `c`, `idle_rate` and a `fit` summary (no per-sample data).
    pub fn to_model_json(&self) -> String {
        let fit = FitSummary {
            constrained: self.constrained,
            samples: self.samples,
            dropped: self.dropped,
            mean_abs_error_ml_s: self.mean_abs_error_ml_s,
            mean_abs_error_general_ml_s: self.mean_abs_error_general_ml_s,
            max_abs_error_ml_s: self.max_abs_error_ml_s,
            rms_error_ml_s: self.rms_error_ml_s,
            settings: &self.settings,
        };
        let m = ModelJson { o: self.o, c: self.c, idle_rate: self.idle_rate, fit: Some(fit) };
        serde_json::to_string_pretty(&m).expect("a model serialises to JSON")
    }

    /// Writes [`FitReport::to_model_json`] to `path`.
    pub fn save_model(&self, path: impl AsRef<Path>) -> Result<()> {
        write(path.as_ref(), &self.to_model_json())
    }

    /// The whole report (with the gear map) as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report serialises to JSON")
    }
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|source| EcoError::Io { path: path.to_path_buf(), source })
}

/// Fitted-model files: any JSON object with `o` (5 numbers), `c` (3) and `idle_rate`; other
/// keys (a fit summary, a whole [`FitReport`]) are ignored.
impl FuelModel {
    /// Parses a model from JSON text; `origin` names it in errors.
    pub fn from_json_str(text: &str, origin: &Path) -> Result<Self> {
        let m: FuelModel = serde_json::from_str(text)
            .map_err(|e| EcoError::data(origin, Some(e.line()).filter(|&l| l > 0), e.to_string()))?;
        m.validate()?;
        Ok(m)
    }

    /// Reads a model file (MODEL.json).
    pub fn load_json(path: impl AsRef<Path>) -> Result<Self> {
        crate::error::parse_file(path.as_ref(), Self::from_json_str)
    }

    /// `{"o": [...], "c": [...], "idle_rate": ...}`.
    pub fn to_json_string(&self) -> String {
        let m = ModelJson { o: self.o, c: self.c, idle_rate: self.idle_rate, fit: None };
        serde_json::to_string_pretty(&m).expect("a model serialises to JSON")
    }

    /// Writes [`FuelModel::to_json_string`] to `path`.
    pub fn save_json(&self, path: impl AsRef<Path>) -> Result<()> {
        write(path.as_ref(), &self.to_json_string())
    }
}

/// Algorithm 1 and the least-squares fit.
pub fn fit(map: &EngineMap, drivetrain: &Drivetrain, settings: &FitSettings) -> Result<FitReport> {
    drivetrain.validate()?;
    settings.validate()?;
    let accels: Vec<f64> =
        gears::linspace(settings.accel_range.0, settings.accel_range.1, settings.accel_points).collect();
    let speeds = gears::linspace(settings.speed_range.0, settings.speed_range.1, settings.speed_points);
    let (kept, dropped) = optimise_gears(map, drivetrain, speeds, &accels, settings.low_speed, settings.sampling);
    if kept.len() < least_squares::N_COEF {
        return Err(EcoError::param(
            "fit",
            format!(
                "only {} of {} samples can be served by some gear: check the map, the drivetrain and the sampling",
                kept.len(),
                kept.len() + dropped
            ),
        ));
    }
    let data: Vec<(f64, f64, f64)> = kept.iter().map(|s| (s.v, s.u, s.point.rate)).collect();
    let idle_rate = settings.rate_floor.unwrap_or(drivetrain.idle_fuel_rate);
    let (coef, solver_status) = if settings.constrained {
        let (coef, out) = least_squares::fit_constrained(&data, idle_rate, &settings.clarabel)?;
        (coef, Some(out.status))
    } else {
        (least_squares::fit_unconstrained(&data)?, None)
    };
    let model =
        FuelModel { o: [coef[0], coef[1], coef[2], coef[3], coef[4]], c: [coef[5], coef[6], coef[7]], idle_rate };
    let (gv, gu) = (settings.general_speed, settings.general_traction);
    let mut map_out = GearMap::default();
    let (mut sum, mut sum2, mut max, mut min_fit) = (0.0, 0.0, 0.0f64, f64::INFINITY);
    let (mut gsum, mut gcount) = (0.0, 0usize);
    for s in &kept {
        let fitted = model.rate(s.v, s.u);
        let e = (fitted - s.point.rate).abs();
        sum += e;
        sum2 += e * e;
        max = max.max(e);
        min_fit = min_fit.min(fitted);
        if s.v > gv.0 && s.v < gv.1 && s.u > gu.0 && s.u < gu.1 {
            gsum += e;
            gcount += 1;
        }
        map_out.v.push(s.v);
        map_out.u.push(s.u);
        map_out.a.push(s.a);
        map_out.gear.push(s.point.gear);
        map_out.engine_speed.push(s.point.engine_speed);
        map_out.engine_torque.push(s.point.engine_torque);
        map_out.rate_ml_s.push(s.point.rate);
        map_out.fitted_ml_s.push(fitted);
    }
    let n = kept.len() as f64;
    Ok(FitReport {
        o: model.o,
        c: model.c,
        idle_rate,
        constrained: settings.constrained,
        samples: kept.len(),
        dropped,
        mean_abs_error_ml_s: sum / n,
        mean_abs_error_general_ml_s: (gcount > 0).then(|| gsum / gcount as f64),
        general_samples: gcount,
        max_abs_error_ml_s: max,
        rms_error_ml_s: (sum2 / n).sqrt(),
        min_fitted_rate_ml_s: min_fit,
        solver_status,
        settings: settings.clone(),
        gear_map: map_out,
    })
}

/// The command line's fit: a map CSV, its full-load curve CSV, an optional drivetrain TOML
/// (the truck's when `None`), the paper's sampling grid with the engine's limits.
pub fn fit_from_files(
    map: &Path,
    max_torque: &Path,
    drivetrain: Option<&Path>,
    constrained: bool,
) -> Result<FitReport> {
    fit_files(map, max_torque, drivetrain, &FitSettings { constrained, ..FitSettings::default() })
}

/// [`fit_from_files`] with any [`FitSettings`].
pub fn fit_files(
    map: &Path,
    max_torque: &Path,
    drivetrain: Option<&Path>,
    settings: &FitSettings,
) -> Result<FitReport> {
    let engine = EngineMap::from_files(map, max_torque)?;
    let dt = match drivetrain {
        Some(p) => Drivetrain::from_file(p)?,
        None => Drivetrain::truck(),
    };
    fit(&engine, &dt, settings)
}

#[cfg(test)]
mod tests;
