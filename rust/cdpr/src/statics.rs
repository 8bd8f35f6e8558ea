//! Static tension distribution: the cable tensions that hold the end effector still.
//!
//! Solves the quadratic programme
//!     min 1/2 |T|^2  s.t.  sum_k T_k n_k + m g = f_required,  T_min <= T <= T_max
//! with the Clarabel interior-point solver. The minimum-norm solution is the least
//! energy hold (currents are proportional to tensions); the env starts every episode
//! in this equilibrium so that the first observation has meaningful currents. The same
//! constraints without an objective are the LP of the wrench-feasibility check
//! (`feasibility.rs`).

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
    /// Nothing: any tensions that satisfy the constraints (an LP feasibility problem).
    Feasibility,
}

/// Minimum-norm tensions within the limits such that the cables and gravity produce
/// `required_force` (zero for a static hold) on the end effector at `x`.
pub fn tension_distribution(robot: &Robot, x: &Vec3, required_force: &Vec3) -> Result<Vec<f64>, StaticsError> {
    let (status, tension) = solve_tensions(robot, x, required_force, Objective::MinimumNorm)?;
    match status {
        SolverStatus::Solved => Ok(tension),
        status => Err(StaticsError::Infeasible { status: format!("{status:?}") }),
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
    let n = robot.n_cables();
    let axes = axes(robot.dof);
    let dof = axes.len();
    let [t_min, t_max] = robot.tension_limits();
    let rows = dof + 2 * n;

    // Constraint matrix, column k: [n_k over the axes; e_k; -e_k].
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
        nzval.push(1.0);
        rowval.push(dof + n + k);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
    let mut b = Vec::with_capacity(rows);
    let target = required_force - robot.weight;
    b.extend(axes.iter().map(|&axis| target[axis]));
    b.extend(std::iter::repeat_n(t_max, n));
    b.extend(std::iter::repeat_n(-t_min, n));

    let p = match objective {
        Objective::MinimumNorm => CscMatrix::identity(n),
        Objective::Feasibility => CscMatrix::zeros((n, n)),
    };
    let q = vec![0.0; n];
    let cones = [SupportedConeT::ZeroConeT(dof), SupportedConeT::NonnegativeConeT(2 * n)];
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
