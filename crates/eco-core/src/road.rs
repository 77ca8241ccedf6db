//! Road grade profiles theta(s) (rad) along the road coordinate s (m), and elevation.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{EcoError, Result};

/// A road grade profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Road {
    /// theta(s) = theta0 + sum_k a_k sin(2 pi s / l_k).
    Sines {
        /// The profile's name (`flat`, `rolling`, `steep` or the caller's).
        name: String,
        /// Constant grade theta0 (rad).
        theta0: f64,
        /// Amplitudes a_k (rad).
        amplitudes: Vec<f64>,
        /// Wavelengths l_k (m), > 0, one per amplitude.
        wavelengths: Vec<f64>,
    },
    /// Tabulated grade, linearly interpolated in s and held constant beyond the ends.
    /// `elevation` is the integral of tan(grade) from the first point (plus its first value).
    Table {
        /// The profile's name (the file stem for a CSV).
        name: String,
        /// Road coordinate of each point (m), strictly increasing.
        distance: Vec<f64>,
        /// Grade at each point (rad).
        grade: Vec<f64>,
        /// Elevation at each point (m).
        elevation: Vec<f64>,
    },
}

impl Road {
    /// Flat road: theta = 0.
    pub fn flat() -> Self {
        Road::Sines { name: "flat".into(), theta0: 0.0, amplitudes: vec![], wavelengths: vec![] }
    }

    /// The paper's rolling road: a = {0.04, 0.02} rad, l = {2870, 2136} m.
    pub fn rolling() -> Self {
        Road::Sines {
            name: "rolling".into(),
            theta0: 0.0,
            amplitudes: vec![0.04, 0.02],
            wavelengths: vec![2870.0, 2136.0],
        }
    }

    /// The paper's steep road: theta0 = 0.02, a = {0.05, 0.02, 0.01}, l = {2380, 1860, 1430} m.
    pub fn steep() -> Self {
        Road::Sines {
            name: "steep".into(),
            theta0: 0.02,
            amplitudes: vec![0.05, 0.02, 0.01],
            wavelengths: vec![2380.0, 1860.0, 1430.0],
        }
    }

    /// A preset by name: `flat`, `rolling`, `steep`.
    pub fn preset(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "flat" => Ok(Self::flat()),
            "rolling" => Ok(Self::rolling()),
            "steep" => Ok(Self::steep()),
            _ => Err(EcoError::UnknownName { kind: "road", name: name.into(), known: "flat, rolling, steep".into() }),
        }
    }

    /// Any sum of sines; amplitudes in rad, wavelengths in m (> 0).
    pub fn sines(name: &str, theta0: f64, amplitudes: Vec<f64>, wavelengths: Vec<f64>) -> Result<Self> {
        crate::error::finite("road.theta0", theta0)?;
        if amplitudes.len() != wavelengths.len() {
            return Err(EcoError::param(
                "road.amplitudes",
                format!("{} amplitudes but {} wavelengths", amplitudes.len(), wavelengths.len()),
            ));
        }
        for a in &amplitudes {
            crate::error::finite("road.amplitudes", *a)?;
        }
        for l in &wavelengths {
            crate::error::positive("road.wavelengths", *l)?;
        }
        let road = Road::Sines { name: name.into(), theta0, amplitudes, wavelengths };
        road.check_grade_range()?;
        Ok(road)
    }

    /// A tabulated profile from points (distance m, grade rad); distance strictly increasing.
    pub fn from_grade_table(name: &str, distance: Vec<f64>, grade: Vec<f64>) -> Result<Self> {
        Self::check_table(&distance, &grade, "grade")?;
        if let Some(g) = grade.iter().find(|g| g.abs() >= 1.0) {
            return Err(EcoError::param(
                "road.grade",
                format!("{g} rad is not a road grade (|grade| must be < 1 rad)"),
            ));
        }
        let mut elevation = vec![0.0; distance.len()];
        for i in 1..distance.len() {
            let ds = distance[i] - distance[i - 1];
            elevation[i] = elevation[i - 1] + 0.5 * (grade[i].tan() + grade[i - 1].tan()) * ds;
        }
        Ok(Road::Table { name: name.into(), distance, grade, elevation })
    }

    /// A tabulated profile from points (distance m, elevation m): each segment's grade
    /// atan(dh/ds) sits at its midpoint (and at the two ends), so that the interpolated
    /// grade integrates back to the given elevations.
    pub fn from_elevation_table(name: &str, distance: Vec<f64>, elevation: Vec<f64>) -> Result<Self> {
        Self::check_table(&distance, &elevation, "elevation")?;
        let n = distance.len();
        if n < 2 {
            return Err(EcoError::param("road.elevation", "needs at least 2 points to define a grade"));
        }
        let segment_grade = |i: usize| ((elevation[i + 1] - elevation[i]) / (distance[i + 1] - distance[i])).atan();
        let mut d = vec![distance[0]];
        let mut g = vec![segment_grade(0)];
        for i in 0..n - 1 {
            d.push(0.5 * (distance[i] + distance[i + 1]));
            g.push(segment_grade(i));
        }
        d.push(distance[n - 1]);
        g.push(segment_grade(n - 2));
        let mut road = Self::from_grade_table(name, d, g)?;
        if let Road::Table { elevation: e, .. } = &mut road {
            e.iter_mut().for_each(|x| *x += elevation[0]);
        }
        Ok(road)
    }

    /// A tabulated profile from a CSV file with `distance_m` and either `grade_rad` or
    /// `elevation_m`.
    pub fn from_csv(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::error::read_text(path)?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "road".into());
        Self::from_csv_text(&name, &text, path)
    }

    /// As [`Road::from_csv`], from CSV text; `origin` names the source in errors.
    pub fn from_csv_text(name: &str, text: &str, origin: impl AsRef<Path>) -> Result<Self> {
        let origin = origin.as_ref();
        let table = crate::table::read_columns(text, origin, &["distance_m"], &[&["grade_rad", "elevation_m"]])?;
        let distance = table.column("distance_m").to_vec();
        if distance.windows(2).any(|w| w[1] <= w[0]) {
            let i = distance.windows(2).position(|w| w[1] <= w[0]).unwrap_or(0);
            return Err(EcoError::data(origin, Some(table.line_of(i + 1)), "distance_m must be strictly increasing"));
        }
        if table.has("grade_rad") {
            let grade = table.column("grade_rad");
            if let Some(i) = grade.iter().position(|g| g.abs() >= 1.0) {
                let reason = format!("grade_rad {} is not a road grade (|grade| must be < 1 rad)", grade[i]);
                return Err(EcoError::data(origin, Some(table.line_of(i)), reason));
            }
            Self::from_grade_table(name, distance, grade.to_vec())
        } else {
            if distance.len() < 2 {
                return Err(EcoError::data(origin, None, "an elevation profile needs at least 2 rows"));
            }
            Self::from_elevation_table(name, distance, table.column("elevation_m").to_vec())
        }
    }

    fn check_table(distance: &[f64], values: &[f64], what: &str) -> Result<()> {
        if distance.is_empty() {
            return Err(EcoError::param(format!("road.{what}"), "the table has no points"));
        }
        if distance.len() > crate::limits::MAX_TABLE_ROWS {
            return Err(EcoError::param(
                format!("road.{what}"),
                format!("{} points; at most {}", distance.len(), crate::limits::MAX_TABLE_ROWS),
            ));
        }
        if distance.len() != values.len() {
            return Err(EcoError::param(format!("road.{what}"), "distance and values differ in length"));
        }
        if distance.iter().chain(values).any(|x| !x.is_finite()) {
            return Err(EcoError::param(format!("road.{what}"), "the table holds a non-finite value"));
        }
        if distance.windows(2).any(|w| w[1] <= w[0]) {
            return Err(EcoError::param("road.distance", "must be strictly increasing"));
        }
        Ok(())
    }

    fn check_grade_range(&self) -> Result<()> {
        if let Road::Sines { theta0, amplitudes, .. } = self {
            let bound = theta0.abs() + amplitudes.iter().map(|a| a.abs()).sum::<f64>();
            if bound >= 1.0 {
                return Err(EcoError::param(
                    "road.amplitudes",
                    format!("the grade can reach {bound} rad (must stay < 1 rad)"),
                ));
            }
        }
        Ok(())
    }

    /// The profile's name.
    pub fn name(&self) -> &str {
        match self {
            Road::Sines { name, .. } | Road::Table { name, .. } => name,
        }
    }

    /// Grade theta(s) (rad).
    pub fn grade(&self, s: f64) -> f64 {
        match self {
            Road::Sines { theta0, amplitudes, wavelengths, .. } => {
                sum_of_sines(*theta0, amplitudes, wavelengths, |a, l| a * (std::f64::consts::TAU * s / l).sin())
            }
            Road::Table { distance, grade, .. } => interpolate(distance, grade, s).0,
        }
    }

    /// d theta / ds (rad/m): exact for sines, the segment slope for tables (0 beyond the ends).
    pub fn grade_derivative(&self, s: f64) -> f64 {
        match self {
            Road::Sines { amplitudes, wavelengths, .. } => sum_of_sines(0.0, amplitudes, wavelengths, |a, l| {
                let w = std::f64::consts::TAU / l;
                a * w * (w * s).cos()
            }),
            Road::Table { distance, grade, .. } => interpolate(distance, grade, s).1,
        }
    }

    /// d^2 theta / ds^2 (rad/m^2): exact for sines, 0 for tables (piecewise linear).
    pub fn grade_second_derivative(&self, s: f64) -> f64 {
        match self {
            Road::Sines { amplitudes, wavelengths, .. } => sum_of_sines(0.0, amplitudes, wavelengths, |a, l| {
                let w = std::f64::consts::TAU / l;
                -(a * w * w * (w * s).sin())
            }),
            Road::Table { .. } => 0.0,
        }
    }

    /// Elevation h(s) = integral of tan(theta) from s = 0 (sines: h(0) = 0) or, for tables,
    /// from the first point (at the table's first elevation) (m).
    pub fn elevation(&self, s: f64) -> f64 {
        match self {
            Road::Sines { amplitudes, .. } if amplitudes.is_empty() => s * self.grade(0.0).tan(),
            Road::Sines { .. } => self.elevation_change(0.0, s),
            Road::Table { distance, grade, elevation, .. } => {
                let n = distance.len();
                if s <= distance[0] {
                    return elevation[0] + (s - distance[0]) * grade[0].tan();
                }
                if s >= distance[n - 1] {
                    return elevation[n - 1] + (s - distance[n - 1]) * grade[n - 1].tan();
                }
                let i = distance.partition_point(|&d| d <= s) - 1;
                let x = s - distance[i];
                let g = self.grade(s);
                elevation[i] + 0.5 * (grade[i].tan() + g.tan()) * x
            }
        }
    }
}

impl Road {
    /// h(to) - h(from) (m): for a long road's successive positions far cheaper than two
    /// [`Road::elevation`] calls (each integrates from s = 0).
    pub fn elevation_change(&self, from: f64, to: f64) -> f64 {
        match self {
            Road::Sines { amplitudes, .. } if !amplitudes.is_empty() => {
                // Composite Simpson with panels of at most 10 m: the shortest wavelength in
                // use is over 1 km, so this is accurate to well below a millimetre.
                let panels = (((to - from).abs() / 10.0).ceil() as usize).max(1) * 2;
                let h = (to - from) / panels as f64;
                let f = |x: f64| self.grade(x).tan();
                let mut acc = f(from) + f(to);
                for k in 1..panels {
                    acc += f(from + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
                }
                acc * h / 3.0
            }
            _ => self.elevation(to) - self.elevation(from),
        }
    }
}

/// Linear interpolation with constant extrapolation: (value, slope).
fn interpolate(x: &[f64], y: &[f64], at: f64) -> (f64, f64) {
    let n = x.len();
    if n == 1 || at <= x[0] {
        return (y[0], 0.0);
    }
    if at >= x[n - 1] {
        return (y[n - 1], 0.0);
    }
    let i = x.partition_point(|&d| d <= at) - 1;
    let slope = (y[i + 1] - y[i]) / (x[i + 1] - x[i]);
    (y[i] + slope * (at - x[i]), slope)
}

/// `start` plus `term(amplitude, wavelength)` of each sine, added in their order: the grade of
/// a sum of sines and its derivatives.
fn sum_of_sines(start: f64, amplitudes: &[f64], wavelengths: &[f64], term: impl Fn(f64, f64) -> f64) -> f64 {
    amplitudes.iter().zip(wavelengths).fold(start, |sum, (a, l)| sum + term(*a, *l))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steep_grade_matches_its_formula() {
        let r = Road::steep();
        let s: f64 = 1234.5;
        let tau = std::f64::consts::TAU;
        let expected =
            0.02 + 0.05 * (tau * s / 2380.0).sin() + 0.02 * (tau * s / 1860.0).sin() + 0.01 * (tau * s / 1430.0).sin();
        assert!((r.grade(s) - expected).abs() < 1e-15);
    }

    /// Asserts that `derivative` is the central difference of `f` (step `h`) within `tol`
    /// along the rolling and the steep road.
    fn assert_central_difference(f: fn(&Road, f64) -> f64, derivative: fn(&Road, f64) -> f64, h: f64, tol: f64) {
        for road in [Road::rolling(), Road::steep()] {
            for s in [0.0, 100.0, 777.7, 5000.0] {
                let fd = (f(&road, s + h) - f(&road, s - h)) / (2.0 * h);
                assert!((derivative(&road, s) - fd).abs() < tol, "{} at s = {s}", road.name());
            }
        }
    }

    #[test]
    fn grade_derivative_matches_central_differences() {
        assert_central_difference(Road::grade, Road::grade_derivative, 1e-3, 1e-9);
    }

    #[test]
    fn grade_second_derivative_matches_central_differences() {
        assert_central_difference(Road::grade_derivative, Road::grade_second_derivative, 1e-2, 1e-11);
    }

    #[test]
    fn elevation_of_a_constant_grade_is_linear() {
        let r = Road::sines("c", 0.03, vec![], vec![]).unwrap();
        assert!((r.elevation(1000.0) - 1000.0 * 0.03f64.tan()).abs() < 1e-9);
        // Elevation of a sine integrates back to its grade.
        let r = Road::rolling();
        let h = 0.5;
        let d = (r.elevation(800.0 + h) - r.elevation(800.0 - h)) / (2.0 * h);
        assert!((d - r.grade(800.0).tan()).abs() < 1e-6);
    }

    #[test]
    fn elevation_change_is_the_difference_of_elevations() {
        for road in
            [Road::steep(), Road::from_grade_table("t", vec![0.0, 100.0, 300.0], vec![0.0, 0.05, -0.02]).unwrap()]
        {
            for (a, b) in [(0.0, 3.0), (1234.5, 1236.0), (5000.0, 4990.0), (-20.0, 250.0)] {
                let d = road.elevation(b) - road.elevation(a);
                assert!((road.elevation_change(a, b) - d).abs() < 1e-6, "{}: {a}..{b}", road.name());
            }
        }
    }

    #[test]
    fn elevation_table_round_trips() {
        let d: Vec<f64> = (0..=10).map(|i| i as f64 * 100.0).collect();
        let h: Vec<f64> = d.iter().map(|x| 5.0 + 0.02 * x).collect();
        let road = Road::from_elevation_table("t", d, h).unwrap();
        assert!((road.grade(450.0) - 0.02f64.atan()).abs() < 1e-12);
        assert!((road.elevation(1000.0) - 25.0).abs() < 1e-9);
    }
}
