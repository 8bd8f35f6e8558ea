//! `PidController`: the PID baseline of one env, and the shipped PID settings.

use std::sync::Arc;

use cdpr::control::DEFAULT_PID_YAML;
use cdpr::robot::to_coords;
use cdpr::{PidConfig, PidController};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyType};

use crate::convert::{from_value, to_value, vec3_from, Reduced};
use crate::errors::{control_err, guard, snapshot_err, ConfigError};
use crate::robot::PyRobot;

/// The PID baseline for one env (see `cdpr::control`). Pickled (and copied) as its robot,
/// its settings and its state (`cdpr::snapshot`).
#[pyclass(name = "PidController", module = "marl._core")]
pub(crate) struct PyPidController {
    inner: PidController,
    actions: Vec<f64>,
    robot: Py<PyRobot>,
}

/// The shipped PID settings with `overrides`, validated.
pub(crate) fn pid_settings(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<PidConfig> {
    let overrides = overrides.map(|d| to_value(d.as_any(), "")).transpose()?;
    PidConfig::shipped(overrides.as_ref()).map_err(|e| ConfigError::new_err(format!("pid: {e}")))
}

/// A PID for `robot` with the shipped settings and `overrides`, seeded `seed`.
pub(crate) fn new_pid(robot: &PyRobot, overrides: Option<&Bound<'_, PyDict>>, seed: u64) -> PyResult<PidController> {
    PidController::new(Arc::clone(&robot.inner), pid_settings(overrides)?, seed)
        .map_err(|e| ConfigError::new_err(format!("pid: {e}")))
}

#[pymethods]
impl PyPidController {
    #[new]
    #[pyo3(signature = (robot, overrides=None, seed=0))]
    fn new(robot: Bound<'_, PyRobot>, overrides: Option<&Bound<'_, PyDict>>, seed: u64) -> PyResult<Self> {
        guard(|| Self::with_config(robot, pid_settings(overrides)?, seed))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py, (Py<PyRobot>, String)>> {
        guard(|| {
            let py = slf.py();
            let this = slf.borrow();
            let config = serde_norway::to_string(this.inner.config())
                .map_err(|e| PyRuntimeError::new_err(format!("cannot serialise PID config: {e}")))?;
            let state = this.inner.save_state().map_err(snapshot_err)?;
            let args = (this.robot.clone_ref(py), config);
            Ok((slf.get_type().getattr("_from_config")?, args, PyBytes::new(py, &state)))
        })
    }

    /// A controller with the settings of a PID YAML (what `__reduce__` gives).
    #[classmethod]
    fn _from_config(_cls: &Bound<'_, PyType>, robot: Bound<'_, PyRobot>, config: &str) -> PyResult<Self> {
        guard(|| {
            let config =
                PidConfig::from_yaml_str(config, None).map_err(|e| ConfigError::new_err(format!("pid: {e}")))?;
            Self::with_config(robot, config, 0)
        })
    }

    /// Continue from the state bytes of `__reduce__` (ValueError for bytes of another
    /// controller or version, or damaged ones; the controller is then unchanged).
    fn __setstate__(&mut self, state: &[u8]) -> PyResult<()> {
        guard(|| self.inner.restore_state(state).map_err(snapshot_err))
    }

    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) {
        self.inner.reset(seed);
    }

    /// Normalised actions (n,) from measured cable lengths (n,) m, winding speeds (n,)
    /// rps and the target position (dof,) m; `fault_kind` (n,), the env's output, tells a
    /// controller with `known_faults` which cables failed.
    #[pyo3(signature = (cable_length, winding_speed, target_position, fault_kind=None))]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        cable_length: PyReadonlyArray1<'py, f64>,
        winding_speed: PyReadonlyArray1<'py, f64>,
        target_position: PyReadonlyArray1<'py, f64>,
        fault_kind: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let dof = self.inner.robot().dof;
            let target = vec3_from(target_position.as_slice()?, dof, "target_position")?;
            if let Some(kinds) = &fault_kind {
                self.inner.set_faults(kinds.as_slice()?).map_err(control_err)?;
            }
            self.inner
                .act(cable_length.as_slice()?, winding_speed.as_slice()?, &target, &mut self.actions)
                .map_err(control_err)?;
            Ok(PyArray1::from_slice(py, &self.actions))
        })
    }

    /// Pose estimate of the last step (FK plus configured bias and noise), m.
    #[getter]
    fn pose_estimate<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, to_coords(&self.inner.pose_estimate(), self.inner.robot().dof))
    }
    /// End-effector velocity command of the last step, m/s.
    #[getter]
    fn velocity_command<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, to_coords(&self.inner.velocity_command(), self.inner.robot().dof))
    }
    /// Currents the last command asks for at the measured winding speeds, A.
    #[getter]
    fn commanded_current<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.commanded_current())
    }
    /// Steps of this episode where the QP fell back to per-cable clipping.
    #[getter]
    fn qp_fallbacks(&self) -> usize {
        self.inner.qp_fallbacks()
    }
}

impl PyPidController {
    fn with_config(robot: Bound<'_, PyRobot>, config: PidConfig, seed: u64) -> PyResult<Self> {
        let r = robot.get();
        let inner = PidController::new(Arc::clone(&r.inner), config, seed)
            .map_err(|e| ConfigError::new_err(format!("pid: {e}")))?;
        let actions = vec![0.0; r.inner.n_cables()];
        Ok(Self { inner, actions, robot: robot.unbind() })
    }
}

/// The shipped PID settings with `overrides`, validated, as a dict.
#[pyfunction]
#[pyo3(signature = (overrides=None))]
pub(crate) fn pid_config<'py>(py: Python<'py>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let value = serde_norway::to_value(pid_settings(overrides)?)
            .map_err(|e| PyRuntimeError::new_err(format!("cannot serialise PID config: {e}")))?;
        from_value(py, &value)
    })
}

/// The shipped PID settings file (configs/controllers/pid.yaml), as text.
#[pyfunction]
pub(crate) fn default_pid_yaml() -> &'static str {
    DEFAULT_PID_YAML
}
