//! Collision and interference checks of one pose (model.md §8), computed with parry3d.
//!
//! Cable k is the segment from its anchor A_k to its attachment X + B_k, a capsule of the
//! configured cable radius r. At a pose X the checks are:
//!
//! - **cable-cable interference**: two cables interfere when their centre lines come
//!   closer than 2 r. Which pairs are tested is decided once per robot, by rule:
//!   - the two cables of a parallelogram pair are never tested: they are parallel at the
//!     pulley spacing by construction;
//!   - two cables that share an anchor or an attachment point (every pair of a
//!     point-mass robot shares the end-effector point) meet there by construction, so
//!     distance zero at the shared point is not a collision. They interfere only when
//!     they *run together*: when the angle between them at the shared point is below
//!     [`SHARED_POINT_ANGLE_DEG`], i.e. when one cable lies along the other beyond the
//!     shared point (two 2 mm cables at 1 degree touch over 23 cm);
//!   - every other pair is tested as two capsules.
//!
//!   `min_cable_distance` is the smallest centre-line distance over the tested capsule
//!   pairs (infinite when there are none, as for a point-mass robot);
//! - **cable vs end-effector body**: followed from its anchor, a cable must reach its own
//!   attachment before it touches the body: a cable whose first contact with the body is
//!   more than one cable radius before its attachment wraps over the body;
//! - **end effector in the frame**: the body (or the point) must stay inside the frame;
//!   leaving it counts as an end-effector collision;
//! - **obstacles**: no cable capsule and not the end-effector body (or point) may touch a
//!   configured obstacle (boxes, spheres, convex hulls).
//!
//! The model computes with nalgebra; parry3d-f64 uses glam vectors. [`glam`] is the one
//! conversion point. Checking a pose allocates nothing: the per-cable scratch lives in
//! [`CollisionModel`], built once per robot.

use nalgebra::Vector3;
use parry3d_f64::bounding_volume::{Aabb as ParryAabb, BoundingVolume};
use parry3d_f64::math::{Pose, Vector as GVec};
use parry3d_f64::query::details::closest_points_segment_segment_with_locations_nD;
use parry3d_f64::query::{intersection_test, PointQuery, Ray, RayCast};
use parry3d_f64::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, Segment, Shape};

use crate::config::{convex_vertices, ObstacleConfig, PLANAR_HALF_WIDTH};
use crate::error::ConfigError;
use crate::robot::{axes, embed, Robot, Vec3};

/// Cables sharing an anchor or attachment interfere when the angle between them at the
/// shared point is below this (they run along each other), degrees.
pub const SHARED_POINT_ANGLE_DEG: f64 = 1.0;

/// Two points closer than this are the same point, m.
const SAME_POINT: f64 = 1e-9;

/// The one conversion from the model's vectors (nalgebra) to parry's (glam).
#[inline]
pub fn glam(v: &Vec3) -> GVec {
    GVec::new(v.x, v.y, v.z)
}

fn nalgebra(v: GVec) -> Vec3 {
    Vector3::new(v.x, v.y, v.z)
}

/// One obstacle as a parry shape placed in the fixed frame.
#[derive(Debug, Clone)]
pub struct Obstacle {
    pose: Pose,
    geometry: Geometry,
    aabb: ParryAabb,
    /// Bounding sphere (centre, radius): a cheap test before the exact one.
    bounding_centre: GVec,
    bounding_radius: f64,
}

#[derive(Debug, Clone)]
enum Geometry {
    Cuboid(Cuboid),
    Ball(Ball),
    Convex(ConvexPolyhedron),
}

impl Obstacle {
    fn shape(&self) -> &dyn Shape {
        match &self.geometry {
            Geometry::Cuboid(s) => s,
            Geometry::Ball(s) => s,
            Geometry::Convex(s) => s,
        }
    }

    /// Bounding box in the fixed frame, (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        (nalgebra(self.aabb.mins), nalgebra(self.aabb.maxs))
    }
}

/// The parry shape of obstacle `config` (validated by [`ObstacleConfig::validate`]) of a
/// robot with `dof` coordinates; errors name `field` (e.g. `obstacles[2]`).
pub fn obstacle_shape(config: &ObstacleConfig, dof: usize, field: &str) -> Result<Obstacle, ConfigError> {
    let (pose, geometry) = match config {
        ObstacleConfig::Box { min, max } => {
            let (lo, hi) = (embed(min, dof), embed(max, dof));
            let mut half = (hi - lo) / 2.0;
            if dof == 2 {
                half.y = PLANAR_HALF_WIDTH;
            }
            (Pose::from_translation(glam(&((lo + hi) / 2.0))), Geometry::Cuboid(Cuboid::new(glam(&half))))
        }
        ObstacleConfig::Sphere { centre, radius } => {
            (Pose::from_translation(glam(&embed(centre, dof))), Geometry::Ball(Ball::new(*radius)))
        }
        ObstacleConfig::Convex { points } => {
            let vertices: Vec<GVec> = convex_vertices(points, dof).iter().map(glam).collect();
            // Validation rejected flat point sets; parry may still find a hull numerically degenerate.
            let hull = ConvexPolyhedron::from_convex_hull(&vertices).ok_or_else(|| {
                ConfigError::new(format!("{field}.points"), "parry could not build the convex hull of these points")
            })?;
            (Pose::IDENTITY, Geometry::Convex(hull))
        }
    };
    let mut obstacle =
        Obstacle { pose, geometry, aabb: ParryAabb::new_invalid(), bounding_centre: GVec::ZERO, bounding_radius: 0.0 };
    obstacle.aabb = obstacle.shape().compute_aabb(&obstacle.pose);
    obstacle.bounding_centre = obstacle.aabb.center();
    obstacle.bounding_radius = obstacle.aabb.half_extents().length();
    Ok(obstacle)
}

/// The result of checking one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionReport {
    /// Two cables that may interfere are closer than 2 cable radii, or two cables that
    /// share a point run together.
    pub interference: bool,
    /// Smallest centre-line distance between two tested cables, m (infinite if none is
    /// tested).
    pub min_cable_distance: f64,
    /// The pair of cables that interferes, or else the closest tested pair.
    pub closest_pair: Option<[usize; 2]>,
    /// A cable crosses the end-effector body, or the body left the frame.
    pub ee_collision: bool,
    /// A cable or the end effector touches an obstacle.
    pub obstacle_collision: bool,
}

impl CollisionReport {
    /// Nothing was checked: every flag false, distances not a number.
    pub const UNCHECKED: Self = Self {
        interference: false,
        min_cable_distance: f64::NAN,
        closest_pair: None,
        ee_collision: false,
        obstacle_collision: false,
    };

    /// Any collision (interference, end effector or obstacle).
    pub fn any(&self) -> bool {
        self.interference || self.ee_collision || self.obstacle_collision
    }
}

/// Which end two cables share.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SharedEnd {
    Anchor,
    Attachment,
}

/// The collision geometry of one robot, built once, and the scratch to check poses.
#[derive(Debug, Clone)]
pub struct CollisionModel {
    cable_radius: f64,
    /// Pairs tested as capsules.
    capsule_pairs: Vec<[usize; 2]>,
    /// Pairs that share an end: tested by the running-together rule.
    shared_pairs: Vec<([usize; 2], SharedEnd)>,
    /// Cosine of [`SHARED_POINT_ANGLE_DEG`].
    shared_cos: f64,
    /// The end-effector body centred at the origin; `None` for a point mass.
    body: Option<Cuboid>,
    obstacles: Vec<Obstacle>,
    /// Robot axes (x, z or x, y, z) for the frame check, and the frame.
    axes: &'static [usize],
    frame: (Vec3, Vec3),
    half_extents: Vec3,
    anchors: Vec<GVec>,
    attachments: Vec<GVec>,
    /// Per cable, the outward normals (axis signs) of the body faces its attachment lies
    /// on: a cable heading out through one of them cannot touch the (convex) body again.
    attachment_faces: Vec<GVec>,
    /// Cables taken out of the tests ([`Self::remove_cable`]).
    removed: Vec<bool>,
    /// Per-step scratch: each cable's end-effector end and bounding box.
    ends: Vec<GVec>,
    boxes: Vec<ParryAabb>,
}

impl CollisionModel {
    pub fn new(robot: &Robot) -> Result<Self, ConfigError> {
        let config = &robot.config;
        let n = robot.n_cables();
        let is_pair = |i: usize, j: usize| config.parallelogram_pairs.iter().any(|p| *p == [i, j] || *p == [j, i]);
        let mut capsule_pairs = Vec::new();
        let mut shared_pairs = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                if is_pair(i, j) {
                    continue;
                }
                if (robot.anchors[i] - robot.anchors[j]).norm() < SAME_POINT {
                    shared_pairs.push(([i, j], SharedEnd::Anchor));
                } else if (robot.attachments[i] - robot.attachments[j]).norm() < SAME_POINT {
                    shared_pairs.push(([i, j], SharedEnd::Attachment));
                } else {
                    capsule_pairs.push([i, j]);
                }
            }
        }
        // Pairs whose anchors are close are the likeliest to come close: test them first
        // so that the distance bound prunes more of the others.
        capsule_pairs.sort_by(|a, b| {
            let d = |p: &[usize; 2]| (robot.anchors[p[0]] - robot.anchors[p[1]]).norm();
            d(a).total_cmp(&d(b))
        });
        let mut half_extents = embed(&config.end_effector.half_extents, robot.dof);
        let body = if half_extents.iter().any(|h| *h > 0.0) {
            if robot.dof == 2 {
                half_extents.y = PLANAR_HALF_WIDTH;
            }
            Some(Cuboid::new(glam(&half_extents)))
        } else {
            None
        };
        let obstacles = config
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| obstacle_shape(o, robot.dof, &format!("obstacles[{i}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let attachment_faces = robot
            .attachments
            .iter()
            .map(|b| {
                let face = |a: usize| {
                    if body.is_some() && half_extents[a] > 0.0 && (b[a].abs() - half_extents[a]).abs() < SAME_POINT {
                        b[a].signum()
                    } else {
                        0.0
                    }
                };
                GVec::new(face(0), face(1), face(2))
            })
            .collect();
        Ok(Self {
            attachment_faces,
            cable_radius: config.cable_radius,
            capsule_pairs,
            shared_pairs,
            shared_cos: SHARED_POINT_ANGLE_DEG.to_radians().cos(),
            body,
            obstacles,
            axes: axes(robot.dof),
            frame: (robot.frame.min, robot.frame.max),
            half_extents: embed(&config.end_effector.half_extents, robot.dof),
            anchors: robot.anchors.iter().map(glam).collect(),
            attachments: robot.attachments.iter().map(glam).collect(),
            removed: vec![false; n],
            ends: vec![GVec::ZERO; n],
            boxes: vec![ParryAabb::new_invalid(); n],
        })
    }

    /// Take cable `k` out of every test (a broken cable hangs loose, docs/model.md §10).
    pub fn remove_cable(&mut self, k: usize) {
        self.capsule_pairs.retain(|pair| !pair.contains(&k));
        self.shared_pairs.retain(|(pair, _)| !pair.contains(&k));
        self.removed[k] = true;
    }

    /// The cable pairs tested as capsules (the others are excluded or share a point).
    pub fn capsule_pairs(&self) -> &[[usize; 2]] {
        &self.capsule_pairs
    }

    /// Check the pose with end-effector centre `x`.
    pub fn check(&mut self, x: &Vec3) -> CollisionReport {
        let centre = glam(x);
        for (k, attachment) in self.attachments.iter().enumerate() {
            let end = centre + *attachment;
            self.ends[k] = end;
            self.boxes[k] = ParryAabb::new(self.anchors[k].min(end), self.anchors[k].max(end));
        }
        let mut report = CollisionReport {
            interference: false,
            min_cable_distance: f64::INFINITY,
            closest_pair: None,
            ee_collision: false,
            obstacle_collision: false,
        };
        self.cable_pairs(&mut report);
        report.ee_collision = !self.body_in_frame(x) || self.cable_crosses_body(centre);
        report.obstacle_collision = self.touches_obstacle(centre);
        report
    }

    fn cable_pairs(&self, report: &mut CollisionReport) {
        let limit = 2.0 * self.cable_radius;
        let mut best_squared = f64::INFINITY;
        for &[i, j] in &self.capsule_pairs {
            // Lower bound from the bounding boxes: skip pairs that cannot beat the best.
            if box_gap_squared(&self.boxes[i], &self.boxes[j]) >= best_squared {
                continue;
            }
            let d = segment_distance(self.anchors[i], self.ends[i], self.anchors[j], self.ends[j]);
            if d < report.min_cable_distance {
                report.min_cable_distance = d;
                best_squared = d * d;
                if !report.interference {
                    report.closest_pair = Some([i, j]);
                }
            }
            if d < limit && !report.interference {
                report.interference = true;
                report.closest_pair = Some([i, j]);
            }
        }
        for &([i, j], shared) in &self.shared_pairs {
            let (u, v) = match shared {
                SharedEnd::Attachment => (self.anchors[i] - self.ends[i], self.anchors[j] - self.ends[j]),
                SharedEnd::Anchor => (self.ends[i] - self.anchors[i], self.ends[j] - self.anchors[j]),
            };
            let (lu, lv) = (u.length(), v.length());
            if lu > SAME_POINT && lv > SAME_POINT && u.dot(v) > self.shared_cos * lu * lv {
                if !report.interference {
                    report.closest_pair = Some([i, j]);
                }
                report.interference = true;
            }
        }
    }

    /// The end-effector body (or point) lies inside the frame, boundary included (to
    /// [`SAME_POINT`], so that a body touching the frame is inside).
    fn body_in_frame(&self, x: &Vec3) -> bool {
        let (lo, hi) = &self.frame;
        let h = &self.half_extents;
        self.axes.iter().all(|&a| x[a] - h[a] >= lo[a] - SAME_POINT && x[a] + h[a] <= hi[a] + SAME_POINT)
            && x.iter().all(|v| v.is_finite())
    }

    /// Some cable, followed from its anchor, touches the body more than one cable radius
    /// before its attachment.
    fn cable_crosses_body(&self, centre: GVec) -> bool {
        let Some(body) = &self.body else { return false };
        let cables = self.anchors.iter().zip(&self.ends).zip(&self.attachment_faces).zip(&self.removed);
        cables.filter(|(_, removed)| !**removed).any(|(((&anchor, &end), faces), _)| {
            let along = end - anchor;
            // Leaving its attachment outward through a face, a cable never meets the body again.
            let outward = anchor - end;
            if (0..3).any(|a| faces[a] * outward[a] > 0.0) {
                return false;
            }
            let length = along.length();
            if length <= SAME_POINT {
                return false;
            }
            // Ray in the body's frame, parametrised so that t = 1 is the attachment.
            let ray = Ray::new(anchor - centre, along);
            match body.cast_local_ray(&ray, 1.0, true) {
                Some(t) => t < 1.0 - self.cable_radius.max(SAME_POINT) / length,
                None => false,
            }
        })
    }

    fn touches_obstacle(&self, centre: GVec) -> bool {
        if self.obstacles.is_empty() {
            return false;
        }
        let body_pose = Pose::from_translation(centre);
        let r = self.cable_radius;
        self.obstacles.iter().any(|o| {
            let ee_hits = match &self.body {
                None => o.shape().contains_point(&o.pose, centre),
                Some(body) => {
                    body.compute_aabb(&body_pose).intersects(&o.aabb)
                        && intersection_test(&body_pose, body, &o.pose, o.shape()).is_ok_and(|hit| hit.intersecting)
                }
            };
            ee_hits
                || self.anchors.iter().zip(&self.ends).zip(&self.boxes).zip(&self.removed).any(
                    |(((&anchor, &end), aabb), removed)| {
                        !removed
                            && aabb.loosened(r).intersects(&o.aabb)
                            && Segment::new(anchor, end).distance_to_local_point(o.bounding_centre, true)
                                <= o.bounding_radius + r
                            && intersection_test(&Pose::IDENTITY, &Capsule::new(anchor, end, r), &o.pose, o.shape())
                                .is_ok_and(|hit| hit.intersecting)
                    },
                )
        })
    }
}

/// Distance between the segments p1-q1 and p2-q2 (parry's closest points).
#[inline]
pub fn segment_distance(p1: GVec, q1: GVec, p2: GVec, q2: GVec) -> f64 {
    let (s1, s2) = (Segment::new(p1, q1), Segment::new(p2, q2));
    let (l1, l2) = closest_points_segment_segment_with_locations_nD((&p1, &q1), (&p2, &q2));
    (s1.point_at(&l1) - s2.point_at(&l2)).length()
}

/// Squared distance between two boxes (zero when they overlap): a lower bound of the
/// squared distance between anything inside them.
#[inline]
fn box_gap_squared(a: &ParryAabb, b: &ParryAabb) -> f64 {
    (a.mins - b.maxs).max(b.mins - a.maxs).max(GVec::ZERO).length_squared()
}
