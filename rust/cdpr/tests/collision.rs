//! Collision checks (model.md §8, collision.rs): known geometric answers, the exclusion
//! rule, end-effector body and frame, obstacles, and how they end episodes.

mod common;

use std::sync::Arc;

use cdpr::collision::{segment_distance, CollisionModel};
use cdpr::workspace::{analyze, FeasibilityMethod, Grid};
use cdpr::{Env, EnvOptions, RewardMode, TrajectoryKind, Vec3};
use common::{random_point, rng, robot, robot_with};
use parry3d_f64::math::Vector as G;

fn g(x: f64, y: f64, z: f64) -> G {
    G::new(x, y, z)
}

#[test]
fn crossing_segments_touch_and_parallel_ones_report_their_exact_distance() {
    // Two diagonals of a unit square cross at its centre.
    assert_eq!(segment_distance(g(0., 0., 0.), g(1., 1., 0.), g(0., 1., 0.), g(1., 0., 0.)), 0.0);
    // Lift one by 3 mm: they pass each other at exactly 3 mm.
    let d = segment_distance(g(0., 0., 0.), g(1., 1., 0.), g(0., 1., 0.003), g(1., 0., 0.003));
    assert!((d - 0.003).abs() < 1e-15, "{d}");
    // Parallel segments offset by (0, 0.05, 0.02), overlapping along x.
    let d = segment_distance(g(0., 0., 0.), g(1., 0., 0.), g(0.3, 0.05, 0.02), g(2., 0.05, 0.02));
    assert!((d - (0.05f64.powi(2) + 0.02f64.powi(2)).sqrt()).abs() < 1e-15, "{d}");
    // Collinear and apart: the gap between the ends.
    let d = segment_distance(g(0., 0., 0.), g(1., 0., 0.), g(1.25, 0., 0.), g(2., 0., 0.));
    assert!((d - 0.25).abs() < 1e-15, "{d}");
    // Random skew segments: never above a dense sampling of point pairs, and close to it.
    let mut r = rng(5);
    let unit = cdpr::robot::Aabb { min: Vec3::repeat(-1.0), max: Vec3::repeat(1.0) };
    for _ in 0..200 {
        let mut p = || cdpr::collision::glam(&random_point(&mut r, &unit));
        let (a, b, c, e) = (p(), p(), p(), p());
        let exact = segment_distance(a, b, c, e);
        let mut sampled = f64::INFINITY;
        for i in 0..=200 {
            for j in 0..=200 {
                let (s, t) = (i as f64 / 200.0, j as f64 / 200.0);
                sampled = sampled.min((a + (b - a) * s - (c + (e - c) * t)).length());
            }
        }
        assert!(exact <= sampled + 1e-12 && sampled - exact < 0.02, "exact {exact} sampled {sampled}");
    }
}

/// Replace the attachment `from` (exactly as written in the YAML) of the shipped robot.
fn edited(name: &str, from: &str, to: &str) -> cdpr::Robot {
    let text = cdpr::shipped::yaml(name).unwrap();
    assert_eq!(text.matches(from).count(), 1, "{from}");
    cdpr::Robot::new(cdpr::RobotConfig::from_yaml_str(&text.replacen(from, to, 1), None).unwrap()).unwrap()
}

#[test]
fn crossing_cables_on_parallel_lines_always_cut_each_other() {
    // Why cdpr8_crossed attaches the x+ cables inboard: with both crossing cables at the
    // vertices of one cube edge, anchors and attachments lie on two parallel lines, so the
    // cables are coplanar and cross at every pose.
    let text = cdpr::shipped::yaml("cdpr8_crossed")
        .unwrap()
        .replace("[-0.1, -0.05, 0.1]", "[-0.1, -0.1, 0.1]")
        .replace("[-0.1, 0.05, 0.1]", "[-0.1, 0.1, 0.1]");
    let vertex = cdpr::Robot::new(cdpr::RobotConfig::from_yaml_str(&text, None).unwrap()).unwrap();
    let shipped = robot("cdpr8_crossed");
    let (mut at_vertex, mut inboard) = (CollisionModel::new(&vertex).unwrap(), CollisionModel::new(&shipped).unwrap());
    let mut r = rng(1);
    let mut shipped_free = 0;
    for _ in 0..300 {
        let x = random_point(&mut r, &shipped.workspace);
        let report = at_vertex.check(&x);
        assert!(report.interference && report.min_cable_distance < 1e-9, "{x:?}: {report:?}");
        assert_eq!(report.closest_pair, Some([0, 1]));
        shipped_free += usize::from(!inboard.check(&x).interference);
    }
    assert!(shipped_free > 200, "the shipped geometry interferes only in places ({shipped_free}/300 free)");
}

#[test]
fn crossed_robot_shows_interference_regions_that_cdpr8_does_not() {
    let map = |name: &str| {
        let r = robot(name);
        let grid = Grid::new(&r, 0.1, None).unwrap();
        analyze(&r, grid, FeasibilityMethod::HyperplaneShifting, &mut |_, _| true).unwrap().unwrap()
    };
    let (straight, crossed) = (map("cdpr8"), map("cdpr8_crossed"));
    let share = |m: &cdpr::workspace::WorkspaceMap| {
        m.interference_free.iter().filter(|f| !**f).count() as f64 / m.interference_free.len() as f64
    };
    println!("INTERFERENCE share cdpr8 {:.4}  cdpr8_crossed {:.4}", share(&straight), share(&crossed));
    assert_eq!(share(&straight), 0.0);
    // A region, not everywhere: between 1 % and 50 % of the workspace, and the start is free.
    assert!((0.01..0.5).contains(&share(&crossed)), "{}", share(&crossed));
    let r = robot("cdpr8_crossed");
    assert!(!CollisionModel::new(&r).unwrap().check(&r.start).interference);
    // On cdpr8 the closest cables are a top and a bottom cable of one corner: 0.2 m apart at
    // the end effector (the cube's edge), the closest they get.
    let min = straight.min_cable_distance.iter().copied().fold(f64::INFINITY, f64::min);
    assert!((min - 0.2).abs() < 1e-9, "{min}");
}

#[test]
fn exclusion_rule_parallelogram_pairs_and_shared_points() {
    // cdpr12: parallelogram pairs are not tested; cables sharing an attachment (0 and 7
    // end at the same cube vertex) are tested by the running-together rule instead.
    let r12 = robot("cdpr12");
    let model = CollisionModel::new(&r12).unwrap();
    for pair in [[0, 1], [2, 3], [4, 5], [6, 7], [0, 7], [1, 2], [3, 4], [5, 6]] {
        assert!(!model.capsule_pairs().contains(&pair), "{pair:?} must be excluded");
    }
    assert_eq!(model.capsule_pairs().len(), 66 - 8);
    // Not declared as a pair, the two parallel cables are tested, and their distance is
    // that of two parallel lines offset by the pulley spacing o = (0.2, 0, 0):
    // |o - (o.u) u| with u the cables' direction.
    let undeclared = robot_with("cdpr12", Some("parallelogram_pairs: []"));
    let model = CollisionModel::new(&undeclared).unwrap();
    assert!(model.capsule_pairs().contains(&[0, 1]));
    let glam = cdpr::collision::glam;
    for shift in [Vec3::new(0.7, -0.3, 0.2), Vec3::new(-1.5, 0.6, -0.4), Vec3::zeros()] {
        let x = undeclared.start + shift;
        let (a0, a1) = (undeclared.anchors[0], undeclared.anchors[1]);
        let (b0, b1) = (x + undeclared.attachments[0], x + undeclared.attachments[1]);
        let d = segment_distance(glam(&a0), glam(&b0), glam(&a1), glam(&b1));
        let (offset, u) = (a1 - a0, (a0 - b0).normalize());
        let expected = (offset - u * offset.dot(&u)).norm();
        assert!((d - expected).abs() < 1e-12 && expected > 0.05, "{d} vs {expected}");
    }

    // cdpr4 is a point mass: every pair shares the end-effector point, so there is no
    // capsule pair, the distance is infinite and nothing interferes anywhere...
    let r4 = robot("cdpr4");
    let mut model = CollisionModel::new(&r4).unwrap();
    assert!(model.capsule_pairs().is_empty());
    let mut rr = rng(2);
    for _ in 0..500 {
        let report = model.check(&random_point(&mut rr, &r4.workspace));
        assert!(!report.interference && report.min_cable_distance == f64::INFINITY);
    }
    // ...unless two of its cables run together: anchors 1 mm apart (0.02 degrees at 3 m).
    let close = robot_with(
        "cdpr4",
        Some(
            "cables: [{anchor: [0.0, 2.623], attachment: [0, 0]}, {anchor: [0.001, 2.623], attachment: [0, 0]}, \
             {anchor: [6.8289, 0.0], attachment: [0, 0]}, {anchor: [0.0, 0.0], attachment: [0, 0]}]",
        ),
    );
    let report = CollisionModel::new(&close).unwrap().check(&close.start);
    assert!(report.interference);
    assert_eq!(report.closest_pair, Some([0, 1]));
}

#[test]
fn a_cable_wrapping_over_the_body_and_a_body_leaving_the_frame_are_ee_collisions() {
    let r8 = robot("cdpr8");
    let mut model = CollisionModel::new(&r8).unwrap();
    let mut rr = rng(3);
    for _ in 0..500 {
        assert!(!model.check(&random_point(&mut rr, &r8.workspace)).ee_collision);
    }
    // Top cable from the x-, y- corner attached to the far bottom vertex: it goes through the cube.
    let wrapped = edited("cdpr8", "attachment: [-0.1, -0.1, 0.1]}", "attachment: [0.1, 0.1, -0.1]}");
    let mut model = CollisionModel::new(&wrapped).unwrap();
    assert!(model.check(&wrapped.start).ee_collision);
    // Its own attachment is a vertex the cable leaves outward (cdpr8): no collision at
    // the attachment itself, even at the frame's edge where cables graze the body.
    let mut model = CollisionModel::new(&r8).unwrap();
    let corner = r8.workspace.min;
    assert!(!model.check(&corner).ee_collision);
    // The body leaving the frame (centre outside the workspace by 1 cm).
    assert!(model.check(&(corner - Vec3::new(0.01, 0.0, 0.0))).ee_collision);
    assert!(!model.check(&(corner + Vec3::new(0.01, 0.01, 0.01))).ee_collision);
}

#[test]
fn obstacles_touch_cables_and_the_end_effector() {
    // cdpr4 with a box that cable 0 (to the top-left corner) crosses from the start pose,
    // a sphere and a triangular prism.
    let r = robot_with(
        "cdpr4",
        Some(
            "obstacles: [{shape: box, min: [1.0, 2.1], max: [1.2, 2.3]}, {shape: sphere, centre: [5.0, 1.0], radius: 0.2}, \
             {shape: convex, points: [[5.8, 2.0], [6.2, 2.0], [6.0, 2.3]]}]",
        ),
    );
    let mut model = CollisionModel::new(&r).unwrap();
    // From the start (3.41, 1.31) cable 0 passes x = 1.1 at z = 2.20: through the box.
    assert!(model.check(&r.start).obstacle_collision);
    // The end effector inside the sphere.
    assert!(model.check(&Vec3::new(5.0, 0.0, 0.95)).obstacle_collision);
    // Cable 1, to (6.83, 2.623), through the prism's centroid (6.0, 2.1).
    assert!(model.check(&Vec3::new(5.17, 0.0, 1.577)).obstacle_collision);
    // A pose clear of all three (cable 0 passes 0.37 m under the box).
    assert!(!model.check(&Vec3::new(2.0, 0.0, 1.0)).obstacle_collision);

    // The cable radius counts. Cable 0 from (3.4, 1.3) passes the bottom-left corner of a
    // box 1.5 mm away: a 2 mm cable touches it, a 1 mm cable does not.
    let (x, anchor) = (Vec3::new(3.4, 0.0, 1.3), r.anchors[0]);
    let direction = (anchor - x).normalize();
    let normal = Vec3::new(direction.z, 0.0, -direction.x); // perpendicular, pointing up-right
    let corner = x + direction * ((1.5 - 3.4) / direction.x) + normal * 0.0015;
    let obstacle = format!(
        "obstacles: [{{shape: box, min: [{}, {}], max: [{}, {}]}}]",
        corner.x,
        corner.z,
        corner.x + 0.2,
        corner.z + 0.2
    );
    for (radius, touches) in [(0.002, true), (0.001, false)] {
        let near = robot_with("cdpr4", Some(&format!("{obstacle}\ncable_radius: {radius}")));
        let report = CollisionModel::new(&near).unwrap().check(&x);
        assert_eq!(report.obstacle_collision, touches, "cable radius {radius}: {report:?}");
    }
}

#[test]
fn collisions_end_episodes_as_configured() {
    let options = || EnvOptions {
        reward_mode: RewardMode::Collaborative,
        trajectory: TrajectoryKind::Random,
        max_cycles: 400,
        seed: 0,
    };
    // A sphere 0.3 m below the start: holding still is fine, falling into it is a collision.
    let yaml = "obstacles: [{shape: sphere, centre: [3.41445, 0.7], radius: 0.3}]";
    // Pay out every cable and let the end effector fall: (first step with a collision,
    // last step, terminated).
    let fall = |extra: &str| {
        let r = common::arc_robot("cdpr4", Some(&format!("{yaml}\n{extra}")));
        let mut env = Env::new(Arc::clone(&r), options(), None).unwrap();
        env.reset(Some(0)).unwrap();
        let mut first_hit = None;
        for step in 1..=200 {
            let out = env.step(&[-0.3; 4]).unwrap();
            if out.obstacle_collision && first_hit.is_none() {
                first_hit = Some(step);
            }
            if out.terminated || out.truncated {
                return (first_hit, step, out.terminated);
            }
        }
        (first_hit, 200, false)
    };
    let (hit, end, terminated) = fall("");
    assert!(terminated && hit == Some(end), "default: the collision ends the episode ({hit:?}, {end})");
    let (hit, end, terminated) = fall("terminate_on: [workspace]");
    let hit = hit.expect("the fall reaches the sphere");
    assert!(end > hit, "only reported: the episode goes on after step {hit} (ended at {end}, {terminated})");
    // An obstacle on the start pose is refused at construction, naming the cause.
    let r = common::arc_robot("cdpr4", Some("obstacles: [{shape: sphere, centre: [3.41445, 1.3115], radius: 0.1}]"));
    let err = Env::new(r, options(), None).unwrap_err().to_string();
    assert!(err.contains("`start`") && err.contains("obstacle_collision"), "{err}");
}
