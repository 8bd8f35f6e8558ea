//! Wrench feasibility of a pose (model.md §8): do cable tensions within the limits exist
//! that hold the end effector against gravity and, optionally, produce every net force
//! of a required box?
//!
//! The cables produce the forces sum_k T_k n_k with T_min <= T_k <= T_max: a zonotope
//! Z = c + sum_k [-dT_k/2, dT_k/2] n_k in force space (c = sum_k (T_min + T_max)/2 n_k,
//! dT_k = T_max - T_min). The pose is feasible when the set R of forces the cables must
//! produce, the box {f - m g : f in the required box}, lies inside Z. Two methods:
//!
//! - **hyperplane shifting** (closed form, Bouchard, Moore and Gosselin 2010; Gouttefarde
//!   et al. 2015): every facet of Z is orthogonal to dof - 1 of the cable directions, so
//!   the facet normals are e = n_i x n_j over all pairs (3D) or the perpendiculars of
//!   each n_i (planar), C(n, dof - 1) candidates. Along a unit normal e, Z reaches
//!   e.c + sum_k dT_k/2 |e.n_k| on both sides, so the signed distance from R to the pair
//!   of facets is `s(e) = sum_k dT_k/2 |e.n_k| - |e.(c - r_c)| - sum_i |e_i| h_i`
//!   (r_c, h: centre and half-widths of R). The **capacity margin** is min_e s(e) in N:
//!   how much force the cables could still add in the weakest direction (positive:
//!   feasible; negative: by how much the weakest direction falls short). Cables with
//!   the same pivot (the two cables of a parallelogram pair) always point the same way,
//!   so they count as one generator with the summed range: 8 generators and 28 facets on
//!   cdpr12 instead of 12 and 66.
//! - **linear programme** (Clarabel): for each vertex f of the required box, find T with
//!   sum_k T_k n_k = f - m g within the limits (`statics::solve_tensions` with no
//!   objective). Slower, independent, and used to cross-check the closed form.
//!
//! The closed form runs every control step (it allocates nothing); the LP serves maps on
//! demand and the tests.

use clarabel::solver::SolverStatus;

use crate::error::ConfigError;
use crate::faults::FaultState;
use crate::kinematics::cable_direction;
use crate::robot::{checked_point, embed, Robot, Vec3};
use crate::statics::{path_acceleration, solve_tensions, Objective, StaticsError};
use crate::trajectory::Trajectory;

/// Facet normals shorter than this (from parallel cables) are skipped.
const MIN_NORMAL: f64 = 1e-12;

/// Wrench feasibility and capacity margin of one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchReport {
    /// The capacity margin is not negative: tensions within the limits hold the pose.
    pub feasible: bool,
    /// Capacity margin, N (see the module docs); -inf when the cables span no volume.
    pub capacity_margin: f64,
}

impl WrenchReport {
    /// Nothing was computed.
    pub const UNCHECKED: Self = Self { feasible: false, capacity_margin: f64::NAN };
}

/// Cables sharing one pivot: one zonotope generator.
#[derive(Debug, Clone)]
struct Generator {
    pivot: Vec3,
    /// Sum over its cables of (T_min + T_max) / 2, N.
    mid: f64,
    /// Sum over its cables of (T_max - T_min) / 2, N.
    half_range: f64,
}

/// The required force box (N) as centre and half-widths in 3D.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceBox {
    pub centre: Vec3,
    pub half: Vec3,
}

impl ForceBox {
    /// No force besides holding the weight.
    pub const ZERO: Self = Self { centre: Vec3::new(0.0, 0.0, 0.0), half: Vec3::new(0.0, 0.0, 0.0) };

    /// From corners in robot coordinates.
    pub fn from_corners(min: &[f64], max: &[f64], dof: usize) -> Self {
        let (lo, hi) = (embed(min, dof), embed(max, dof));
        Self { centre: (lo + hi) / 2.0, half: (hi - lo) / 2.0 }
    }

    /// The box a caller gives as corners `(min, max)` in robot coordinates (each finite,
    /// min <= max on every axis), or the robot's configured one for `None`.
    pub fn given_or_configured(robot: &Robot, corners: Option<(&[f64], &[f64])>) -> Result<Self, ConfigError> {
        let Some((min, max)) = corners else { return Ok(Self::of_robot(robot)) };
        checked_point(min, robot.dof, "wrench.min")?;
        checked_point(max, robot.dof, "wrench.max")?;
        if min.iter().zip(max).any(|(lo, hi)| lo > hi) {
            return Err(ConfigError::new("wrench", format!("min {min:?} must not exceed max {max:?} on any axis")));
        }
        Ok(Self::from_corners(min, max, robot.dof))
    }

    /// The robot's configured `checks.required_wrench` (zero when absent).
    pub fn of_robot(robot: &Robot) -> Self {
        match &robot.config.checks.required_wrench {
            Some(b) => Self::from_corners(&b.min, &b.max, robot.dof),
            None => Self::ZERO,
        }
    }

    /// The box's distinct vertices.
    fn vertices(&self) -> Vec<Vec3> {
        let mut out = vec![self.centre - self.half];
        for axis in 0..3 {
            if self.half[axis] > 0.0 {
                let shifted: Vec<Vec3> = out
                    .iter()
                    .map(|v| {
                        let mut w = *v;
                        w[axis] += 2.0 * self.half[axis];
                        w
                    })
                    .collect();
                out.extend(shifted);
            }
        }
        out
    }
}

/// The hyperplane-shifting model of one robot, built once, with its scratch.
#[derive(Debug, Clone)]
pub struct WrenchModel {
    generators: Vec<Generator>,
    planar: bool,
    /// Forces the cables must produce: the required box minus the weight.
    demand: ForceBox,
    /// Per-pose scratch: each generator's unit direction; for generator pairs (i, j) at
    /// i * m + j the facet normal n_i x n_j and the sum over k of dT_k/2 |(n_i x n_j).n_k|.
    directions: Vec<Vec3>,
    normals: Vec<Vec3>,
    reach: Vec<f64>,
}

impl WrenchModel {
    /// The model of `robot` with its configured required wrench.
    pub fn new(robot: &Robot) -> Self {
        Self::with_required(robot, ForceBox::of_robot(robot))
    }

    /// The model of `robot` with required net force box `required`.
    pub fn with_required(robot: &Robot, required: ForceBox) -> Self {
        Self::with_cable_limits(robot, required, &vec![Some(robot.tension_limits()); robot.n_cables()])
    }

    /// The model of `robot` with required net force box `required` and each cable's
    /// tension limits [T_min, T_max], N (`None`: the cable takes no part, as a broken one).
    pub fn with_cable_limits(robot: &Robot, required: ForceBox, limits: &[Option<[f64; 2]>]) -> Self {
        let mut generators: Vec<Generator> = Vec::new();
        for (pivot, [t_min, t_max]) in robot.pivots.iter().zip(limits).filter_map(|(p, l)| Some((p, (*l)?))) {
            match generators.iter_mut().find(|g| (g.pivot - pivot).norm() < 1e-12) {
                Some(g) => {
                    g.mid += (t_min + t_max) / 2.0;
                    g.half_range += (t_max - t_min) / 2.0;
                }
                None => generators.push(Generator {
                    pivot: *pivot,
                    mid: (t_min + t_max) / 2.0,
                    half_range: (t_max - t_min) / 2.0,
                }),
            }
        }
        let demand = ForceBox { centre: required.centre - robot.weight, half: required.half };
        let m = generators.len();
        Self {
            generators,
            planar: robot.dof == 2,
            demand,
            directions: vec![Vec3::zeros(); m],
            normals: vec![Vec3::zeros(); m * m],
            reach: vec![0.0; m * m],
        }
    }

    /// Capacity margin and feasibility at end-effector centre `x` (hyperplane shifting).
    pub fn check(&mut self, x: &Vec3) -> WrenchReport {
        let mut centre = Vec3::zeros();
        for (dir, g) in self.directions.iter_mut().zip(&self.generators) {
            *dir = cable_direction(&g.pivot, x).0;
            centre += *dir * g.mid;
        }
        let offset = centre - self.demand.centre;
        let m = self.generators.len();
        let mut margin = f64::INFINITY;
        if self.planar {
            for i in 0..m {
                // In-plane perpendicular of n_i (the plane is y = 0).
                let n = self.directions[i];
                let normal = Vec3::new(n.z, 0.0, -n.x);
                let reach =
                    self.directions.iter().zip(&self.generators).map(|(d, g)| g.half_range * normal.dot(d).abs()).sum();
                margin = margin.min(self.facet_margin(normal, reach, &offset));
            }
        } else {
            // |(n_i x n_j).n_k| is the same for the three facets of the triple {i, j, k}:
            // compute it once and add it to each facet's reach.
            self.reach.fill(0.0);
            for i in 0..m {
                for j in i + 1..m {
                    self.normals[i * m + j] = self.directions[i].cross(&self.directions[j]);
                }
            }
            for i in 0..m {
                for j in i + 1..m {
                    let normal = self.normals[i * m + j];
                    for k in j + 1..m {
                        let volume = normal.dot(&self.directions[k]).abs();
                        self.reach[i * m + j] += self.generators[k].half_range * volume;
                        self.reach[i * m + k] += self.generators[j].half_range * volume;
                        self.reach[j * m + k] += self.generators[i].half_range * volume;
                    }
                }
            }
            for i in 0..m {
                for j in i + 1..m {
                    margin = margin.min(self.facet_margin(self.normals[i * m + j], self.reach[i * m + j], &offset));
                }
            }
        }
        if margin == f64::INFINITY {
            margin = f64::NEG_INFINITY; // no facet: the cables span no volume
        }
        WrenchReport { feasible: margin >= 0.0, capacity_margin: margin }
    }

    /// s(e) of the module docs for the facet pair with (unnormalised) normal `normal`
    /// and sum_k dT_k/2 |normal . n_k| = `reach`; +inf for a degenerate normal (from
    /// parallel cables), so that it never sets the minimum.
    #[inline]
    fn facet_margin(&self, normal: Vec3, reach: f64, offset: &Vec3) -> f64 {
        let length = normal.norm();
        if length < MIN_NORMAL {
            return f64::INFINITY;
        }
        (reach - normal.dot(offset).abs() - normal.abs().dot(&self.demand.half)) / length
    }
}

/// Wrench feasibility at `x` by linear programming: for every vertex of the `required`
/// net force box, do tensions within the limits produce it? `Ok(false)` is a proof of
/// infeasibility from the solver; an error is a solver that decided neither way.
pub fn feasible_by_lp(robot: &Robot, x: &Vec3, required: &ForceBox) -> Result<bool, StaticsError> {
    for force in required.vertices() {
        let (status, _) = solve_tensions(robot, x, &force, Objective::Feasibility)?;
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Ok(false),
            status => return Err(StaticsError::Infeasible { status: format!("undecided: {status:?}") }),
        }
    }
    Ok(true)
}

/// [`path_feasibility`] of `trajectory`'s precomputed path at the robot's control period;
/// `None` for a trajectory drawn during the episode.
pub fn trajectory_feasibility(robot: &Robot, trajectory: &Trajectory) -> Option<Vec<bool>> {
    trajectory.path().map(|points| path_feasibility(robot, points, robot.config.dt))
}

/// [`path_holdability`] of `trajectory`'s precomputed path; `None` for a trajectory drawn
/// during the episode.
pub fn trajectory_holdability(robot: &Robot, trajectory: &Trajectory) -> Option<Vec<bool>> {
    trajectory.path().map(|points| path_holdability(robot, points))
}

/// Which points of a timed path (one per control period `dt`) the cables can follow:
/// point i is feasible when tensions within the limits produce m a_i besides holding the
/// weight at the point, a_i being the path's acceleration by central differences (zero
/// at the ends). A target whose point is infeasible demands more force than the current
/// limits allow, so no controller can track it there exactly. The robot's scheduled
/// failures (`faults.scheduled`) count from the control step they take effect in, point
/// i being step i: from there on a broken cable takes no part and a weak one has its
/// lowered limit, so the result says where the remaining cables cannot follow the path.
pub fn path_feasibility(robot: &Robot, points: &[Vec3], dt: f64) -> Vec<bool> {
    let m = robot.mass();
    along_path(robot, points, |i| ForceBox { centre: path_acceleration(points, dt, i) * m, half: Vec3::zeros() })
}

/// Which points of a path (one per control step) the cables can hold the end effector
/// at: the env's own per-step check (the weight and the robot's `checks.required_wrench`),
/// with the robot's scheduled failures from their steps as in [`path_feasibility`]. After
/// a failure, an episode ends only at poses the remaining cables cannot hold.
pub fn path_holdability(robot: &Robot, points: &[Vec3]) -> Vec<bool> {
    let required = ForceBox::of_robot(robot);
    along_path(robot, points, |_| required)
}

/// Whether tensions within each step's limits (scheduled failures in effect from their
/// step) produce `required(i)` at point i, for every point of `points`.
fn along_path(robot: &Robot, points: &[Vec3], required: impl Fn(usize) -> ForceBox) -> Vec<bool> {
    let mut faults = FaultState::scheduled(robot);
    let mut limits = faults.tension_limits(robot);
    (0..points.len())
        .map(|i| {
            if faults.apply_scheduled(robot, i) {
                limits = faults.tension_limits(robot);
            }
            WrenchModel::with_cable_limits(robot, required(i), &limits).check(&points[i]).feasible
        })
        .collect()
}
