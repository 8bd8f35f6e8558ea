//! Trajectory tools: synthesised insect tracks.

use cdpr::robot::Aabb;
use cdpr::{trajectory, Vec3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::guard;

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
        for (name, v) in
            [("duration", duration), ("dt", dt), ("max_speed", max_speed), ("max_acceleration", max_acceleration)]
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(PyValueError::new_err(format!("{name} must be positive and finite, got {v}")));
            }
        }
        let bounds = Aabb { min: Vec3::from(bounds_min), max: Vec3::from(bounds_max) };
        if (0..3).any(|i| bounds.min[i].partial_cmp(&bounds.max[i]) != Some(std::cmp::Ordering::Less)) {
            return Err(PyValueError::new_err(format!(
                "bounds_min {bounds_min:?} must be below bounds_max {bounds_max:?}"
            )));
        }
        let params = trajectory::InsectParams { duration, dt, bounds, max_speed, max_acceleration, seed };
        Ok(trajectory::track_to_csv(&trajectory::synthesize_insect(&params)))
    })
}
