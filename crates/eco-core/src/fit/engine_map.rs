//! An engine's brake-specific fuel consumption (BSFC) map on a regular engine-speed x torque
//! grid, with its full-load torque curve, and bilinear interpolation.
//!
//! File formats (CSV with a header row, SI units; see `data/engines/README.md`):
//! - map, long format: `speed_rad_s,torque_nm,bsfc_g_per_kwh`, one row per grid point, the
//!   grid listed in order with one axis varying fastest (either one), both ascending;
//! - full-load curve: `speed_rad_s,max_torque_nm`, speeds strictly increasing.

use std::path::{Path, PathBuf};

use crate::error::{EcoError, Result};
use crate::table::read_columns;

/// Relative tolerance on the spacing of a regular axis (fraction of the step).
const SPACING_TOLERANCE: f64 = 1e-6;

/// A BSFC map (g/kWh) on a regular speed (rad/s) x torque (N m) grid and the engine's
/// full-load torque curve.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineMap {
    speeds: Vec<f64>,
    torques: Vec<f64>,
    /// BSFC, speed-major: `bsfc[i * torques.len() + j]` at (speeds[i], torques[j]).
    bsfc: Vec<f64>,
    /// Full-load curve: strictly increasing speeds (rad/s) and torques (N m).
    full_load_speed: Vec<f64>,
    full_load_torque: Vec<f64>,
}

/// Which grid axis varies fastest down the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fast {
    Speed,
    Torque,
}

impl EngineMap {
    /// Builds a map from its axes, the speed-major BSFC values and the full-load curve.
    /// The axes must be regular and strictly increasing; every BSFC value finite and > 0.
    pub fn new(
        speeds: Vec<f64>,
        torques: Vec<f64>,
        bsfc: Vec<f64>,
        full_load_speed: Vec<f64>,
        full_load_torque: Vec<f64>,
    ) -> Result<Self> {
        check_axis("engine_map.speeds", &speeds).map_err(|(_, r)| EcoError::param("engine_map.speeds", r))?;
        check_axis("engine_map.torques", &torques).map_err(|(_, r)| EcoError::param("engine_map.torques", r))?;
        if bsfc.len() != speeds.len() * torques.len() {
            return Err(EcoError::param(
                "engine_map.bsfc",
                format!(
                    "has {} values, the {}x{} grid needs {}",
                    bsfc.len(),
                    speeds.len(),
                    torques.len(),
                    speeds.len() * torques.len()
                ),
            ));
        }
        if let Some(k) = bsfc.iter().position(|b| !(b.is_finite() && *b > 0.0)) {
            return Err(EcoError::param(
                "engine_map.bsfc",
                format!("value {k} is {}, must be finite and > 0", bsfc[k]),
            ));
        }
        check_full_load(&full_load_speed, &full_load_torque)
            .map_err(|(_, r)| EcoError::param("engine_map.full_load", r))?;
        Ok(EngineMap { speeds, torques, bsfc, full_load_speed, full_load_torque })
    }

    /// Reads the map and the full-load curve from their CSV files.
    pub fn from_files(map: impl AsRef<Path>, full_load: impl AsRef<Path>) -> Result<Self> {
        let (map, full_load) = (map.as_ref(), full_load.as_ref());
        use crate::error::read_text;
        Self::from_csv_str(&read_text(map)?, map, &read_text(full_load)?, full_load)
    }

    /// Parses the two CSV texts; `map_origin` and `full_load_origin` name them in errors.
    pub fn from_csv_str(
        map_text: &str,
        map_origin: &Path,
        full_load_text: &str,
        full_load_origin: &Path,
    ) -> Result<Self> {
        let (speeds, torques, bsfc) = parse_map(map_text, map_origin)?;
        let (fs, ft) = parse_full_load(full_load_text, full_load_origin)?;
        Ok(EngineMap { speeds, torques, bsfc, full_load_speed: fs, full_load_torque: ft })
    }

    /// The truck engine shipped with ecotraj (`data/engines/truck_*.csv`, embedded at build time).
    pub fn truck() -> Self {
        Self::from_csv_str(
            include_str!("../../data/engines/truck_bsfc_map.csv"),
            Path::new("data/engines/truck_bsfc_map.csv"),
            include_str!("../../data/engines/truck_max_torque.csv"),
            Path::new("data/engines/truck_max_torque.csv"),
        )
        .expect("the shipped truck map is valid")
    }

    /// Speed axis (rad/s).
    pub fn speeds(&self) -> &[f64] {
        &self.speeds
    }

    /// Torque axis (N m).
    pub fn torques(&self) -> &[f64] {
        &self.torques
    }

    /// BSFC (g/kWh) at grid point (speed index `i`, torque index `j`).
    pub fn grid_bsfc(&self, i: usize, j: usize) -> f64 {
        self.bsfc[i * self.torques.len() + j]
    }

    /// The full-load curve as (speeds rad/s, torques N m).
    pub fn full_load(&self) -> (&[f64], &[f64]) {
        (&self.full_load_speed, &self.full_load_torque)
    }

    /// Whether (speed, torque) lies on the map's grid rectangle.
    pub fn covers(&self, speed: f64, torque: f64) -> bool {
        let (s, t) = (&self.speeds, &self.torques);
        speed >= s[0] && speed <= s[s.len() - 1] && torque >= t[0] && torque <= t[t.len() - 1]
    }

    /// Bilinear interpolation of the BSFC (g/kWh); `None` outside the grid.
    pub fn bsfc(&self, speed: f64, torque: f64) -> Option<f64> {
        if !self.covers(speed, torque) {
            return None;
        }
        let (i, fx) = cell(&self.speeds, speed);
        let (j, fy) = cell(&self.torques, torque);
        let b = |i, j| self.grid_bsfc(i, j);
        Some(
            b(i, j) * (1.0 - fx) * (1.0 - fy)
                + b(i + 1, j) * fx * (1.0 - fy)
                + b(i, j + 1) * (1.0 - fx) * fy
                + b(i + 1, j + 1) * fx * fy,
        )
    }

    /// Bilinear BSFC (g/kWh) at (speed, torque) moved onto the grid rectangle first: outside
    /// the map, the value at the nearest edge. Only [`Sampling::PaperCode`] uses it (the
    /// authors' interpolant held its edge values beyond the grid); Algorithm 1 proper never
    /// leaves the map.
    ///
    /// [`Sampling::PaperCode`]: super::gears::Sampling::PaperCode
    pub fn bsfc_clamped(&self, speed: f64, torque: f64) -> f64 {
        let (s, t) = (&self.speeds, &self.torques);
        let w = speed.clamp(s[0], s[s.len() - 1]);
        let q = torque.clamp(t[0], t[t.len() - 1]);
        self.bsfc(w, q).expect("a point clamped onto the grid is on it")
    }

    /// Full-load torque (N m) at `speed`, linear between the curve's points; `None` outside
    /// the curve's speed range.
    pub fn max_torque(&self, speed: f64) -> Option<f64> {
        let s = &self.full_load_speed;
        if !(speed >= s[0] && speed <= s[s.len() - 1]) {
            return None;
        }
        let k = s.partition_point(|&x| x <= speed).clamp(1, s.len() - 1) - 1;
        let f = (speed - s[k]) / (s[k + 1] - s[k]);
        Some(self.full_load_torque[k] + f * (self.full_load_torque[k + 1] - self.full_load_torque[k]))
    }
}

/// Index of the cell holding `x` on a regular axis and the fraction within it.
fn cell(axis: &[f64], x: f64) -> (usize, f64) {
    let n = axis.len();
    let step = (axis[n - 1] - axis[0]) / (n - 1) as f64;
    let i = (((x - axis[0]) / step).floor().max(0.0) as usize).min(n - 2);
    let f = ((x - axis[i]) / (axis[i + 1] - axis[i])).clamp(0.0, 1.0);
    (i, f)
}

/// At least two points, strictly increasing, regular spacing. On failure, the index of the
/// offending point and the reason.
fn check_axis(name: &str, axis: &[f64]) -> std::result::Result<(), (usize, String)> {
    if axis.len() < 2 {
        return Err((0, format!("{name} needs at least 2 grid values, got {}", axis.len())));
    }
    if let Some(k) = axis.iter().position(|x| !x.is_finite()) {
        return Err((k, format!("{name} value {} is not finite", axis[k])));
    }
    for k in 1..axis.len() {
        if axis[k] <= axis[k - 1] {
            return Err((k, format!("{name} is not increasing: {} after {}", axis[k], axis[k - 1])));
        }
    }
    let n = axis.len();
    let step = (axis[n - 1] - axis[0]) / (n - 1) as f64;
    for k in 1..n {
        let expected = axis[0] + step * k as f64;
        if (axis[k] - expected).abs() > SPACING_TOLERANCE * step {
            return Err((
                k,
                format!("{name} is irregular: {} where a regular grid of step {step} has {expected}", axis[k]),
            ));
        }
    }
    Ok(())
}

fn check_full_load(speed: &[f64], torque: &[f64]) -> std::result::Result<(), (usize, String)> {
    if speed.len() < 2 || speed.len() != torque.len() {
        return Err((0, format!("the full-load curve needs at least 2 (speed, torque) points, got {}", speed.len())));
    }
    for k in 1..speed.len() {
        if speed[k] <= speed[k - 1] {
            return Err((k, format!("speeds are not increasing: {} after {}", speed[k], speed[k - 1])));
        }
    }
    if let Some(k) = torque.iter().position(|t| !(t.is_finite() && *t >= 0.0)) {
        return Err((k, format!("torque {} must be finite and >= 0", torque[k])));
    }
    if let Some(k) = speed.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err((k, format!("speed {} must be finite and >= 0", speed[k])));
    }
    Ok(())
}

fn parse_map(text: &str, origin: &Path) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let cols = read_columns(text, origin, &["speed_rad_s", "torque_nm", "bsfc_g_per_kwh"], &[])?;
    let (sp, tq, bs) = (cols.column("speed_rad_s"), cols.column("torque_nm"), cols.column("bsfc_g_per_kwh"));
    let n = cols.rows();
    let err = |row: usize, reason: String| EcoError::data(PathBuf::from(origin), Some(cols.line_of(row)), reason);
    for k in 0..n {
        if bs[k] <= 0.0 {
            return Err(err(k, format!("bsfc_g_per_kwh must be > 0, got {}", bs[k])));
        }
        if k > 0 && sp[k] == sp[k - 1] && tq[k] == tq[k - 1] {
            return Err(err(k, format!("duplicated point (speed {}, torque {})", sp[k], tq[k])));
        }
    }
    if n < 4 {
        return Err(err(n - 1, format!("a map needs at least a 2x2 grid, got {n} rows")));
    }
    let fast = if tq[1] == tq[0] {
        Fast::Speed
    } else if sp[1] == sp[0] {
        Fast::Torque
    } else {
        return Err(err(1, "the grid must be listed with one axis varying fastest: speed and torque both change between the first two rows".into()));
    };
    let (f, s, fname, sname) = match fast {
        Fast::Speed => (sp, tq, "speed_rad_s", "torque_nm"),
        Fast::Torque => (tq, sp, "torque_nm", "speed_rad_s"),
    };
    // The fast axis is the run of rows before the slow value first changes.
    let nf = s.iter().position(|&x| x != s[0]).unwrap_or(n);
    let fast_axis: Vec<f64> = f[..nf].to_vec();
    check_axis(fname, &fast_axis).map_err(|(k, r)| err(k, r))?;
    if n % nf != 0 {
        return Err(err(
            n - 1,
            format!("{n} rows do not make a full grid of rows of {nf} `{fname}` values: points are missing"),
        ));
    }
    let ns = n / nf;
    let mut slow_axis = Vec::with_capacity(ns);
    for b in 0..ns {
        let value = s[b * nf];
        for k in b * nf..(b + 1) * nf {
            if s[k] != value {
                return Err(err(
                    k,
                    format!(
                        "`{sname}` {} inside the block of {sname} = {value}: the grid is incomplete or out of order",
                        s[k]
                    ),
                ));
            }
            let want = fast_axis[k - b * nf];
            if f[k] != want {
                if (0..nf).any(|m| fast_axis[m] == f[k]) {
                    return Err(err(
                        k,
                        format!("`{fname}` {} out of order (expected {want}): duplicated or misplaced point", f[k]),
                    ));
                }
                return Err(err(k, format!("`{fname}` {} is off the grid (expected {want})", f[k])));
            }
        }
        slow_axis.push(value);
    }
    check_axis(sname, &slow_axis).map_err(|(b, r)| err(b * nf, r))?;
    let (speeds, torques) = match fast {
        Fast::Speed => (fast_axis, slow_axis),
        Fast::Torque => (slow_axis, fast_axis),
    };
    let nt = torques.len();
    let mut grid = vec![0.0; speeds.len() * nt];
    for k in 0..n {
        let (i, j) = match fast {
            Fast::Speed => (k % nf, k / nf),
            Fast::Torque => (k / nf, k % nf),
        };
        grid[i * nt + j] = bs[k];
    }
    Ok((speeds, torques, grid))
}

fn parse_full_load(text: &str, origin: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let cols = read_columns(text, origin, &["speed_rad_s", "max_torque_nm"], &[])?;
    let (s, t) = (cols.column("speed_rad_s").to_vec(), cols.column("max_torque_nm").to_vec());
    check_full_load(&s, &t).map_err(|(k, r)| EcoError::data(origin, Some(cols.line_of(k)), r))?;
    Ok((s, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CURVE: &str = "speed_rad_s,max_torque_nm\n0,100\n10,200\n";

    fn parse(map: &str) -> Result<EngineMap> {
        EngineMap::from_csv_str(map, Path::new("m.csv"), CURVE, Path::new("c.csv"))
    }

    fn small() -> String {
        // speed fastest: speeds 1,2,3; torques 0,10.
        let mut s = String::from("speed_rad_s,torque_nm,bsfc_g_per_kwh\n");
        for t in [0.0, 10.0] {
            for w in [1.0, 2.0, 3.0] {
                s += &format!("{w},{t},{}\n", 100.0 + w + t);
            }
        }
        s
    }

    fn message(r: Result<EngineMap>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn interpolation_reproduces_grid_points_and_is_bilinear() {
        let m = EngineMap::truck();
        assert_eq!((m.speeds().len(), m.torques().len()), (100, 100));
        for i in [0, 1, 37, 98, 99] {
            for j in [0, 5, 50, 99] {
                let (w, t) = (m.speeds()[i], m.torques()[j]);
                let b = m.bsfc(w, t).unwrap();
                assert!((b - m.grid_bsfc(i, j)).abs() <= 1e-9 * b, "({i},{j}) {b} vs {}", m.grid_bsfc(i, j));
            }
        }
        // At a cell centre, the mean of its four corners.
        let (w, t) = ((m.speeds()[10] + m.speeds()[11]) / 2.0, (m.torques()[20] + m.torques()[21]) / 2.0);
        let mean = (m.grid_bsfc(10, 20) + m.grid_bsfc(11, 20) + m.grid_bsfc(10, 21) + m.grid_bsfc(11, 21)) / 4.0;
        assert!((m.bsfc(w, t).unwrap() - mean).abs() < 1e-9);
        assert_eq!(m.bsfc(m.speeds()[0] - 1.0, 100.0), None);
        assert_eq!(m.bsfc(300.0, 725.0), None);
        // Full-load curve: its points, linear between them, none outside.
        let (fs, ft) = m.full_load();
        assert_eq!(m.max_torque(fs[3]), Some(ft[3]));
        assert!((m.max_torque(0.5 * (fs[3] + fs[4])).unwrap() - 0.5 * (ft[3] + ft[4])).abs() < 1e-12);
        assert_eq!(m.max_torque(fs[0] - 0.1), None);
    }

    #[test]
    fn either_axis_may_vary_fastest() {
        let a = parse(&small()).unwrap();
        let mut s = String::from("speed_rad_s,torque_nm,bsfc_g_per_kwh\n");
        for w in [1.0, 2.0, 3.0] {
            for t in [0.0, 10.0] {
                s += &format!("{w},{t},{}\n", 100.0 + w + t);
            }
        }
        let b = parse(&s).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.bsfc(2.5, 5.0), Some(100.0 + 2.5 + 5.0));
    }

    #[test]
    fn bad_maps_get_clear_errors() {
        let good = small();
        let cases: Vec<(String, &str)> = vec![
            (String::new(), "m.csv"),
            ("speed_rad_s,torque_nm,bsfc_g_per_kwh\n".into(), "no data rows"),
            (good.replace("bsfc_g_per_kwh", "bsfc"), "missing column `bsfc_g_per_kwh`"),
            (good.replace("2,10,112", "2,10,NaN"), "line 6"),
            (good.replace("2,0,102", "2,0,nan"), "not finite"),
            (good.replace("2,0,102", "0.5,0,102"), "not increasing"),
            (good.replace("3,0,103", "3.5,0,103"), "irregular"),
            (good.replace("3,0,103\n", "2,0,102\n"), "duplicated point"),
            (good.replace("2,10,112\n", ""), "missing"),
            (
                good.replace("1,10,111", "1,0,111").replace("2,10,112", "2,0,112").replace("3,10,113", "3,0,113"),
                "line 5",
            ),
            (good.replace("3,10,113", "2,10,113"), "duplicated"),
            (good.replace("2,10,112", "2,10,-1"), "must be > 0"),
        ];
        for (text, expect) in cases {
            let e = message(parse(&text));
            assert!(e.contains(expect), "expected `{expect}` in: {e}\n{text}");
            assert!(e.contains("m.csv"), "names the file: {e}");
        }
        // The full-load curve: non-monotone speeds, missing column.
        let e = EngineMap::from_csv_str(
            &good,
            Path::new("m.csv"),
            "speed_rad_s,max_torque_nm\n0,1\n5,2\n4,3\n",
            Path::new("c.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("c.csv") && e.contains("line 4") && e.contains("not increasing"), "{e}");
        let e = EngineMap::from_csv_str(&good, Path::new("m.csv"), "speed_rad_s,torque\n0,1\n", Path::new("c.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing column `max_torque_nm`"), "{e}");
        // Programmatic construction.
        let e = EngineMap::new(vec![1.0, 2.0, 4.0], vec![0.0, 1.0], vec![1.0; 6], vec![0.0, 1.0], vec![1.0, 1.0])
            .unwrap_err();
        assert!(matches!(e, EcoError::InvalidParameter { .. }) && e.to_string().contains("irregular"), "{e}");
        let e = EngineMap::new(
            vec![1.0, 2.0],
            vec![0.0, 1.0],
            vec![1.0, f64::NAN, 1.0, 1.0],
            vec![0.0, 1.0],
            vec![1.0, 1.0],
        )
        .unwrap_err();
        assert!(e.to_string().contains("engine_map.bsfc"), "{e}");
    }
}
