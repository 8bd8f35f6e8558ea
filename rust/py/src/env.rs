//! `Env`: one robot following one trajectory.

use std::sync::Arc;

use cdpr::{Env, EnvError, EnvOptions};
use numpy::{Element, PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::exceptions::PyValueError;
use pyo3::types::{PyBytes, PyDict, PyList, PyString};

use crate::batch::output_views;
use crate::convert::Reduced;
use crate::errors::{config_err, env_err, guard, snapshot_err};
use crate::infos::{cable_infos, copy_infos, InfoKeys};
use crate::robot::PyRobot;

/// One robot following one trajectory (see `cdpr::env`): its outputs are a batch's row.
/// Pickled (and copied) as its constructor's arguments and its state (`cdpr::snapshot`).
#[pyclass(name = "Env", module = "marl._core")]
pub(crate) struct PyEnv {
    inner: Env,
    robot: Py<PyRobot>,
    info_keys: InfoKeys,
}

/// One step with `actions` of either float width; the GIL is released for a contiguous
/// array, a strided view is copied first.
fn step_with<T: Element + Copy + Into<f64>>(py: Python<'_>, env: &mut Env, actions: PyReadonlyArray1<'_, T>) -> Result<(), EnvError> {
    match actions.as_slice() {
        Ok(a) => py.detach(|| env.step(a).map(|_| ())),
        Err(_) => env.step(&actions.as_array().to_vec()).map(|_| ()),
    }
}

/// The arguments of `Env(...)`, in order.
pub(crate) type EnvArgs = (Py<PyRobot>, &'static str, &'static str, usize, u64);

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (robot, reward_mode, trajectory, max_cycles, seed))]
    fn new(
        robot: Bound<'_, PyRobot>,
        reward_mode: &str,
        trajectory: &str,
        max_cycles: i64,
        seed: u64,
    ) -> PyResult<Self> {
        guard(|| {
            let options = EnvOptions::parse(reward_mode, trajectory, max_cycles, seed).map_err(config_err)?;
            let r = robot.get();
            let inner = Env::new(Arc::clone(&r.inner), options, r.config_dir.as_deref()).map_err(env_err)?;
            let info_keys = InfoKeys::new(robot.py(), inner.buffers());
            Ok(Self { inner, robot: robot.unbind(), info_keys })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py, EnvArgs>> {
        guard(|| {
            let py = slf.py();
            let this = slf.borrow();
            let state = this.inner.save_state().map_err(snapshot_err)?;
            let o = this.inner.options();
            let args = (this.robot.clone_ref(py), o.reward_mode.name(), o.trajectory.name(), o.max_cycles, o.seed);
            Ok((slf.get_type().into_any(), args, PyBytes::new(py, &state)))
        })
    }

    /// Continue from the state bytes of `__reduce__` (ValueError for bytes of another
    /// env or version, or damaged ones; the env is then unchanged).
    fn __setstate__(&mut self, state: &[u8]) -> PyResult<()> {
        guard(|| self.inner.restore_state(state).map_err(snapshot_err))
    }

    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) -> PyResult<()> {
        guard(|| self.inner.reset(seed).map(|_| ()).map_err(env_err))
    }

    /// Step with one normalised action per cable (shape (n,)): a float64 or float32
    /// array, contiguous or not (a float32 policy output needs no conversion).
    fn step(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            // Dtype by cast (cheap on a miss), not by extraction: a failed extraction
            // builds an exception, which costs more than the step.
            match actions.cast::<PyArray1<f32>>() {
                Ok(a) => step_with(py, inner, a.readonly()),
                Err(_) => step_with(py, inner, actions.extract::<PyReadonlyArray1<'_, f64>>()?),
            }
            .map_err(env_err)
        })
    }

    /// Zero-copy numpy views of the outputs, by name, shaped as one row of
    /// `Batch.buffers()`; overwritten in place by every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| output_views(slf.as_any(), slf.borrow().inner.buffers(), false))
    }

    /// Set copies of the info outputs of the last reset or step into `into` (arrays for
    /// per-cable and point fields, Python floats and bools for scalar ones), the
    /// robot-wide ones only unless `cables`.
    #[pyo3(signature = (into, cables=true))]
    fn copy_infos(&self, into: &Bound<'_, PyDict>, cables: bool) -> PyResult<()> {
        guard(|| copy_infos(into, self.inner.buffers(), &self.info_keys, cables))
    }

    /// One dict per cable of `cables` (default: every cable, in order): a copy of
    /// `template` with that cable's per-cable info outputs and its entry of each
    /// `(key, values)` pair of `extra` (a value per cable) set.
    #[pyo3(signature = (template, extra, cables=None))]
    fn cable_infos<'py>(
        &self,
        template: &Bound<'py, PyDict>,
        extra: Vec<(Bound<'py, PyString>, Bound<'py, PyList>)>,
        cables: Option<Vec<usize>>,
    ) -> PyResult<Bound<'py, PyList>> {
        guard(|| {
            let n = self.inner.robot().n_cables();
            let cables = cables.unwrap_or_else(|| (0..n).collect());
            if let Some(bad) = cables.iter().find(|&&k| k >= n) {
                return Err(PyValueError::new_err(format!("cable {bad} is out of range: this robot has {n} cables")));
            }
            cable_infos(template, &extra, self.inner.buffers(), &self.info_keys, &cables)
        })
    }

    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }
    #[getter]
    fn episode_length(&self) -> usize {
        self.inner.episode_length()
    }
    #[getter]
    fn max_cycles(&self) -> usize {
        self.inner.options().max_cycles
    }
    #[setter]
    fn set_max_cycles(&mut self, value: i64) -> PyResult<()> {
        guard(|| {
            let max_cycles = cdpr::env::parse_max_cycles(value).map_err(config_err)?;
            self.inner.set_max_cycles(max_cycles).map_err(env_err)
        })
    }
    #[getter]
    fn trajectory(&self) -> &'static str {
        self.inner.options().trajectory.name()
    }
    #[getter]
    fn reward_mode(&self) -> &'static str {
        self.inner.options().reward_mode.name()
    }
}
