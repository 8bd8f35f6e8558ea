//! The checks an env runs once per control step (model.md §8) and which of them end an
//! episode (`checks` in the robot config): collisions ([`crate::collision`]) and wrench
//! feasibility ([`crate::feasibility`]), each skipped when switched off.

use crate::collision::{CollisionModel, CollisionReport};
use crate::config::TerminationCause;
use crate::error::ConfigError;
use crate::faults::FaultState;
use crate::feasibility::{ForceBox, WrenchModel, WrenchReport};
use crate::robot::{Robot, Vec3};

/// Everything the checks found at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckReport {
    pub collision: CollisionReport,
    pub wrench: WrenchReport,
}

impl CheckReport {
    pub const UNCHECKED: Self = Self { collision: CollisionReport::UNCHECKED, wrench: WrenchReport::UNCHECKED };
}

/// Every check at end-effector centre `x`, whether or not the robot's config switches it
/// on per step, with the robot's required wrench (a single-pose check).
pub fn check_pose(robot: &Robot, x: &Vec3) -> Result<CheckReport, ConfigError> {
    Ok(CheckReport { collision: CollisionModel::new(robot)?.check(x), wrench: WrenchModel::new(robot).check(x) })
}

/// The per-step checks of one robot, with their scratch (one per env).
#[derive(Debug, Clone)]
pub struct StepChecks {
    collision: Option<CollisionModel>,
    wrench: Option<WrenchModel>,
    terminate_on: Vec<TerminationCause>,
}

impl StepChecks {
    pub fn new(robot: &Robot) -> Result<Self, ConfigError> {
        let checks = &robot.config.checks;
        Ok(Self {
            collision: checks.collisions.then(|| CollisionModel::new(robot)).transpose()?,
            wrench: checks.wrench_feasibility.then(|| WrenchModel::new(robot)),
            terminate_on: checks.terminate_on.clone(),
        })
    }

    /// Bring the checks of `robot` up to date with its failed cables ([`crate::faults`]):
    /// broken cables take no further part in the collision tests or the wrench
    /// feasibility, weak ones count with their lowered upper tension limit.
    pub fn apply_faults(&mut self, robot: &Robot, faults: &FaultState) {
        if let Some(collision) = &mut self.collision {
            (0..robot.n_cables()).filter(|k| faults.is_broken(*k)).for_each(|k| collision.remove_cable(k));
        }
        if self.wrench.is_some() {
            let limits = faults.tension_limits(robot);
            self.wrench = Some(WrenchModel::with_cable_limits(robot, ForceBox::of_robot(robot), &limits));
        }
    }

    /// Run the enabled checks at end-effector centre `x` (nothing for a non-finite `x`).
    pub fn run(&mut self, x: &Vec3) -> CheckReport {
        if !x.iter().all(|v| v.is_finite()) {
            return CheckReport::UNCHECKED;
        }
        CheckReport {
            collision: self.collision.as_mut().map_or(CollisionReport::UNCHECKED, |c| c.check(x)),
            wrench: self.wrench.as_mut().map_or(WrenchReport::UNCHECKED, |w| w.check(x)),
        }
    }

    /// The configured causes that `report` (and `outside_workspace`, `slack`) trigger.
    pub fn failed(&self, outside_workspace: bool, report: &CheckReport, slack: &[bool]) -> Vec<TerminationCause> {
        self.terminate_on.iter().copied().filter(|cause| fails(*cause, outside_workspace, report, slack)).collect()
    }

    /// Whether one of the configured causes ends the episode.
    pub fn terminates(&self, outside_workspace: bool, report: &CheckReport, slack: &[bool]) -> bool {
        self.terminate_on.iter().any(|cause| fails(*cause, outside_workspace, report, slack))
    }
}

fn fails(cause: TerminationCause, outside_workspace: bool, report: &CheckReport, slack: &[bool]) -> bool {
    match cause {
        TerminationCause::Workspace => outside_workspace,
        TerminationCause::Interference => report.collision.interference,
        TerminationCause::EeCollision => report.collision.ee_collision,
        TerminationCause::ObstacleCollision => report.collision.obstacle_collision,
        // A NaN margin (not computed) is not a failure; validation makes sure it is computed.
        TerminationCause::WrenchInfeasible => report.wrench.capacity_margin < 0.0,
        TerminationCause::Slack => slack.iter().any(|s| *s),
    }
}
