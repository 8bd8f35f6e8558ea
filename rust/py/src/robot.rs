//! `Robot`: a validated robot configuration, its geometry, kinematics, statics and
//! single-pose checks.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cdpr::checks;
use cdpr::feasibility::{self, ForceBox, WrenchModel};
use cdpr::robot::to_coords;
use cdpr::statics::FloorTensions;
use cdpr::trajectory::Trajectory;
use cdpr::workspace::{self, FeasibilityMethod};
use cdpr::{kinematics, shipped, statics, Robot, RobotConfig, Vec3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::convert::{box_array, from_value, rows, to_value, vec3_from};
use crate::errors::{config_err, guard, ConfigError};

/// The arguments of `Robot._from_config`: config YAML, source, folder.
pub(crate) type RobotArgs = (String, String, Option<PathBuf>);

/// A validated robot configuration (a shipped name or a YAML path, plus overrides).
#[pyclass(name = "Robot", module = "marl._core", frozen)]
pub(crate) struct PyRobot {
    pub(crate) inner: Arc<Robot>,
    pub(crate) config_dir: Option<PathBuf>,
    source: String,
}

#[pymethods]
impl PyRobot {
    #[new]
    #[pyo3(signature = (robot, overrides=None))]
    fn new(robot: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        guard(|| {
            let overrides = overrides.map(|d| to_value(d.as_any(), "")).transpose()?;
            let (config, config_dir) =
                shipped::load_source(robot, overrides.as_ref()).map_err(|e| ConfigError::new_err(e.to_string()))?;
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
        self.inner.config.observation.layout.entries()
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
            let t = Trajectory::named(&self.inner, trajectory, self.config_dir.as_deref()).map_err(config_err)?;
            Ok(t.path().map(|p| rows(py, p, self.inner.dof)))
        })
    }
    /// For each point of a precomputed trajectory's path, whether tensions within the
    /// limits produce the force its acceleration needs (`cdpr::feasibility::path_feasibility`);
    /// None for `random` / `noisy_fixed`.
    fn path_feasibility<'py>(&self, py: Python<'py>, trajectory: &str) -> PyResult<Option<Bound<'py, PyArray1<bool>>>> {
        guard(|| {
            let t = Trajectory::named(&self.inner, trajectory, self.config_dir.as_deref()).map_err(config_err)?;
            Ok(feasibility::trajectory_feasibility(&self.inner, &t).map(|f| PyArray1::from_vec(py, f)))
        })
    }
    /// The current floor of a path (`cdpr::statics::path_current_floor`): for each row of
    /// `points` (end-effector centres every `dt` s, default the control period), the least
    /// mean current over the cables, A, that produces the force the point's acceleration
    /// needs, with tensions >= 0 or, `within_limits`, within the current limits; NaN where
    /// none do.
    #[pyo3(signature = (points, dt=None, within_limits=false))]
    fn path_current_floor<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        dt: Option<f64>,
        within_limits: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let dof = self.inner.dof;
            let shape = points.shape();
            if shape[1] != dof {
                return Err(PyValueError::new_err(format!(
                    "points must have shape (n, {dof}) (one end-effector centre per row), got {shape:?}"
                )));
            }
            let dt = dt.unwrap_or(self.inner.config.dt);
            if !(dt.is_finite() && dt > 0.0) {
                return Err(PyValueError::new_err(format!("dt must be a positive number of seconds, got {dt}")));
            }
            let view = points.as_array();
            let path = view
                .rows()
                .into_iter()
                .enumerate()
                .map(|(i, row)| vec3_from(&row.to_vec(), dof, &format!("points[{i}]")))
                .collect::<PyResult<Vec<Vec3>>>()?;
            let tensions = if within_limits { FloorTensions::WithinLimits } else { FloorTensions::NonNegative };
            Ok(PyArray1::from_vec(py, statics::path_current_floor(&self.inner, &path, dt, tensions)))
        })
    }
    /// For each point of a precomputed trajectory's path, whether the cables can hold the
    /// end effector there, the env's per-step check, scheduled failures in effect from
    /// their steps (`cdpr::feasibility::path_holdability`); None for `random` / `noisy_fixed`.
    fn path_holdability<'py>(&self, py: Python<'py>, trajectory: &str) -> PyResult<Option<Bound<'py, PyArray1<bool>>>> {
        guard(|| {
            let t = Trajectory::named(&self.inner, trajectory, self.config_dir.as_deref()).map_err(config_err)?;
            Ok(feasibility::trajectory_holdability(&self.inner, &t).map(|f| PyArray1::from_vec(py, f)))
        })
    }
    // -- pose checks (issue 3) --------------------------------------------------------

    /// Collision and wrench checks at `position` with the robot's required wrench, as a
    /// dict (interference, min_cable_distance, closest_pair, ee_collision,
    /// obstacle_collision, wrench_feasible, capacity_margin).
    fn check_pose<'py>(&self, py: Python<'py>, position: Vec<f64>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            let report = checks::check_pose(&self.inner, &x).map_err(config_err)?;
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
            let required = self.force_box(&wrench)?;
            let method = FeasibilityMethod::parse(method).map_err(config_err)?;
            workspace::wrench_feasible(&self.inner, &x, required, method)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))
        })
    }
    /// Capacity margin (N) at `position` by hyperplane shifting, for required net force
    /// box `wrench` = (min, max) or the robot's configured one.
    #[pyo3(signature = (position, wrench=None))]
    fn capacity_margin(&self, position: Vec<f64>, wrench: Option<(Vec<f64>, Vec<f64>)>) -> PyResult<f64> {
        guard(|| {
            let x = vec3_from(&position, self.inner.dof, "position")?;
            Ok(WrenchModel::with_required(&self.inner, self.force_box(&wrench)?).check(&x).capacity_margin)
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
    /// The required force box of an optional `wrench` argument.
    fn force_box(&self, wrench: &Option<(Vec<f64>, Vec<f64>)>) -> PyResult<ForceBox> {
        let corners = wrench.as_ref().map(|(min, max)| (min.as_slice(), max.as_slice()));
        ForceBox::given_or_configured(&self.inner, corners).map_err(config_err)
    }
}
