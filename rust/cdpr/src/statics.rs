//! Static tension distribution: the cable tensions that hold the end effector still.
//!
//! Solves the quadratic programme
//!     min 1/2 |T|^2  s.t.  sum_k T_k n_k + m g = f_required,  T_min <= T <= T_max
//! with the Clarabel interior-point solver. The minimum-norm solution is the least
//! energy hold (currents are proportional to tensions); the env starts every episode
//! in this equilibrium so that the first observation has meaningful currents. The same
//! constraints without an objective are the LP of the wrench-feasibility check
//! (`feasibility.rs`); with the sum of the tensions as the objective (and the cables'
//! limits or only T >= 0) they give the current floor of a path (`path_current_floor`):
//! the least current a controller can draw while moving the end effector along it.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::kinematics::cable_direction;
use crate::robot::{axes, Robot, Vec3};

/// Why no tension distribution was found.
#[derive(Debug, Clone, PartialEq)]
pub enum StaticsError {
    /// No tensions within the limits balance the load at this pose.
    Infeasible { status: String },
}

impl std::fmt::Display for StaticsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StaticsError::Infeasible { status } => {
                write!(f, "no cable tensions within the current limits hold this pose (solver status: {status})")
            }
        }
    }
}

/// What the tension programme minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// 1/2 |T|^2: the least-energy tensions (a QP).
    MinimumNorm,
    /// sum_k T_k: the least total tension, so the least total current (an LP).
    MinimumSum,
    /// Nothing: any tensions that satisfy the constraints (an LP feasibility problem).
    Feasibility,
}

/// Minimum-norm tensions within the limits such that the cables and gravity produce
/// `required_force` (zero for a static hold) on the end effector at `x`.
pub fn tension_distribution(robot: &Robot, x: &Vec3, required_force: &Vec3) -> Result<Vec<f64>, StaticsError> {
    solved_tensions(robot, x, required_force, Objective::MinimumNorm)
}

/// The tensions within the limits with the least sum (so the least total current: tension
/// is current times K_c / r) such that the cables and gravity produce `required_force`
/// on the end effector at `x`.
pub fn least_total_tension(robot: &Robot, x: &Vec3, required_force: &Vec3) -> Result<Vec<f64>, StaticsError> {
    solved_tensions(robot, x, required_force, Objective::MinimumSum)
}

fn solved_tensions(
    robot: &Robot,
    x: &Vec3,
    required_force: &Vec3,
    objective: Objective,
) -> Result<Vec<f64>, StaticsError> {
    checked(solve_tensions(robot, x, required_force, objective)?)
}

fn checked((status, tension): (SolverStatus, Vec<f64>)) -> Result<Vec<f64>, StaticsError> {
    match status {
        SolverStatus::Solved => Ok(tension),
        status => Err(StaticsError::Infeasible { status: format!("{status:?}") }),
    }
}

/// Which tensions the current floor of a path allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FloorTensions {
    /// Any T_k >= 0 (cables cannot push): a strict lower bound on the current, since the
    /// current of a step drifts out of the limits as the winding speed changes (model.md
    /// section 4).
    NonNegative,
    /// Within the current limits: the least current of a controller whose currents stay
    /// inside them.
    WithinLimits,
}

/// The current floor of a path: at each of `points` (end-effector centres every `dt` s),
/// the least mean current over the cables, A, whose tensions (as `tensions` allows)
/// produce the force that the point's acceleration needs (its second difference; zero at
/// both ends), NaN where none do. With taut ideal cables the currents set the net force
/// exactly (model.md §3), so a controller that moves the end effector along this path
/// draws at least the `NonNegative` floor at each instant; whatever it draws above it is
/// internal tension, cables pulling against each other without moving the end effector.
pub fn path_current_floor(robot: &Robot, points: &[Vec3], dt: f64, tensions: FloorTensions) -> Vec<f64> {
    let m = robot.mass();
    let per_cable = 1.0 / (robot.tension_per_amp * robot.n_cables() as f64);
    let limits = match tensions {
        FloorTensions::NonNegative => [0.0, f64::INFINITY],
        FloorTensions::WithinLimits => robot.tension_limits(),
    };
    (0..points.len())
        .map(|i| {
            let force = path_acceleration(points, dt, i) * m;
            solve_tensions_within(robot, &points[i], &force, Objective::MinimumSum, limits)
                .and_then(checked)
                .map_or(f64::NAN, |t| t.iter().sum::<f64>() * per_cable)
        })
        .collect()
}

/// The acceleration at point `i` of a path sampled every `dt` s (the second difference;
/// zero at both ends, where the path starts or ends at rest).
pub fn path_acceleration(points: &[Vec3], dt: f64, i: usize) -> Vec3 {
    if i == 0 || i + 1 >= points.len() {
        Vec3::zeros()
    } else {
        (points[i + 1] - 2.0 * points[i] + points[i - 1]) / (dt * dt)
    }
}

/// Solve sum_k T_k n_k + m g = `required_force`, T_min <= T <= T_max at `x` with Clarabel
/// for `objective`; the solver's status and its tensions (clamped to the limits).
pub fn solve_tensions(
    robot: &Robot,
    x: &Vec3,
    required_force: &Vec3,
    objective: Objective,
) -> Result<(SolverStatus, Vec<f64>), StaticsError> {
    solve_tensions_within(robot, x, required_force, objective, robot.tension_limits())
}

/// [`solve_tensions`] with the tension limits `[t_min, t_max]` given (`t_max` may be
/// infinite: no upper limit).
pub fn solve_tensions_within(
    robot: &Robot,
    x: &Vec3,
    required_force: &Vec3,
    objective: Objective,
    [t_min, t_max]: [f64; 2],
) -> Result<(SolverStatus, Vec<f64>), StaticsError> {
    let n = robot.n_cables();
    let axes = axes(robot.dof);
    let dof = axes.len();
    let upper = t_max.is_finite();
    let bounds = if upper { 2 * n } else { n };
    let rows = dof + bounds;

    // Constraint matrix, column k: [n_k over the axes; -e_k (lower limit); e_k (upper)].
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(n * (dof + 2));
    let mut nzval = Vec::with_capacity(n * (dof + 2));
    colptr.push(0);
    for (k, pivot) in robot.pivots.iter().enumerate() {
        let (dir, _) = cable_direction(pivot, x);
        for (r, &axis) in axes.iter().enumerate() {
            rowval.push(r);
            nzval.push(dir[axis]);
        }
        rowval.push(dof + k);
        nzval.push(-1.0);
        if upper {
            rowval.push(dof + n + k);
            nzval.push(1.0);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
    let mut b = Vec::with_capacity(rows);
    let target = required_force - robot.weight;
    b.extend(axes.iter().map(|&axis| target[axis]));
    b.extend(std::iter::repeat_n(-t_min, n));
    if upper {
        b.extend(std::iter::repeat_n(t_max, n));
    }

    let p = match objective {
        Objective::MinimumNorm => CscMatrix::identity(n),
        Objective::MinimumSum | Objective::Feasibility => CscMatrix::zeros((n, n)),
    };
    let q = vec![if objective == Objective::MinimumSum { 1.0 } else { 0.0 }; n];
    let cones = [SupportedConeT::ZeroConeT(dof), SupportedConeT::NonnegativeConeT(bounds)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| StaticsError::Infeasible { status: format!("settings: {e:?}") })?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| StaticsError::Infeasible { status: format!("setup: {e:?}") })?;
    solver.solve();
    let tension = solver.solution.x.iter().map(|t| t.clamp(t_min, t_max)).collect();
    Ok((solver.solution.status, tension))
}
