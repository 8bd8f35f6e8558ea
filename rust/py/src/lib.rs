//! `marl._core`: Python bindings of the `cdpr` core.
//!
//! This crate only converts between Python/numpy and the core and maps core errors to
//! Python exceptions; no physics lives here. Stepping releases the GIL. The public
//! Python API is defined in the `marl` package on top of this module (typed by
//! `marl/_core.pyi`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cdpr::batch::env_seed;
use cdpr::checks::CheckReport;
use cdpr::collision::CollisionModel;
use cdpr::control::{ControlError, PidBatch, DEFAULT_PID_YAML};
use cdpr::feasibility::{self, feasible_by_lp, ForceBox, WrenchModel};
use cdpr::group::{BatchGroup, GroupError};
use cdpr::outputs::{central_observation_dim, state_dim, FieldData, OUTPUT_FIELDS};
use cdpr::robot::{to_coords, Aabb};
use cdpr::workspace::{self, FeasibilityMethod, Grid, AXIS_NAMES};
use cdpr::{
    kinematics, shipped, statics, trajectory, Batch, BatchError, BatchOptions, BatchOutputs,
    ConfigError as CoreConfigError, Env, EnvError, EnvOptions, ObservationLayout, PidConfig, PidController, RewardMode,
    Robot, RobotConfig, SnapshotError, TrajectoryKind, Vec3,
};
use numpy::ndarray::{Array2, ArrayD, ArrayView, IxDyn, ShapeBuilder};
use numpy::{
    Element, IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple, PyType};
use serde_norway::{Mapping, Value};

create_exception!(
    _core,
    ConfigError,
    PyValueError,
    "An invalid robot or environment configuration; the message names the field."
);
create_exception!(
    _core,
    EnvStateError,
    PyRuntimeError,
    "An env method called in the wrong state (step before reset, step after the episode ended)."
);

create_exception!(
    _core,
    InternalError,
    PyRuntimeError,
    "A bug in marl: the core panicked. The call had no effect you can rely on; please report it."
);

/// Run a binding entry, turning a Rust panic into `InternalError` (an `Exception`; pyo3's
/// own `PanicException` derives from `BaseException`, which `except Exception` misses).
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(InternalError::new_err(format!("internal error in the marl core (please report it): {message}")))
        }
    }
}

/// Panic inside a guarded entry (for the test that the guard holds).
#[pyfunction]
fn _force_panic() -> PyResult<()> {
    guard(|| panic!("forced by _force_panic"))
}

fn config_err(e: CoreConfigError) -> PyErr {
    ConfigError::new_err(e.to_string())
}

fn env_err(e: EnvError) -> PyErr {
    env_err_in("", e)
}

/// `e` as a Python exception whose message starts with `context`.
fn env_err_in(context: &str, e: EnvError) -> PyErr {
    let message = format!("{context}{e}");
    match e {
        EnvError::Config(_) | EnvError::Infeasible(_) => ConfigError::new_err(message),
        EnvError::NotReset | EnvError::EpisodeOver => EnvStateError::new_err(message),
        EnvError::ActionCount { .. } | EnvError::NonFiniteAction { .. } => PyValueError::new_err(message),
    }
}

/// A batch error, naming the env (and, for actions, the agent) at fault.
fn batch_err(e: BatchError) -> PyErr {
    batch_err_in("", e)
}

/// `batch_err` with a message that starts with `context`.
fn batch_err_in(context: &str, e: BatchError) -> PyErr {
    match (e.env, e.source) {
        (Some(env), EnvError::NonFiniteAction { cable, value }) => {
            PyValueError::new_err(format!("{context}action of env {env}, agent cable_{cable} is not finite ({value})"))
        }
        (Some(env), source) => env_err_in(&format!("{context}env {env}: "), source),
        (None, source) => env_err_in(context, source),
    }
}

/// A snapshot that cannot be restored (another version, damaged, another env's) is bad
/// input: ValueError; failing to write one is a RuntimeError.
fn snapshot_err(e: SnapshotError) -> PyErr {
    match e {
        SnapshotError::Encode(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Python object -> YAML value, keeping NaN/inf so validation can name the field.
fn to_value(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.cast::<PyInt>().is_ok() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
    }
    if obj.cast::<PyFloat>().is_ok() {
        return Ok(Value::from(obj.extract::<f64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Mapping::new();
        for (k, v) in d.iter() {
            let key: String =
                k.extract().map_err(|_| ConfigError::new_err(format!("`{path}`: keys must be strings, got {k}")))?;
            let child = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            map.insert(Value::String(key), to_value(&v, &child)?);
        }
        return Ok(Value::Mapping(map));
    }
    // numpy scalars and arrays, tuples, lists: anything with tolist() or iterable.
    if obj.hasattr("tolist")? && obj.cast::<PyList>().is_err() {
        return to_value(&obj.call_method0("tolist")?, path);
    }
    if obj.cast::<PyList>().is_ok() || obj.cast::<PyTuple>().is_ok() {
        let mut seq = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            seq.push(to_value(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(Value::Sequence(seq));
    }
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(Value::from(x));
    }
    Err(ConfigError::new_err(format!("`{path}`: cannot use a value of type {} in a config", obj.get_type().name()?)))
}

/// YAML value -> Python object.
fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Sequence(seq) => {
            let list = PyList::empty(py);
            for item in seq {
                list.append(from_value(py, item)?)?;
            }
            list.into_any()
        }
        Value::Mapping(map) => {
            let dict = PyDict::new(py);
            for (k, item) in map {
                dict.set_item(from_value(py, k)?, from_value(py, item)?)?;
            }
            dict.into_any()
        }
        Value::Tagged(t) => from_value(py, &t.value)?,
    })
}

fn vec3_from(py_coords: &[f64], dof: usize, what: &str) -> PyResult<Vec3> {
    if py_coords.len() != dof {
        return Err(PyValueError::new_err(format!("{what} must have {dof} coordinates, got {}", py_coords.len())));
    }
    if let Some(x) = py_coords.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{what} must be finite, got {x}")));
    }
    Ok(cdpr::robot::embed(py_coords, dof))
}

fn rows<'py>(py: Python<'py>, points: &[Vec3], dof: usize) -> Bound<'py, PyArray2<f64>> {
    let mut flat = Vec::with_capacity(points.len() * dof);
    for p in points {
        flat.extend(to_coords(p, dof));
    }
    Array2::from_shape_vec((points.len(), dof), flat).expect("shape matches data").into_pyarray(py)
}

fn box_array<'py>(py: Python<'py>, b: &Aabb, dof: usize) -> Bound<'py, PyArray2<f64>> {
    rows(py, &[b.min, b.max], dof)
}

/// The arguments of `Robot._from_config`: config YAML, source, folder.
type RobotArgs = (String, String, Option<PathBuf>);

/// A validated robot configuration (a shipped name or a YAML path, plus overrides).
#[pyclass(name = "Robot", module = "marl._core", frozen)]
struct PyRobot {
    inner: Arc<Robot>,
    config_dir: Option<PathBuf>,
    source: String,
}

#[pymethods]
impl PyRobot {
    #[new]
    #[pyo3(signature = (robot, overrides=None))]
    fn new(robot: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        guard(|| {
            let overrides = overrides.map(|d| to_value(d.as_any(), "")).transpose()?;
            let is_path =
                robot.ends_with(".yaml") || robot.ends_with(".yml") || robot.contains(std::path::MAIN_SEPARATOR);
            let (config, config_dir) = if is_path {
                let path = Path::new(robot);
                let text = std::fs::read_to_string(path)
                    .map_err(|e| ConfigError::new_err(format!("`robot`: cannot read {robot}: {e}")))?;
                let config = RobotConfig::from_yaml_str(&text, overrides.as_ref())
                    .map_err(|e| ConfigError::new_err(format!("{robot}: {e}")))?;
                (config, path.parent().map(Path::to_path_buf))
            } else {
                let config = shipped::load(robot, overrides.as_ref())
                    .map_err(|e| ConfigError::new_err(format!("robot {robot:?}: {e}")))?;
                (config, None)
            };
            let inner = Robot::new(config).map_err(config_err)?;
            Ok(Self { inner: Arc::new(inner), config_dir, source: robot.to_owned() })
        })
    }

    #[getter]
    fn name(&self) -> &str {
        &self.inner.config.name
    }
    #[getter]
    fn source(&self) -> &str {
        &self.source
    }
    #[getter]
    fn description(&self) -> &str {
        &self.inner.config.description
    }
    /// The entries of the episode parameters (`Env.episode_parameters`, the batch's
    /// `episode_parameters` buffer), in order (see `cdpr::randomize`).
    #[getter]
    fn episode_parameter_names(&self) -> Vec<String> {
        cdpr::randomize::parameter_names(self.inner.n_cables(), self.inner.dof)
    }
    /// Whether the robot's `randomize` section draws anything.
    #[getter]
    fn randomized(&self) -> bool {
        self.inner.config.randomize.enabled()
    }
    /// The entries of each agent's observation (`observation.layout`), in order.
    #[getter]
    fn observation_entries(&self) -> Vec<&'static str> {
        self.inner.config.observation.layout.entries().to_vec()
    }
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof
    }
    #[getter]
    fn n_cables(&self) -> usize {
        self.inner.n_cables()
    }
    #[getter]
    fn anchors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.inner.anchors, self.inner.dof)
    }
    #[getter]
    fn attachments<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.inner.attachments, self.inner.dof)
    }
    /// [[min...], [max...]] of the frame.
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        box_array(py, &self.inner.frame, self.inner.dof)
    }
    #[getter]
    fn workspace<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        box_array(py, &self.inner.workspace, self.inner.dof)
    }
    #[getter]
    fn target_box<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        box_array(py, &self.inner.target_box, self.inner.dof)
    }
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, to_coords(&self.inner.start, self.inner.dof))
    }
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass()
    }
    #[getter]
    fn tension_limits(&self) -> (f64, f64) {
        let [lo, hi] = self.inner.tension_limits();
        (lo, hi)
    }
    #[getter]
    fn tension_per_amp(&self) -> f64 {
        self.inner.tension_per_amp
    }
    /// The whole validated configuration as nested dicts and lists.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let value = serde_norway::to_value(&self.inner.config)
                .map_err(|e| PyRuntimeError::new_err(format!("cannot serialise config: {e}")))?;
            from_value(py, &value)
        })
    }
    /// The validated configuration as YAML text (loadable as a robot file).
    fn to_yaml(&self) -> PyResult<String> {
        guard(|| {
            serde_norway::to_string(&self.inner.config)
                .map_err(|e| PyRuntimeError::new_err(format!("cannot serialise config: {e}")))
        })
    }

    /// Cable lengths IK(X) at end-effector centre `position`, m.
    fn inverse_kinematics<'py>(&self, py: Python<'py>, position: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            let mut out = vec![0.0; self.inner.n_cables()];
            kinematics::cable_lengths(&self.inner, &x, &mut out);
            Ok(PyArray1::from_vec(py, out))
        })
    }
    /// Jacobian J (n x dof) with dL/dt = J dX/dt.
    fn jacobian<'py>(&self, py: Python<'py>, position: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            let j = kinematics::jacobian(&self.inner, &x);
            let (n, d) = j.shape();
            let flat: Vec<f64> = (0..n).flat_map(|r| (0..d).map(move |c| (r, c))).map(|(r, c)| j[(r, c)]).collect();
            Ok(Array2::from_shape_vec((n, d), flat).expect("shape matches data").into_pyarray(py))
        })
    }
    /// End-effector centre from cable lengths (least squares for inconsistent lengths).
    fn forward_kinematics<'py>(&self, py: Python<'py>, lengths: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let x = kinematics::forward_kinematics(&self.inner, &lengths)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            Ok(PyArray1::from_vec(py, to_coords(&x, self.inner.dof)))
        })
    }
    /// Minimum-norm cable tensions (N) within the limits that hold the end effector at
    /// `position`; raises ValueError where none exist.
    fn static_tensions<'py>(&self, py: Python<'py>, position: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            let t = statics::tension_distribution(&self.inner, &x, &Vec3::zeros())
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            Ok(PyArray1::from_vec(py, t))
        })
    }
    /// Target positions (steps + 1, dof) of a precomputed trajectory, or None for
    /// `random` / `noisy_fixed`.
    fn trajectory_path<'py>(&self, py: Python<'py>, trajectory: &str) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        guard(|| {
            let kind = TrajectoryKind::parse(trajectory).map_err(config_err)?;
            let t = trajectory::Trajectory::new(&self.inner, kind, self.config_dir.as_deref()).map_err(config_err)?;
            Ok(t.path().map(|p| rows(py, p, self.inner.dof)))
        })
    }
    /// For each point of a precomputed trajectory's path, whether tensions within the
    /// limits produce the force its acceleration needs (`cdpr::feasibility::path_feasibility`);
    /// None for `random` / `noisy_fixed`.
    fn path_feasibility<'py>(&self, py: Python<'py>, trajectory: &str) -> PyResult<Option<Bound<'py, PyArray1<bool>>>> {
        guard(|| {
            let kind = TrajectoryKind::parse(trajectory).map_err(config_err)?;
            let t = trajectory::Trajectory::new(&self.inner, kind, self.config_dir.as_deref()).map_err(config_err)?;
            Ok(t.path()
                .map(|p| PyArray1::from_vec(py, feasibility::path_feasibility(&self.inner, p, self.inner.config.dt))))
        })
    }
    // -- pose checks (issue 3) --------------------------------------------------------

    /// Collision and wrench checks at `position` with the robot's required wrench, as a
    /// dict (interference, min_cable_distance, closest_pair, ee_collision,
    /// obstacle_collision, wrench_feasible, capacity_margin).
    fn check_pose<'py>(&self, py: Python<'py>, position: Vec<f64>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            let mut collision = CollisionModel::new(&self.inner).map_err(config_err)?;
            let report =
                CheckReport { collision: collision.check(&x), wrench: WrenchModel::new(&self.inner).check(&x) };
            let dict = PyDict::new(py);
            let c = &report.collision;
            dict.set_item("interference", c.interference)?;
            dict.set_item("min_cable_distance", c.min_cable_distance)?;
            dict.set_item("closest_pair", c.closest_pair.map(|[i, j]| (i, j)))?;
            dict.set_item("ee_collision", c.ee_collision)?;
            dict.set_item("obstacle_collision", c.obstacle_collision)?;
            dict.set_item("wrench_feasible", report.wrench.feasible)?;
            dict.set_item("capacity_margin", report.wrench.capacity_margin)?;
            Ok(dict)
        })
    }
    /// Wrench feasibility at `position`: `method` "lp" (Clarabel) or "hyperplane"; the
    /// required net force box (N) is `wrench` = (min, max) or the robot's configured one.
    #[pyo3(signature = (position, method, wrench=None))]
    fn wrench_feasible(
        &self,
        position: Vec<f64>,
        method: &str,
        wrench: Option<(Vec<f64>, Vec<f64>)>,
    ) -> PyResult<bool> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            let required = self.force_box(wrench)?;
            match FeasibilityMethod::parse(method).map_err(config_err)? {
                FeasibilityMethod::Lp => {
                    feasible_by_lp(&self.inner, &x, &required).map_err(|e| PyRuntimeError::new_err(e.to_string()))
                }
                FeasibilityMethod::HyperplaneShifting => {
                    Ok(WrenchModel::with_required(&self.inner, required).check(&x).feasible)
                }
            }
        })
    }
    /// Capacity margin (N) at `position` by hyperplane shifting, for required net force
    /// box `wrench` = (min, max) or the robot's configured one.
    #[pyo3(signature = (position, wrench=None))]
    fn capacity_margin(&self, position: Vec<f64>, wrench: Option<(Vec<f64>, Vec<f64>)>) -> PyResult<f64> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            Ok(WrenchModel::with_required(&self.inner, self.force_box(wrench)?).check(&x).capacity_margin)
        })
    }
    /// Translational stiffness (N/m) at `position`.
    fn stiffness(&self, position: Vec<f64>) -> PyResult<f64> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            Ok(workspace::translational_stiffness(&self.inner, &x))
        })
    }

    fn __repr__(&self) -> String {
        format!("Robot({:?}, dof={}, n_cables={})", self.inner.config.name, self.inner.dof, self.inner.n_cables())
    }

    /// Pickled as its validated config (not its file, which may change or be absent
    /// where it is unpickled), its source and the absolute folder relative track files
    /// are read from.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, RobotArgs)> {
        guard(|| {
            let this = slf.get();
            let yaml = serde_norway::to_string(&this.inner.config)
                .map_err(|e| PyRuntimeError::new_err(format!("cannot serialise config: {e}")))?;
            // Relative (or empty, for a file in the current folder) folders are made absolute.
            let config_dir = match this.config_dir.as_deref() {
                Some(dir) if !dir.is_absolute() => Some(
                    std::env::current_dir()
                        .map_err(|e| PyRuntimeError::new_err(format!("robot {:?}: its folder: {e}", this.source)))?
                        .join(dir),
                ),
                dir => dir.map(Path::to_path_buf),
            };
            Ok((slf.get_type().getattr("_from_config")?, (yaml, this.source.clone(), config_dir)))
        })
    }

    /// The robot of a validated config's YAML (what `__reduce__` gives).
    #[classmethod]
    fn _from_config(
        _cls: &Bound<'_, PyType>,
        yaml: &str,
        source: String,
        config_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        guard(|| {
            let config = RobotConfig::from_yaml_str(yaml, None)
                .map_err(|e| ConfigError::new_err(format!("robot {source:?}: {e}")))?;
            let inner = Robot::new(config).map_err(config_err)?;
            Ok(Self { inner: Arc::new(inner), config_dir, source })
        })
    }
}

impl PyRobot {
    fn force_box(&self, wrench: Option<(Vec<f64>, Vec<f64>)>) -> PyResult<ForceBox> {
        let Some((min, max)) = wrench else { return Ok(ForceBox::of_robot(&self.inner)) };
        let dof = self.inner.dof;
        for (name, v) in [("wrench min", &min), ("wrench max", &max)] {
            vec3_from(v, dof, name)?;
        }
        if min.iter().zip(&max).any(|(lo, hi)| lo > hi) {
            return Err(PyValueError::new_err(format!("wrench min {min:?} must not exceed max {max:?} on any axis")));
        }
        Ok(ForceBox::from_corners(&min, &max, dof))
    }
}

/// One robot following one trajectory (see `cdpr::env`): its outputs are a batch's row.
/// Pickled (and copied) as its constructor's arguments and its state (`cdpr::snapshot`).
#[pyclass(name = "Env", module = "marl._core")]
struct PyEnv {
    inner: Env,
    robot: Py<PyRobot>,
}

/// What `__reduce__` returns: what to call, with which arguments, and the state bytes
/// given to `__setstate__` then.
type Reduced<'py, Args> = (Bound<'py, PyAny>, Args, Bound<'py, PyBytes>);

/// The arguments of `Env(...)`, in order.
type EnvArgs = (Py<PyRobot>, &'static str, &'static str, usize, u64);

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
            Ok(Self { inner, robot: robot.unbind() })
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

    /// Step with one normalised action per cable (float64, shape (n,)).
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        guard(|| {
            let actions = actions.as_slice()?;
            let inner = &mut self.inner;
            py.detach(|| inner.step(actions).map(|_| ())).map_err(env_err)
        })
    }

    /// Zero-copy numpy views of the outputs, by name, shaped as one row of
    /// `Batch.buffers()`; overwritten in place by every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| output_views(slf.as_any(), slf.borrow().inner.buffers(), false))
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

fn control_err(e: ControlError) -> PyErr {
    match e {
        ControlError::Config(c) => config_err(c),
        ControlError::Measurement(msg) => PyValueError::new_err(msg),
    }
}

/// The PID baseline for one env (see `cdpr::control`). Pickled (and copied) as its robot,
/// its settings and its state (`cdpr::snapshot`).
#[pyclass(name = "PidController", module = "marl._core")]
struct PyPidController {
    inner: PidController,
    actions: Vec<f64>,
    robot: Py<PyRobot>,
}

/// The shipped PID settings with `overrides`, validated.
fn pid_settings(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<PidConfig> {
    let overrides = overrides.map(|d| to_value(d.as_any(), "")).transpose()?;
    PidConfig::shipped(overrides.as_ref()).map_err(|e| ConfigError::new_err(format!("pid: {e}")))
}

/// A PID for `robot` with the shipped settings and `overrides`, seeded `seed`.
fn new_pid(robot: &PyRobot, overrides: Option<&Bound<'_, PyDict>>, seed: u64) -> PyResult<PidController> {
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
fn pid_config<'py>(py: Python<'py>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let overrides = overrides.map(|d| to_value(d.as_any(), "")).transpose()?;
        let config = PidConfig::shipped(overrides.as_ref()).map_err(|e| ConfigError::new_err(format!("pid: {e}")))?;
        let value = serde_norway::to_value(&config)
            .map_err(|e| PyRuntimeError::new_err(format!("cannot serialise PID config: {e}")))?;
        from_value(py, &value)
    })
}

/// The shipped PID settings file (configs/controllers/pid.yaml), as text.
#[pyfunction]
fn default_pid_yaml() -> &'static str {
    DEFAULT_PID_YAML
}

/// A numpy array viewing `data` (no copy) with the given shape and element strides,
/// kept alive by `owner`.
///
/// SAFETY (for callers): `data` must be a buffer of `owner` that is never reallocated
/// while `owner` lives (the outputs are allocated once, in `Batch::new` and `Env::new`).
unsafe fn view<'py, T: Element>(
    owner: &Bound<'py, PyAny>,
    name: &str,
    data: &[T],
    shape: &[usize],
    strides: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let array = ArrayView::from_shape(IxDyn(shape).strides(IxDyn(strides)), data)
        .map_err(|e| PyRuntimeError::new_err(format!("output `{name}`: cannot view its buffer as {shape:?}: {e}")))?;
    Ok(unsafe { PyArrayDyn::borrow_from_array(&array, owner.clone()) })
}

/// Zero-copy views of every buffer of `outputs` (owned by `owner`), by output name:
/// `[num_envs, ...]`, or one env's row without the env axis (`env_axis` false, the
/// single env).
fn output_views<'py>(
    owner: &Bound<'py, PyAny>,
    outputs: &BatchOutputs,
    env_axis: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(owner.py());
    let dims = outputs.dims();
    for (field, data) in outputs.fields() {
        let (mut shape, mut strides) = field.shape.view(&dims);
        if env_axis {
            shape.insert(0, outputs.num_envs());
            strides.insert(0, field.shape.width(&dims));
        }
        // SAFETY: every buffer is one the batch or env `owner` holds (see `view`).
        let array = unsafe {
            match data {
                FieldData::F32(d) => view(owner, field.name, d, &shape, &strides)?.into_any(),
                FieldData::F64(d) => view(owner, field.name, d, &shape, &strides)?.into_any(),
                FieldData::Bool(d) => view(owner, field.name, d, &shape, &strides)?.into_any(),
            }
        };
        dict.set_item(field.name, array)?;
    }
    Ok(dict)
}

/// Many robots of one configuration stepped together (see `cdpr::batch`). Pickled (and
/// copied) as its constructor's arguments and its state (`cdpr::snapshot`).
#[pyclass(name = "Batch", module = "marl._core")]
struct PyBatch {
    inner: Batch,
    robot: Py<PyRobot>,
}

/// The arguments of `Batch(...)`, in order.
type BatchArgs = (Py<PyRobot>, &'static str, &'static str, usize, u64, usize, bool, Option<usize>);

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (robot, reward_mode, trajectory, max_cycles, seed, num_envs, auto_reset=true, num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        robot: Bound<'_, PyRobot>,
        reward_mode: &str,
        trajectory: &str,
        max_cycles: i64,
        seed: u64,
        num_envs: usize,
        auto_reset: bool,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        guard(|| {
            let options = EnvOptions::parse(reward_mode, trajectory, max_cycles, seed).map_err(config_err)?;
            let batch = BatchOptions { num_envs, auto_reset, num_threads };
            let r = robot.get();
            let inner = Batch::new(Arc::clone(&r.inner), options, batch, r.config_dir.as_deref()).map_err(env_err)?;
            Ok(Self { inner, robot: robot.unbind() })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py, BatchArgs>> {
        guard(|| {
            let py = slf.py();
            let this = slf.borrow();
            let inner = &this.inner;
            let state = py.detach(|| inner.save_state()).map_err(snapshot_err)?;
            let (o, b) = (this.inner.options(), this.inner.batch_options());
            let args = (
                this.robot.clone_ref(py),
                o.reward_mode.name(),
                o.trajectory.name(),
                o.max_cycles,
                o.seed,
                b.num_envs,
                b.auto_reset,
                b.num_threads,
            );
            Ok((slf.get_type().into_any(), args, PyBytes::new(py, &state)))
        })
    }

    /// Continue from the state bytes of `__reduce__` (ValueError for bytes of another
    /// batch or version, or damaged ones; the batch is then unchanged).
    fn __setstate__(&mut self, py: Python<'_>, state: &[u8]) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            py.detach(|| inner.restore_state(state)).map_err(snapshot_err)
        })
    }

    /// Reset every env (env i reseeded with env_seed(seed, i) when a seed is given).
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            py.detach(|| inner.reset(seed).map(|_| ())).map_err(batch_err)
        })
    }

    /// Reset the envs where `mask` (bool, shape (num_envs,)) is true.
    #[pyo3(signature = (mask, seed=None))]
    fn reset_envs(&mut self, py: Python<'_>, mask: PyReadonlyArray1<'_, bool>, seed: Option<u64>) -> PyResult<()> {
        guard(|| {
            let mask = mask.as_slice()?;
            let inner = &mut self.inner;
            py.detach(|| inner.reset_envs(mask, seed).map(|_| ())).map_err(batch_err)
        })
    }

    /// Step every env with float32 actions of shape (num_envs, n_cables), C-contiguous.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        guard(|| {
            let expected = [self.inner.num_envs(), self.inner.robot().n_cables()];
            if actions.shape() != expected {
                return Err(PyValueError::new_err(format!(
                    "actions must have shape (num_envs, n_cables) = ({}, {}), got {:?}",
                    expected[0],
                    expected[1],
                    actions.shape()
                )));
            }
            let actions = actions.as_slice()?;
            let inner = &mut self.inner;
            py.detach(|| inner.step(actions).map(|_| ())).map_err(batch_err)
        })
    }

    /// Zero-copy numpy views of the output buffers, by name; overwritten in place by
    /// every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| output_views(slf.as_any(), slf.borrow().inner.outputs(), true))
    }

    /// Zero-copy views of the final outputs of the envs' last episodes (auto_reset
    /// batches), or None.
    fn final_buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyDict>>> {
        guard(|| {
            let this = slf.borrow();
            this.inner.final_outputs().map(|f| output_views(slf.as_any(), f, true)).transpose()
        })
    }

    /// Steps taken in each env's current episode.
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_iter(py, self.inner.envs().iter().map(|e| e.steps() as u64))
    }
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    #[getter]
    fn auto_reset(&self) -> bool {
        self.inner.batch_options().auto_reset
    }
    #[getter]
    fn episode_length(&self) -> usize {
        self.inner.envs()[0].episode_length(self.inner.options().max_cycles)
    }
    #[getter]
    fn max_cycles(&self) -> usize {
        self.inner.options().max_cycles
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

/// A group error, naming the batch (and env, and agent) at fault.
fn group_err(e: GroupError) -> PyErr {
    match e {
        GroupError::Config(c) => config_err(c),
        GroupError::Batch { member, source } => batch_err_in(&format!("batch {member}: "), source),
        GroupError::Control { .. } => PyValueError::new_err(e.to_string()),
    }
}

/// Batches of different robots and trajectories stepped together, each row driven by its
/// PID in the core or by given actions (see `cdpr::group`): the evaluation harness.
#[pyclass(name = "BatchGroup", module = "marl._core")]
struct PyBatchGroup {
    inner: BatchGroup,
}

#[pymethods]
impl PyBatchGroup {
    /// An empty group whose batches record the outputs named in `record` after every step.
    #[new]
    #[pyo3(signature = (record=Vec::new()))]
    fn new(record: Vec<String>) -> PyResult<Self> {
        guard(|| {
            let names: Vec<&str> = record.iter().map(String::as_str).collect();
            Ok(Self { inner: BatchGroup::new(&names).map_err(group_err)? })
        })
    }

    /// Add a batch of `num_envs` envs of `robot` (no auto-reset); with `pid`, one
    /// `(overrides or None, seed)` per env: the PID that drives it. Returns its index.
    #[pyo3(signature = (robot, reward_mode, trajectory, max_cycles, num_envs, pid=None))]
    fn add(
        &mut self,
        robot: &PyRobot,
        reward_mode: &str,
        trajectory: &str,
        max_cycles: i64,
        num_envs: usize,
        pid: Option<Vec<(Option<Bound<'_, PyDict>>, u64)>>,
    ) -> PyResult<usize> {
        guard(|| {
            let options = EnvOptions::parse(reward_mode, trajectory, max_cycles, 0).map_err(config_err)?;
            let batch_options = BatchOptions { num_envs, auto_reset: false, num_threads: Some(1) };
            let batch = Batch::new(Arc::clone(&robot.inner), options, batch_options, robot.config_dir.as_deref())
                .map_err(env_err)?;
            let pid = match pid {
                Some(rows) => Some(
                    PidBatch::new(
                        rows.iter()
                            .map(|(overrides, seed)| new_pid(robot, overrides.as_ref(), *seed))
                            .collect::<PyResult<_>>()?,
                    )
                    .map_err(config_err)?,
                ),
                None => None,
            };
            self.inner.push(batch, pid).map_err(group_err)
        })
    }

    /// Reset env i of batch k with exactly `seeds[k][i]`, and every PID.
    fn reset(&mut self, py: Python<'_>, seeds: Vec<Vec<u64>>) -> PyResult<()> {
        guard(|| {
            let seeds: Vec<&[u64]> = seeds.iter().map(Vec::as_slice).collect();
            let inner = &mut self.inner;
            py.detach(|| inner.reset(&seeds)).map_err(group_err)
        })
    }

    /// Step every running env of every batch: `actions[k]` is None for a batch driven by
    /// its PIDs, else float64 actions of shape (num_envs, n_cables), C-contiguous.
    /// Returns how many envs are still running.
    fn step(&mut self, py: Python<'_>, actions: Vec<Option<PyReadonlyArray2<'_, f64>>>) -> PyResult<usize> {
        guard(|| {
            let given =
                actions.iter().map(|a| a.as_ref().map(|a| a.as_slice()).transpose()).collect::<Result<Vec<_>, _>>()?;
            let inner = &mut self.inner;
            py.detach(|| inner.step(&given)).map_err(group_err)
        })
    }

    /// Zero-copy numpy views of batch `member`'s output buffers, by name (as
    /// `Batch.buffers()`); overwritten in place by every reset and step.
    fn buffers<'py>(slf: &Bound<'py, Self>, member: usize) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let this = slf.borrow();
            let batch = this.member(member)?;
            output_views(slf.as_any(), batch.outputs(), true)
        })
    }

    /// Run every running env of every batch with PIDs to the end of its episode, one
    /// task per env (the other batches do not move). Releases the GIL.
    fn run_pid_episodes(&mut self, py: Python<'_>) -> PyResult<()> {
        guard(|| {
            let inner = &mut self.inner;
            py.detach(|| inner.run_pid_episodes()).map_err(group_err)
        })
    }

    /// What each env of batch `member` recorded since its reset: by output name, one
    /// array (steps, ...) per env (copies), its episode's steps so far.
    fn history<'py>(&self, py: Python<'py>, member: usize) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let dims = self.member(member)?.outputs().dims();
            let histories = self.inner.histories(member);
            let dict = PyDict::new(py);
            let Some(first) = histories.first() else { return Ok(dict) };
            let lists: Vec<_> = first.fields().map(|_| PyList::empty(py)).collect();
            for history in histories {
                for ((field, data), list) in history.fields().zip(&lists) {
                    let (mut shape, mut strides) = field.shape.view(&dims);
                    shape.insert(0, history.steps());
                    strides.insert(0, field.shape.width(&dims));
                    let array = match data {
                        FieldData::F32(d) => owned_array(py, field.name, d, &shape, &strides)?.into_any(),
                        FieldData::F64(d) => owned_array(py, field.name, d, &shape, &strides)?.into_any(),
                        FieldData::Bool(d) => owned_array(py, field.name, d, &shape, &strides)?.into_any(),
                    };
                    list.append(array)?;
                }
            }
            for ((field, _), list) in first.fields().zip(lists) {
                dict.set_item(field.name, list)?;
            }
            Ok(dict)
        })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

/// A numpy array holding a copy of `data` seen with the given shape and element strides.
fn owned_array<'py, T: Element + Clone>(
    py: Python<'py>,
    name: &str,
    data: &[T],
    shape: &[usize],
    strides: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let array = ArrayView::from_shape(IxDyn(shape).strides(IxDyn(strides)), data)
        .map_err(|e| PyRuntimeError::new_err(format!("history of `{name}`: cannot view it as {shape:?}: {e}")))?;
    Ok(array.to_owned().into_pyarray(py))
}

impl PyBatchGroup {
    fn member(&self, member: usize) -> PyResult<&Batch> {
        if member >= self.inner.len() {
            return Err(PyValueError::new_err(format!(
                "batch {member} out of range: the group has {}",
                self.inner.len()
            )));
        }
        Ok(self.inner.batch(member))
    }
}

/// Seed of env `index` in a batch seeded `seed` (SplitMix64; see `cdpr::batch::env_seed`).
#[pyfunction(name = "env_seed")]
fn py_env_seed(seed: u64, index: usize) -> u64 {
    env_seed(seed, index)
}

#[pyfunction]
fn shipped_robots() -> Vec<&'static str> {
    shipped::names()
}

#[pyfunction]
fn shipped_robot_yaml(name: &str) -> PyResult<&'static str> {
    guard(|| shipped::yaml(name).map_err(config_err))
}

#[pyfunction]
fn trajectory_names() -> Vec<&'static str> {
    TrajectoryKind::NAMES.to_vec()
}

#[pyfunction]
fn reward_modes() -> Vec<&'static str> {
    RewardMode::NAMES.to_vec()
}

/// Validate an env's options (reward mode, trajectory, max_cycles) without building one.
#[pyfunction]
fn check_env_options(reward_mode: &str, trajectory: &str, max_cycles: i64) -> PyResult<()> {
    guard(|| EnvOptions::parse(reward_mode, trajectory, max_cycles, 0).map(|_| ()).map_err(config_err))
}

/// The robot-wide episode parameters, in order (the per-cable offsets follow them).
#[pyfunction]
fn episode_scalar_parameters() -> Vec<&'static str> {
    cdpr::randomize::SCALAR_PARAMETERS.to_vec()
}

/// Every `observation.layout` with its per-cable entries, in order.
#[pyfunction]
fn observation_layouts() -> Vec<(&'static str, Vec<&'static str>)> {
    ObservationLayout::ALL.iter().map(|layout| (layout.name(), layout.entries().to_vec())).collect()
}

/// Every check on a grid over `robot`'s workspace (cdpr::workspace): a dict of the grid
/// axes, their coordinates and one array (grid shape) per quantity. `plane` = (axis name,
/// value) maps one plane of a spatial robot. `progress(done, total)` is called from time
/// to time; an exception it raises stops the work and propagates.
#[pyfunction]
#[pyo3(signature = (robot, resolution, plane=None, method="hyperplane", progress=None))]
fn workspace_map<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    resolution: f64,
    plane: Option<(String, f64)>,
    method: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let plane = match plane {
            None => None,
            Some((name, value)) => {
                let axis = AXIS_NAMES.iter().position(|a| *a == name).ok_or_else(|| {
                    ConfigError::new_err(format!("`plane`: axis must be one of x, y, z, got {name:?}"))
                })?;
                Some((axis, value))
            }
        };
        let grid = Grid::new(&robot.inner, resolution, plane).map_err(config_err)?;
        let method = FeasibilityMethod::parse(method).map_err(config_err)?;
        let callback = progress.map(Bound::unbind);
        let mut failure: Option<PyErr> = None;
        let inner = Arc::clone(&robot.inner);
        let result = py.detach(|| {
            let mut report = |done: usize, total: usize| -> bool {
                Python::attach(|py| {
                    let outcome = py.check_signals().and_then(|()| match &callback {
                        Some(cb) => cb.call1(py, (done, total)).map(|_| ()),
                        None => Ok(()),
                    });
                    outcome.map_err(|e| failure = Some(e)).is_ok()
                })
            };
            workspace::analyze(&inner, grid, method, &mut report)
        });
        if let Some(e) = failure {
            return Err(e);
        }
        let map = result.map_err(|e| PyRuntimeError::new_err(e.to_string()))?.expect("only a failed callback cancels");
        let shape = map.grid.shape();
        let dict = PyDict::new(py);
        let names: Vec<&str> = map.grid.axes.iter().map(|a| AXIS_NAMES[*a]).collect();
        dict.set_item("axes", names)?;
        let coords: Vec<Bound<'py, PyArray1<f64>>> =
            map.grid.coordinates.iter().map(|c| PyArray1::from_slice(py, c)).collect();
        dict.set_item("coordinates", coords)?;
        let floats = |v: Vec<f64>| -> Bound<'py, PyArrayDyn<f64>> {
            ArrayD::from_shape_vec(IxDyn(&shape), v).expect("grid shape").into_pyarray(py)
        };
        let flags = |v: Vec<bool>| -> Bound<'py, PyArrayDyn<bool>> {
            ArrayD::from_shape_vec(IxDyn(&shape), v).expect("grid shape").into_pyarray(py)
        };
        dict.set_item("wrench_feasible", flags(map.wrench_feasible))?;
        dict.set_item("capacity_margin", floats(map.capacity_margin))?;
        dict.set_item("interference_free", flags(map.interference_free))?;
        dict.set_item("min_cable_distance", floats(map.min_cable_distance))?;
        dict.set_item("collision_free", flags(map.collision_free))?;
        dict.set_item("stiffness", floats(map.stiffness))?;
        Ok(dict)
    })
}

/// Synthesise an insect-like track and return it as CSV text (t, x, y, z).
#[pyfunction]
#[pyo3(signature = (seed, duration, dt, bounds_min, bounds_max, max_speed, max_acceleration))]
fn synthesize_insect_csv(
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_class::<PyEnv>()?;
    m.add_class::<PyPidController>()?;
    m.add_function(wrap_pyfunction!(default_pid_yaml, m)?)?;
    m.add_function(wrap_pyfunction!(pid_config, m)?)?;
    m.add_class::<PyBatch>()?;
    m.add_class::<PyBatchGroup>()?;
    m.add_function(wrap_pyfunction!(py_env_seed, m)?)?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("EnvStateError", m.py().get_type::<EnvStateError>())?;
    m.add("InternalError", m.py().get_type::<InternalError>())?;
    m.add_function(wrap_pyfunction!(_force_panic, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_robots, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_robot_yaml, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_names, m)?)?;
    m.add_function(wrap_pyfunction!(reward_modes, m)?)?;
    m.add_function(wrap_pyfunction!(check_env_options, m)?)?;
    m.add_function(wrap_pyfunction!(observation_layouts, m)?)?;
    m.add_function(wrap_pyfunction!(episode_scalar_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(synthesize_insect_csv, m)?)?;
    m.add_function(wrap_pyfunction!(central_dims, m)?)?;
    m.add_function(wrap_pyfunction!(output_fields, m)?)?;
    m.add_function(wrap_pyfunction!(workspace_map, m)?)?;
    Ok(())
}

/// The core's outputs in table order (`cdpr::outputs`): name, dtype, shape (`scalar`,
/// `cable`, `point`, ...), whether the envs report it among the infos, and its doc.
#[pyfunction]
fn output_fields(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    OUTPUT_FIELDS
        .iter()
        .map(|field| {
            let dict = PyDict::new(py);
            dict.set_item("name", field.name)?;
            dict.set_item("dtype", field.dtype)?;
            dict.set_item("shape", field.shape.name())?;
            dict.set_item("info", field.info)?;
            let doc: Vec<&str> = field.doc.lines().map(str::trim).collect();
            dict.set_item("doc", doc.join(" "))?;
            Ok(dict)
        })
        .collect()
}

/// (central observation length, state length) for n cables and dof.
#[pyfunction]
fn central_dims(n: usize, dof: usize) -> (usize, usize) {
    (central_observation_dim(n, dof), state_dim(n, dof))
}
