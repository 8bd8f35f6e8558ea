//! A validated robot: geometry and parameters in the form the model computes with.
//!
//! Planar robots are written in (x, z) coordinates and embedded in 3D as (x, 0, z), so
//! that one code path serves 2- and 3-DOF robots: with every anchor, attachment and
//! force in the y = 0 plane, nothing ever leaves it.

use std::f64::consts::PI;

use nalgebra::Vector3;

use crate::config::{BoxConfig, RobotConfig};
use crate::error::ConfigError;

/// 3-vector of f64, the model's position/velocity/force type.
pub type Vec3 = Vector3<f64>;

/// Axis-aligned box in 3D (for planar robots the y extent is the single value 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    fn from_config(b: &BoxConfig, dof: usize) -> Self {
        Self { min: embed(&b.min, dof), max: embed(&b.max, dof) }
    }

    /// Whether `p` lies inside the box (boundary included).
    #[inline]
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Length of the box's diagonal.
    pub fn diagonal(&self) -> f64 {
        (self.max - self.min).norm()
    }

    /// Largest edge length (the thesis normalises positions by it, eq. 3.12).
    pub fn max_extent(&self) -> f64 {
        (self.max - self.min).max()
    }
}

/// Embed robot coordinates ((x, z) or (x, y, z)) into 3D.
#[inline]
pub fn embed(v: &[f64], dof: usize) -> Vec3 {
    if dof == 2 {
        Vec3::new(v[0], 0.0, v[1])
    } else {
        Vec3::new(v[0], v[1], v[2])
    }
}

/// A point a caller gives in robot coordinates, embedded in 3D: `field` names it in the
/// error when it has not `dof` coordinates or one is not finite.
pub fn checked_point(coords: &[f64], dof: usize, field: &str) -> Result<Vec3, ConfigError> {
    if coords.len() != dof {
        return Err(ConfigError::new(field, format!("must have {dof} coordinates, got {}", coords.len())));
    }
    if let Some(x) = coords.iter().find(|x| !x.is_finite()) {
        return Err(ConfigError::new(field, format!("must be finite, got {x}")));
    }
    Ok(embed(coords, dof))
}

/// The 3D axes a robot moves along: x, z for planar robots, x, y, z for spatial ones.
#[inline]
pub fn axes(dof: usize) -> &'static [usize] {
    if dof == 2 {
        &[0, 2]
    } else {
        &[0, 1, 2]
    }
}

/// Write the robot coordinates of `p` into `out` (length dof).
#[inline]
pub fn project(p: &Vec3, dof: usize, out: &mut [f64]) {
    for (o, &axis) in out.iter_mut().zip(axes(dof)) {
        *o = p[axis];
    }
}

/// Robot coordinates of `p` as a new vector.
pub fn to_coords(p: &Vec3, dof: usize) -> Vec<f64> {
    let mut out = vec![0.0; dof];
    project(p, dof, &mut out);
    out
}

/// A robot ready to simulate: the validated config plus derived quantities.
#[derive(Debug, Clone)]
pub struct Robot {
    pub config: RobotConfig,
    pub dof: usize,
    /// A_k, winch exit points in the fixed frame.
    pub anchors: Vec<Vec3>,
    /// B_k, attachment points relative to the end-effector centre.
    pub attachments: Vec<Vec3>,
    /// A_k - B_k: cable k's vector is `pivots[k] - X` for an end-effector centre X, so
    /// these are the sphere (circle) centres of forward kinematics.
    pub pivots: Vec<Vec3>,
    pub frame: Aabb,
    pub workspace: Aabb,
    pub target_box: Aabb,
    pub start: Vec3,
    /// m g as a force vector (along -z), N.
    pub weight: Vec3,
    /// K_c / r: cable tension per ampere, N/A (thesis 2.7.1).
    pub tension_per_amp: f64,
    /// 1 / (2 pi r): winch speed per cable speed, rps per m/s.
    pub rps_per_mps: f64,
}

impl Robot {
    pub fn new(config: RobotConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self::derive(config))
    }

    /// A robot from a validated config with drawn physical parameters
    /// ([`crate::randomize`]), not validated again: drawn geometry may break rules meant
    /// for written configs (a parallelogram pair's exact offsets).
    pub(crate) fn from_drawn(config: RobotConfig) -> Self {
        Self::derive(config)
    }

    fn derive(config: RobotConfig) -> Self {
        let dof = config.dof;
        let anchors: Vec<Vec3> = config.cables.iter().map(|c| embed(&c.anchor, dof)).collect();
        let attachments: Vec<Vec3> = config.cables.iter().map(|c| embed(&c.attachment, dof)).collect();
        let pivots = anchors.iter().zip(&attachments).map(|(a, b)| a - b).collect();
        let motor = &config.motor;
        Self {
            dof,
            frame: Aabb::from_config(&config.frame, dof),
            workspace: Aabb::from_config(&config.workspace, dof),
            target_box: Aabb::from_config(&config.target_box, dof),
            start: embed(&config.start, dof),
            weight: Vec3::new(0.0, 0.0, -config.mass * config.gravity),
            tension_per_amp: motor.torque_constant / motor.drum_radius,
            rps_per_mps: 1.0 / (2.0 * PI * motor.drum_radius),
            anchors,
            attachments,
            pivots,
            config,
        }
    }

    /// Number of cables (= agents).
    #[inline]
    pub fn n_cables(&self) -> usize {
        self.anchors.len()
    }

    pub fn mass(&self) -> f64 {
        self.config.mass
    }

    /// Tension limits implied by the current limits, N.
    pub fn tension_limits(&self) -> [f64; 2] {
        let [lo, hi] = self.config.motor.current_limits;
        [lo * self.tension_per_amp, hi * self.tension_per_amp]
    }
}
