//! Domain randomisation (docs/model.md §9): the physical robot an episode simulates,
//! drawn from the `randomize:` section of the robot config, and the per-episode
//! parameters every env reports.
//!
//! Only the simulated body changes (mass, geometry, motor constants, elastic model) and
//! what the sensors add (observation noise, pose-estimation error). The nominal robot
//! stays what controllers and targets know: target lengths are the nominal inverse
//! kinematics of the target, observations are normalised with the nominal settings and
//! the PID models the nominal robot, so a drawn anchor error acts as a calibration error.

use std::sync::Arc;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{RandomizeConfig, RobotConfig};
use crate::robot::Robot;
use crate::snapshot::{self, SnapshotError};

/// The per-env entries of the episode parameters, in order, before the per-cable offsets.
pub const SCALAR_PARAMETERS: [&str; 9] = [
    "mass",
    "observation_noise",
    "pose_error",
    "torque_constant",
    "speed_gain",
    "cable_stiffness",
    "cable_damping",
    "motor_inertia",
    "trajectory_component",
];

/// Names of the episode-parameter entries of a robot: [`SCALAR_PARAMETERS`], then each
/// cable's anchor offset and attachment offset per robot coordinate (`anchor_offset[k].x`).
pub fn parameter_names(n_cables: usize, dof: usize) -> Vec<String> {
    let axes: &[&str] = if dof == 2 { &["x", "z"] } else { &["x", "y", "z"] };
    let mut names: Vec<String> = SCALAR_PARAMETERS.iter().map(|s| s.to_string()).collect();
    for what in ["anchor_offset", "attachment_offset"] {
        for k in 0..n_cables {
            names.extend(axes.iter().map(|a| format!("{what}[{k}].{a}")));
        }
    }
    names
}

/// Length of the episode parameters of an n-cable robot with `dof` coordinates.
pub fn parameter_dim(n_cables: usize, dof: usize) -> usize {
    SCALAR_PARAMETERS.len() + 2 * n_cables * dof
}

/// What one episode drew.
#[derive(Debug, Clone)]
pub struct EpisodeDraw {
    /// The robot the episode simulates; `None` when nothing physical is drawn (the
    /// nominal robot is simulated).
    pub physical: Option<Arc<Robot>>,
    /// Observation noise standard deviation and truncation, normalised units.
    pub noise_std: f64,
    pub noise_truncation: f64,
    /// Standard deviation of the per-step error of the centralised position estimate, m.
    pub pose_error: f64,
    /// Entries per [`parameter_names`], except `trajectory_component` (set by the env).
    pub parameters: Vec<f64>,
}

impl EpisodeDraw {
    /// The nominal robot's episode: nothing drawn.
    pub fn nominal(robot: &Robot) -> Self {
        let o = &robot.config.observation;
        let mut draw = Self {
            physical: None,
            noise_std: o.noise_std,
            noise_truncation: o.noise_truncation,
            pose_error: 0.0,
            parameters: vec![0.0; parameter_dim(robot.n_cables(), robot.dof)],
        };
        draw.record(&robot.config, None);
        draw
    }

    /// Draw an episode of `nominal` from its `randomize` section (see the module docs).
    /// Entries are drawn in [`SCALAR_PARAMETERS`] order, then the offsets cable by cable,
    /// each only when configured, so adding a range changes only the draws after it.
    pub fn draw(nominal: &Robot, rng: &mut ChaCha8Rng) -> Self {
        let r: &RandomizeConfig = &nominal.config.randomize;
        let mut draw = Self::nominal(nominal);
        let mut uniform =
            |range: Option<[f64; 2]>| range.map(|[lo, hi]| if lo < hi { rng.random_range(lo..=hi) } else { lo });
        let mut config = nominal.config.clone();
        let mass = uniform(r.mass);
        if let Some(std) = uniform(r.observation_noise) {
            let o = &nominal.config.observation;
            let ratio = if o.noise_std > 0.0 { o.noise_truncation / o.noise_std } else { 10.0 };
            draw.noise_std = std;
            draw.noise_truncation = std * ratio;
        }
        draw.pose_error = uniform(r.pose_error).unwrap_or(0.0);
        let torque = uniform(r.torque_constant_scale);
        let speed = uniform(r.speed_gain_scale);
        let stiffness = uniform(r.cable_stiffness_scale);
        let damping = uniform(r.cable_damping_scale);
        let inertia = uniform(r.motor_inertia_scale);
        let mut physical = mass.is_some()
            || [torque, speed, stiffness, damping, inertia].iter().any(Option::is_some)
            || r.anchor_error.is_some()
            || r.attachment_error.is_some();
        if let Some(m) = mass {
            config.mass = m;
        }
        let scale = |value: &mut f64, factor: Option<f64>| {
            if let Some(f) = factor {
                *value *= f;
            }
        };
        scale(&mut config.motor.torque_constant, torque);
        scale(&mut config.motor.speed_gain, speed);
        scale(&mut config.elastic.cable_stiffness, stiffness);
        scale(&mut config.elastic.cable_damping, damping);
        scale(&mut config.elastic.motor_inertia, inertia);
        let mut offsets = |error: Option<f64>, point: fn(&mut crate::config::CableConfig) -> &mut Vec<f64>| {
            let Some(e) = error.filter(|e| *e > 0.0) else { return vec![] };
            config
                .cables
                .iter_mut()
                .flat_map(|cable| {
                    point(cable)
                        .iter_mut()
                        .map(|x| {
                            let d = rng.random_range(-e..=e);
                            *x += d;
                            d
                        })
                        .collect::<Vec<f64>>()
                })
                .collect()
        };
        let anchor = offsets(r.anchor_error, |c| &mut c.anchor);
        let attachment = offsets(r.attachment_error, |c| &mut c.attachment);
        physical &= config != nominal.config;
        draw.physical = physical.then(|| Arc::new(Robot::from_drawn(config.clone())));
        draw.record(&config, Some((&anchor, &attachment)));
        draw
    }

    /// Write the parameters in effect into `self.parameters`.
    fn record(&mut self, config: &RobotConfig, offsets: Option<(&[f64], &[f64])>) {
        let p = &mut self.parameters;
        let scalars = [
            config.mass,
            self.noise_std,
            self.pose_error,
            config.motor.torque_constant,
            config.motor.speed_gain,
            config.elastic.cable_stiffness,
            config.elastic.cable_damping,
            config.elastic.motor_inertia,
            -1.0, // trajectory_component: the env writes it
        ];
        p[..scalars.len()].copy_from_slice(&scalars);
        let per_cable = (p.len() - scalars.len()) / 2;
        let (anchor, attachment) = p[scalars.len()..].split_at_mut(per_cable);
        if let Some((a, b)) = offsets {
            if !a.is_empty() {
                anchor.copy_from_slice(a);
            }
            if !b.is_empty() {
                attachment.copy_from_slice(b);
            }
        }
    }
}

/// An [`EpisodeDraw`] in a snapshot: the physical robot as its config's YAML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct DrawSnapshot {
    physical: Option<String>,
    noise_std: f64,
    noise_truncation: f64,
    pose_error: f64,
    parameters: Vec<f64>,
}

impl EpisodeDraw {
    pub(crate) fn snapshot(&self) -> Result<DrawSnapshot, SnapshotError> {
        let Self { physical, noise_std, noise_truncation, pose_error, parameters } = self;
        Ok(DrawSnapshot {
            physical: physical.as_ref().map(|robot| snapshot::config_yaml(&robot.config)).transpose()?,
            noise_std: *noise_std,
            noise_truncation: *noise_truncation,
            pose_error: *pose_error,
            parameters: parameters.clone(),
        })
    }

    /// The draw of `saved`, an episode of `nominal`.
    pub(crate) fn restore(nominal: &Robot, saved: DrawSnapshot) -> Result<Self, SnapshotError> {
        let (n, dof) = (nominal.n_cables(), nominal.dof);
        snapshot::check_len("episode parameters", saved.parameters.len(), parameter_dim(n, dof))?;
        let physical = match saved.physical {
            None => None,
            Some(yaml) => {
                let config: RobotConfig = serde_norway::from_str(&yaml)
                    .map_err(|e| SnapshotError::Corrupted(format!("the episode's robot: {e}")))?;
                if !is_draw_of(&nominal.config, &config) {
                    return Err(SnapshotError::Mismatch(format!(
                        "the episode's robot differs from robot {:?} in more than what `randomize` draws",
                        nominal.config.name
                    )));
                }
                Some(Arc::new(Robot::from_drawn(config)))
            }
        };
        Ok(Self {
            physical,
            noise_std: saved.noise_std,
            noise_truncation: saved.noise_truncation,
            pose_error: saved.pose_error,
            parameters: saved.parameters,
        })
    }
}

/// Whether `drawn` is `nominal` with only what [`EpisodeDraw::draw`] changes changed
/// (so a restored episode robot belongs to its env's robot and has its shape).
fn is_draw_of(nominal: &RobotConfig, drawn: &RobotConfig) -> bool {
    if drawn.cables.len() != nominal.cables.len() {
        return false;
    }
    let mut expected = nominal.clone();
    expected.mass = drawn.mass;
    expected.motor.torque_constant = drawn.motor.torque_constant;
    expected.motor.speed_gain = drawn.motor.speed_gain;
    expected.elastic.cable_stiffness = drawn.elastic.cable_stiffness;
    expected.elastic.cable_damping = drawn.elastic.cable_damping;
    expected.elastic.motor_inertia = drawn.elastic.motor_inertia;
    for (cable, drawn_cable) in expected.cables.iter_mut().zip(&drawn.cables) {
        if drawn_cable.anchor.len() == cable.anchor.len() && drawn_cable.attachment.len() == cable.attachment.len() {
            cable.anchor.clone_from(&drawn_cable.anchor);
            cable.attachment.clone_from(&drawn_cable.attachment);
        }
    }
    expected == *drawn
}

/// Index of `trajectory_component` in the episode parameters.
pub const TRAJECTORY_COMPONENT: usize = 8;
