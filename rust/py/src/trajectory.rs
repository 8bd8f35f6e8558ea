//! Trajectory tools: synthesised insect tracks.

use cdpr::trajectory::{self, InsectParams};
use pyo3::prelude::*;

use crate::errors::{config_err, guard};

/// Synthesise an insect-like track and return it as CSV text (t, x, y, z).
#[pyfunction]
#[pyo3(signature = (seed, duration, dt, bounds_min, bounds_max, max_speed, max_acceleration))]
pub(crate) fn synthesize_insect_csv(
    seed: u64,
    duration: f64,
    dt: f64,
    bounds_min: [f64; 3],
    bounds_max: [f64; 3],
    max_speed: f64,
    max_acceleration: f64,
) -> PyResult<String> {
    guard(|| {
        let params = InsectParams::new(seed, duration, dt, bounds_min, bounds_max, max_speed, max_acceleration)
            .map_err(config_err)?;
        Ok(trajectory::track_to_csv(&trajectory::synthesize_insect(&params)))
    })
}
