//! Workspace maps (model.md §8): the pose checks evaluated on a grid of end-effector
//! positions, as CDPR designers map a configuration: where tensions within the limits hold
//! the end effector (wrench-feasible workspace) and with what capacity margin, where
//! cables interfere or hit the body or obstacles, and how stiff the robot is (thesis 2.2,
//! fig. 2.3).
//!
//! The grid spans the workspace box at a given resolution, centred in it (so that it is
//! symmetric wherever the box is), either the whole box or a plane through it at a fixed
//! coordinate.

use nalgebra::{Matrix2, Matrix3};

use crate::collision::CollisionModel;
use crate::error::ConfigError;
use crate::faults::FaultState;
use crate::feasibility::{feasible_by_lp, ForceBox, WrenchModel};
use crate::kinematics::cable_direction;
use crate::robot::{axes, Robot, Vec3};
use crate::statics::StaticsError;

/// Grids larger than this are refused (memory and time), points.
pub const MAX_GRID_POINTS: usize = 20_000_000;

/// Axis names of the 3D embedding.
pub const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// A regular grid of end-effector positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The 3D axes (0 = x, 1 = y, 2 = z) the grid runs along, in array order.
    pub axes: Vec<usize>,
    /// The coordinates along each of `axes`, m.
    pub coordinates: Vec<Vec<f64>>,
    /// The fixed coordinate of a plane (3D axis, value), if the grid is a slice.
    pub plane: Option<(usize, f64)>,
    /// The point every grid point starts from (the plane's value on its axis, 0 for the
    /// y of planar robots).
    base: Vec3,
}

impl Grid {
    /// The grid over `robot`'s workspace with spacing `resolution` (m), optionally only
    /// the plane where 3D axis `plane.0` equals `plane.1` (spatial robots only).
    pub fn new(robot: &Robot, resolution: f64, plane: Option<(usize, f64)>) -> Result<Self, ConfigError> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(ConfigError::new("resolution", format!("must be a positive length in m, got {resolution}")));
        }
        let ws = &robot.workspace;
        let mut base = Vec3::zeros();
        if let Some((axis, value)) = plane {
            if robot.dof == 2 {
                return Err(ConfigError::new(
                    "plane",
                    "a planar robot is mapped in its own x-z plane: leave plane unset",
                ));
            }
            if axis > 2 {
                return Err(ConfigError::new("plane", format!("axis must be x, y or z, got index {axis}")));
            }
            if !(value >= ws.min[axis] && value <= ws.max[axis]) {
                return Err(ConfigError::new(
                    "plane",
                    format!(
                        "{} = {value} is outside the workspace [{}, {}]",
                        AXIS_NAMES[axis], ws.min[axis], ws.max[axis]
                    ),
                ));
            }
            base[axis] = value;
        }
        let grid_axes: Vec<usize> =
            axes(robot.dof).iter().copied().filter(|a| plane.is_none_or(|p| p.0 != *a)).collect();
        let mut coordinates = Vec::with_capacity(grid_axes.len());
        let mut total = 1usize;
        for &axis in &grid_axes {
            let extent = ws.max[axis] - ws.min[axis];
            let count = (extent / resolution + 1e-9).floor() as usize + 1;
            total = total.saturating_mul(count);
            if total > MAX_GRID_POINTS {
                return Err(ConfigError::new(
                    "resolution",
                    format!(
                        "{resolution} m gives more than {MAX_GRID_POINTS} grid points; use a coarser grid or a plane"
                    ),
                ));
            }
            let offset = ws.min[axis] + (extent - (count - 1) as f64 * resolution) / 2.0;
            // Clamped so that rounding never puts a point outside the box.
            coordinates
                .push((0..count).map(|i| (offset + i as f64 * resolution).clamp(ws.min[axis], ws.max[axis])).collect());
        }
        Ok(Self { axes: grid_axes, coordinates, plane, base })
    }

    /// The number of points along each grid axis.
    pub fn shape(&self) -> Vec<usize> {
        self.coordinates.iter().map(Vec::len).collect()
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.coordinates.iter().map(Vec::len).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The position of flat (row-major, last axis fastest) index `index`.
    pub fn point(&self, index: usize) -> Vec3 {
        let mut p = self.base;
        let mut rest = index;
        for (axis, coords) in self.axes.iter().zip(&self.coordinates).rev() {
            p[*axis] = coords[rest % coords.len()];
            rest /= coords.len();
        }
        p
    }
}

/// How a map decides wrench feasibility.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeasibilityMethod {
    /// The closed form (hyperplane shifting): also what the env uses per step.
    HyperplaneShifting,
    /// One linear programme per pose and required-box vertex (Clarabel): slower.
    Lp,
}

impl FeasibilityMethod {
    pub const NAMES: [&'static str; 2] = ["hyperplane", "lp"];

    pub fn parse(name: &str) -> Result<Self, ConfigError> {
        match name {
            "hyperplane" => Ok(Self::HyperplaneShifting),
            "lp" => Ok(Self::Lp),
            other => Err(ConfigError::new("method", format!("unknown method {other:?}; use one of {:?}", Self::NAMES))),
        }
    }

    /// [`Self::parse`], and whether the method can map `robot`: the LP does not model
    /// failed cables, so a robot with `faults.scheduled` is mapped by hyperplane shifting.
    pub fn parse_for(name: &str, robot: &Robot) -> Result<Self, ConfigError> {
        let method = Self::parse(name)?;
        if method == Self::Lp && !robot.config.faults.scheduled.is_empty() {
            return Err(ConfigError::new(
                "method",
                "lp does not model failed cables; map a robot with faults.scheduled by hyperplane".to_string(),
            ));
        }
        Ok(method)
    }
}

/// Whether tensions within the limits hold `x` and produce every force of `required`,
/// decided by `method`.
pub fn wrench_feasible(
    robot: &Robot,
    x: &Vec3,
    required: ForceBox,
    method: FeasibilityMethod,
) -> Result<bool, StaticsError> {
    match method {
        FeasibilityMethod::Lp => feasible_by_lp(robot, x, &required),
        FeasibilityMethod::HyperplaneShifting => Ok(WrenchModel::with_required(robot, required).check(x).feasible),
    }
}

/// The 3D axis (index into [`AXIS_NAMES`]) of a map's `plane`, by name.
pub fn plane_axis(name: &str) -> Result<usize, ConfigError> {
    AXIS_NAMES
        .iter()
        .position(|a| *a == name)
        .ok_or_else(|| ConfigError::new("plane", format!("axis must be one of x, y, z, got {name:?}")))
}

/// Every check on every point of a grid (flat arrays in the grid's row-major order).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceMap {
    pub grid: Grid,
    /// Tensions within the limits hold the pose and produce the required wrench.
    pub wrench_feasible: Vec<bool>,
    /// Capacity margin, N (hyperplane shifting; negative where infeasible).
    pub capacity_margin: Vec<f64>,
    /// No two cables interfere.
    pub interference_free: Vec<bool>,
    /// Smallest centre-line distance between two cables that may interfere, m.
    pub min_cable_distance: Vec<f64>,
    /// No cable crosses the end-effector body and nothing touches an obstacle.
    pub collision_free: Vec<bool>,
    /// Translational stiffness, N/m: see [`translational_stiffness`].
    pub stiffness: Vec<f64>,
}

/// Map the checks over `grid` for `robot`, with the robot's required wrench. `progress`
/// is called with (points done, points in all) from time to time; when it returns false
/// the work stops and the result is `None` (a cancelled map).
///
/// A robot with `faults.scheduled` is mapped after all of them (a map without cable k:
/// `{cable: k, kind: break, time: 0}`): broken cables take no part in any check, weak
/// ones hold with their lowered limit, as in the env after a failure.
pub fn analyze(
    robot: &Robot,
    grid: Grid,
    method: FeasibilityMethod,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Option<WorkspaceMap>, StaticsError> {
    let total = grid.len();
    let mut faults = FaultState::scheduled(robot);
    faults.apply_scheduled(robot, usize::MAX);
    let broken: Vec<bool> = (0..robot.n_cables()).map(|k| faults.is_broken(k)).collect();
    let mut collision = CollisionModel::new(robot).map_err(|e| StaticsError::Infeasible { status: e.to_string() })?;
    (0..robot.n_cables()).filter(|k| broken[*k]).for_each(|k| collision.remove_cable(k));
    let required = ForceBox::of_robot(robot);
    let mut wrench = WrenchModel::with_cable_limits(robot, required, &faults.tension_limits(robot));
    let mut map = WorkspaceMap {
        wrench_feasible: Vec::with_capacity(total),
        capacity_margin: Vec::with_capacity(total),
        interference_free: Vec::with_capacity(total),
        min_cable_distance: Vec::with_capacity(total),
        collision_free: Vec::with_capacity(total),
        stiffness: Vec::with_capacity(total),
        grid,
    };
    let report_every = (total / 200).max(1);
    for index in 0..total {
        let x = map.grid.point(index);
        let w = wrench.check(&x);
        let feasible = match method {
            FeasibilityMethod::HyperplaneShifting => w.feasible,
            FeasibilityMethod::Lp => feasible_by_lp(robot, &x, &required)?,
        };
        let c = collision.check(&x);
        map.wrench_feasible.push(feasible);
        map.capacity_margin.push(w.capacity_margin);
        map.interference_free.push(!c.interference);
        map.min_cable_distance.push(c.min_cable_distance);
        map.collision_free.push(!(c.ee_collision || c.obstacle_collision));
        map.stiffness.push(stiffness_of_cables(robot, &x, &broken));
        if ((index + 1) % report_every == 0 || index + 1 == total) && !progress(index + 1, total) {
            return Ok(None);
        }
    }
    Ok(Some(map))
}

/// Translational stiffness at `x`, N/m: the smallest eigenvalue, over the robot's axes,
/// of K = c sum_k n_k n_k^T, the stiffness of the cables (each c = `elastic.cable_stiffness`)
/// against a small displacement of the end effector (thesis 2.2, fig. 2.3). The geometric
/// term sum_k T_k / L_k (I - n_k n_k^T) is left out: at the static-hold tensions of the
/// shipped robots it is at most 26 N/m in their target boxes, under 0.16 % of the cable
/// term.
pub fn translational_stiffness(robot: &Robot, x: &Vec3) -> f64 {
    stiffness_of_cables(robot, x, &vec![false; robot.n_cables()])
}

/// [`translational_stiffness`] of the cables not `left_out`.
fn stiffness_of_cables(robot: &Robot, x: &Vec3, left_out: &[bool]) -> f64 {
    let c = robot.config.elastic.cable_stiffness;
    let mut k = Matrix3::zeros();
    for (pivot, _) in robot.pivots.iter().zip(left_out).filter(|(_, out)| !**out) {
        let (n, _) = cable_direction(pivot, x);
        k += n * n.transpose() * c;
    }
    if robot.dof == 2 {
        Matrix2::new(k[(0, 0)], k[(0, 2)], k[(2, 0)], k[(2, 2)]).symmetric_eigenvalues().min()
    } else {
        k.symmetric_eigenvalues().min()
    }
}
