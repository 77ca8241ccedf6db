//! The documented input limits (README, "Limits and failure behaviour"). Sizes are checked
//! before anything is allocated, so that no input can exhaust memory; physical parameters
//! outside these ranges are refused as meaningless.

use crate::error::{EcoError, Result};

/// Data rows of a table file (cycle, road), points of a cycle or a road table.
pub const MAX_TABLE_ROWS: usize = 1_000_000;
/// Steps of dt over a cycle's whole duration (the leader's resampled trace), hence the
/// steps of any run on it.
pub const MAX_STEPS: usize = 1_000_000;
/// Stages of a horizon (horizon / dt): 200 s at dt = 0.1 s. A planner's set-up for a new
/// horizon length is one block of work that cannot stop part way (about 0.2 s here, 1 s at
/// 10^4 stages).
pub const MAX_STAGES: usize = 2_000;
/// Steps of the whole-window optimum's window (one sparse problem over all of them).
pub const MAX_WINDOW_STEPS: usize = 100_000;
/// Numbers kept by `record_problems_every` (recorded problems x 3 arrays x stages).
pub const MAX_RECORDED_VALUES: usize = 10_000_000;
/// The step dt (s): at most 1 s (the jerk and comfort limits are per step).
pub const MAX_DT: f64 = 1.0;

/// Physical ranges of a vehicle's parameters, (name, low, high, unit); `low` is exclusive
/// where it is 0 and the parameter must be positive (see `Vehicle::validate`).
pub const VEHICLE_RANGES: [(&str, f64, f64, &str); 9] = [
    ("vehicle.mass", 50.0, 100_000.0, "kg"),
    ("vehicle.frontal_area", 0.1, 50.0, "m^2"),
    ("vehicle.air_density", 0.1, 5.0, "kg/m^3"),
    ("vehicle.drag_coefficient", 0.01, 5.0, "-"),
    ("vehicle.rolling_resistance", 0.0, 1.0, "-"),
    ("vehicle.gravity", 1.0, 30.0, "m/s^2"),
    ("vehicle.v_max", 0.1, 150.0, "m/s"),
    ("vehicle.u_max", 0.01, 50.0, "m/s^2"),
    ("vehicle.b_max", 0.01, 50.0, "m/s^2"),
];

/// The largest magnitude of a fuel-model coefficient o_k, c_k and of the idle rate (ml/s per
/// unit): the fitted models are below 1; this keeps F finite at any speed and traction the
/// limits allow.
pub const MAX_FUEL_COEFFICIENT: f64 = 1_000.0;

/// `value` within [low, high] of the named range of [`VEHICLE_RANGES`].
pub(crate) fn in_vehicle_range(name: &str, value: f64) -> Result<()> {
    let (_, low, high, unit) =
        VEHICLE_RANGES.iter().find(|r| r.0 == name).copied().expect("every checked parameter has a range");
    if value.is_finite() && value >= low && value <= high {
        Ok(())
    } else {
        Err(EcoError::param(name, format!("must lie in [{low}, {high}] {unit}, got {value}")))
    }
}

/// A count derived from floats (duration / dt, horizon / dt) checked against `max` before
/// it is used as a size: a non-finite or huge quotient is refused, never cast.
pub(crate) fn count(name: &str, quotient: f64, max: usize, what: &str) -> Result<usize> {
    if !(quotient.is_finite() && quotient >= 0.0 && quotient <= max as f64) {
        return Err(EcoError::param(
            name,
            format!("{what} would be {quotient:.4e}; at most {max} are allowed (README: Limits and failure behaviour)"),
        ));
    }
    Ok(quotient as usize)
}
