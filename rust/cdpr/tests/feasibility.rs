//! Wrench feasibility (model.md §8, feasibility.rs): the closed form (hyperplane
//! shifting) against the LP on thousands of poses, known answers, what the capacity margin
//! means, and the workspace maps built on them.

mod common;

use cdpr::checks::check_pose;
use cdpr::collision::CollisionModel;
use cdpr::feasibility::{feasible_by_lp, ForceBox, WrenchModel};
use cdpr::robot::checked_point;
use cdpr::workspace::{analyze, plane_axis, wrench_feasible, FeasibilityMethod, Grid};
use cdpr::Vec3;
use common::{random_point, rng, robot, robot_with, ROBOTS};

/// Poses where the two methods may disagree: the margin is within this of zero, N.
const BOUNDARY: f64 = 1e-6;

/// LP and hyperplane shifting agree on random poses, with and without a required
/// wrench box; the only tolerated disagreements are poses within `BOUNDARY` of the
/// feasibility boundary.
#[test]
fn lp_and_hyperplane_shifting_agree() {
    let boxes = [
        ("hold only", None),
        ("+-2 N box", Some(([-2.0, -2.0, -2.0], [2.0, 2.0, 2.0]))),
        ("10 N up, 3 N sideways", Some(([-3.0, -3.0, 10.0], [3.0, 3.0, 10.0]))),
    ];
    let mut failures = Vec::new();
    for name in ROBOTS {
        let robot = robot(name);
        for (label, corners) in &boxes {
            let required = match corners {
                None => ForceBox::ZERO,
                Some((lo, hi)) => {
                    let pick = |v: &[f64; 3]| if robot.dof == 2 { vec![v[0], v[2]] } else { v.to_vec() };
                    ForceBox::from_corners(&pick(lo), &pick(hi), robot.dof)
                }
            };
            let mut model = WrenchModel::with_required(&robot, required);
            let mut r = rng(11);
            let (mut feasible, mut near, mut disagree, mut undecided) = (0, 0, 0, 0);
            let poses = 2000;
            for _ in 0..poses {
                // The whole workspace, where feasible and infeasible poses both occur.
                let x = random_point(&mut r, &robot.workspace);
                let closed = model.check(&x);
                let Ok(lp) = feasible_by_lp(&robot, &x, &required) else {
                    undecided += 1;
                    continue;
                };
                feasible += usize::from(lp);
                near += usize::from(closed.capacity_margin.abs() < 0.01);
                if lp != closed.feasible {
                    disagree += 1;
                    if closed.capacity_margin.abs() > BOUNDARY {
                        failures.push(format!("{name} {label} {x:?}: LP {lp}, margin {}", closed.capacity_margin));
                    }
                }
            }
            println!(
                "LP-VS-HYPERPLANE {name:<13} {label:<22} poses {poses}  feasible {feasible}  within 0.01 N of the boundary {near}  \
                 disagreements {disagree}  LP undecided {undecided}"
            );
            assert!(feasible > 0 && feasible < poses, "{name} {label}: both kinds of pose must occur");
            assert!(undecided == 0, "{name} {label}: the LP decided neither way {undecided} times");
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Near the boundary, where disagreement would show: along 200 random rays from the
/// workspace centre, find where the closed form's margin crosses zero (bisection to
/// 1e-9 m), then ask the LP 0.1 mm inside and 0.1 mm outside. Both methods must place
/// the boundary within that 0.1 mm everywhere.
#[test]
fn lp_and_hyperplane_shifting_agree_at_the_boundary() {
    for name in ROBOTS {
        let robot = robot(name);
        let mut model = WrenchModel::new(&robot);
        let centre = robot.workspace.centre();
        let mut r = rng(12);
        let (mut rays, mut smallest) = (0, f64::INFINITY);
        while rays < 200 {
            let u = (random_point(&mut r, &robot.workspace) - centre).normalize();
            // The farthest point of the ray inside the workspace.
            let reach = (0..3)
                .filter(|&a| u[a].abs() > 1e-12)
                .map(|a| {
                    if u[a] > 0.0 {
                        (robot.workspace.max[a] - centre[a]) / u[a]
                    } else {
                        (robot.workspace.min[a] - centre[a]) / u[a]
                    }
                })
                .fold(f64::INFINITY, f64::min);
            if model.check(&(centre + u * reach)).feasible {
                continue; // this ray never leaves the feasible set
            }
            rays += 1;
            let s = bisect(|s| model.check(&(centre + u * s)).feasible, 0.0, reach);
            let (inside, outside) = (centre + u * (s - 1e-4), centre + u * (s + 1e-4));
            smallest = smallest
                .min(model.check(&inside).capacity_margin.abs())
                .min(model.check(&outside).capacity_margin.abs());
            assert!(feasible_by_lp(&robot, &inside, &ForceBox::ZERO).unwrap(), "{name}: 0.1 mm inside at {inside:?}");
            assert!(
                !feasible_by_lp(&robot, &outside, &ForceBox::ZERO).unwrap(),
                "{name}: 0.1 mm outside at {outside:?}"
            );
        }
        println!("LP-VS-HYPERPLANE {name:<13} boundary: {rays} rays agree 0.1 mm either side (margins there down to {smallest:.1e} N)");
    }
}

/// The capacity margin is the radius of the largest ball of extra force the cables can
/// add: every extra force of 0.999 x margin (any direction) is feasible by LP, and in
/// the weakest direction found by search 1.05 x margin is not.
#[test]
fn capacity_margin_is_the_force_the_cables_can_still_add() {
    for name in ROBOTS {
        let robot = robot(name);
        let mut model = WrenchModel::new(&robot);
        let mut r = rng(21);
        for _ in 0..5 {
            let x = loop {
                let x = random_point(&mut r, &robot.target_box);
                if model.check(&x).capacity_margin > 1.0 {
                    break x;
                }
            };
            let margin = model.check(&x).capacity_margin;
            // Directions: a fine circle for planar robots, a Fibonacci sphere for spatial ones.
            let count = if robot.dof == 2 { 720 } else { 3000 };
            let directions: Vec<Vec3> = (0..count)
                .map(|i| {
                    let f = (i as f64 + 0.5) / count as f64;
                    if robot.dof == 2 {
                        let a = 2.0 * std::f64::consts::PI * f;
                        Vec3::new(a.cos(), 0.0, a.sin())
                    } else {
                        let z = 1.0 - 2.0 * f;
                        let a = std::f64::consts::PI * (3.0 - 5f64.sqrt()) * i as f64;
                        let s = (1.0 - z * z).sqrt();
                        Vec3::new(s * a.cos(), s * a.sin(), z)
                    }
                })
                .collect();
            let feasible_with = |force: Vec3| {
                feasible_by_lp(&robot, &x, &ForceBox { centre: force, half: Vec3::zeros() }).expect("LP decides")
            };
            // The weakest sampled direction: the smallest closed-form margin once the
            // required force 0.999 margin u is added (cheap), then checked by LP.
            let mut weakest = (f64::INFINITY, Vec3::zeros());
            for u in &directions {
                let mut shifted =
                    WrenchModel::with_required(&robot, ForceBox { centre: u * (0.999 * margin), half: Vec3::zeros() });
                let m = shifted.check(&x).capacity_margin;
                assert!(m >= -1e-9, "{name}: adding 0.999 x margin along {u:?} left margin {m}");
                if m < weakest.0 {
                    weakest = (m, *u);
                }
            }
            let u = weakest.1;
            assert!(
                feasible_with(u * (0.999 * margin)),
                "{name} at {x:?}: 0.999 x margin {margin} along {u:?} is feasible"
            );
            assert!(!feasible_with(u * (1.05 * margin)), "{name} at {x:?}: 1.05 x margin {margin} along {u:?} is not");
        }
    }
}

/// cdpr4 (thesis table 3.2 frame): the middle of the frame is feasible with a clear
/// margin; 1 cm under the top edge the top cables are nearly horizontal and would need
/// near-infinite tension, so it is not.
#[test]
fn known_poses_of_cdpr4() {
    let robot = robot("cdpr4");
    let mut model = WrenchModel::new(&robot);
    let none = ForceBox::ZERO;
    let centre = robot.workspace.centre();
    let middle = model.check(&centre);
    println!("CDPR4 margin at the frame's middle {:.3} N", middle.capacity_margin);
    assert!(middle.feasible && middle.capacity_margin > 5.0);
    assert!(feasible_by_lp(&robot, &centre, &none).unwrap());
    let top = Vec3::new(centre.x, 0.0, robot.frame.max.z - 0.01);
    let under_top = model.check(&top);
    println!("CDPR4 margin 1 cm under the top edge {:.3} N", under_top.capacity_margin);
    assert!(!under_top.feasible && !feasible_by_lp(&robot, &top, &none).unwrap());
    // Why: each top cable rises 1 cm over 3.4 m, so holding 9.81 N takes at least
    // m g / (2 sin(slope)) = 1675 N per top cable; the limit is 41.5 N.
    let needed = robot.weight.norm() / (2.0 * 0.01f64.atan2(centre.x).sin());
    assert!(needed > 40.0 * robot.tension_limits()[1], "{needed} N");
    // Feasible set boundary along the vertical mid-line lies between 2.0 and 2.3 m (docs: about 2.1 m).
    let boundary = bisect(|z| model.check(&Vec3::new(centre.x, 0.0, z)).feasible, centre.z, robot.frame.max.z);
    println!("CDPR4 feasible up to z = {boundary:.4} m on the vertical mid-line");
    assert!((2.0..2.3).contains(&boundary), "{boundary}");
}

/// The last z in [lo, hi] where `feasible` holds (feasible at lo, not at hi).
fn bisect(mut feasible: impl FnMut(f64) -> bool, mut lo: f64, mut hi: f64) -> f64 {
    assert!(feasible(lo) && !feasible(hi));
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if feasible(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// cdpr4 is symmetric about the frame's vertical mid-line, and so is its map: the
/// feasible set, and the margin to 1e-9 N.
#[test]
fn cdpr4_feasible_set_is_symmetric_about_the_vertical_mid_line() {
    let robot = robot("cdpr4");
    let grid = Grid::new(&robot, 0.02, None).unwrap();
    let shape = grid.shape();
    let xs = grid.coordinates[0].clone();
    let mid = 0.5 * (robot.frame.min.x + robot.frame.max.x);
    for (a, b) in xs.iter().zip(xs.iter().rev()) {
        assert!((a + b - 2.0 * mid).abs() < 1e-12, "the grid is centred: {a} + {b}");
    }
    let map = analyze(&robot, grid, FeasibilityMethod::HyperplaneShifting, &mut |_, _| true).unwrap().unwrap();
    let (nx, nz) = (shape[0], shape[1]);
    let at = |i: usize, j: usize| i * nz + j;
    let mut feasible = 0;
    for i in 0..nx {
        for j in 0..nz {
            let (p, q) = (at(i, j), at(nx - 1 - i, j));
            assert_eq!(map.wrench_feasible[p], map.wrench_feasible[q], "x index {i}, z index {j}");
            assert!((map.capacity_margin[p] - map.capacity_margin[q]).abs() < 1e-9);
            assert!((map.stiffness[p] - map.stiffness[q]).abs() < 1e-6);
            feasible += usize::from(map.wrench_feasible[p]);
        }
    }
    let share = feasible as f64 / (nx * nz) as f64;
    println!("CDPR4 wrench-feasible share of the workspace {share:.4} ({nx} x {nz} grid)");
    assert!((0.5..0.95).contains(&share));
    // The LP map agrees point for point away from the boundary.
    let grid = Grid::new(&robot, 0.05, None).unwrap();
    let lp = analyze(&robot, grid.clone(), FeasibilityMethod::Lp, &mut |_, _| true).unwrap().unwrap();
    let closed = analyze(&robot, grid, FeasibilityMethod::HyperplaneShifting, &mut |_, _| true).unwrap().unwrap();
    for ((a, b), m) in lp.wrench_feasible.iter().zip(&closed.wrench_feasible).zip(&closed.capacity_margin) {
        assert!(a == b || m.abs() < BOUNDARY);
    }
}

/// Maps refuse bad grids with the field named, and a false progress callback cancels.
#[test]
fn grids_validate_their_input() {
    let r8 = robot("cdpr8");
    for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(Grid::new(&r8, bad, None).unwrap_err().field, "resolution");
    }
    assert_eq!(Grid::new(&r8, 1e-4, None).unwrap_err().field, "resolution", "too many points");
    assert_eq!(Grid::new(&r8, 0.1, Some((1, 5.0))).unwrap_err().field, "plane", "outside the workspace");
    assert_eq!(Grid::new(&robot("cdpr4"), 0.1, Some((1, 0.0))).unwrap_err().field, "plane", "planar robot");
    let plane = Grid::new(&r8, 0.1, Some((1, 1.5))).unwrap();
    assert_eq!(plane.axes, vec![0, 2]);
    assert!((0..plane.len()).all(|i| plane.point(i).y == 1.5 && r8.workspace.contains(&plane.point(i))));
    let mut calls = 0;
    let cancelled = analyze(&r8, plane, FeasibilityMethod::HyperplaneShifting, &mut |_, _| {
        calls += 1;
        false
    })
    .unwrap();
    assert!(cancelled.is_none() && calls == 1);
}

/// A path's force feasibility: a still target is feasible where its pose can be held, and the
/// fast spiral asks for more force than the current limits give at more of its points
/// as the mass grows (the mass row of thesis table 5.1 on cdpr4).
#[test]
fn path_feasibility_follows_the_force_the_path_needs() {
    use cdpr::feasibility::path_feasibility;
    use cdpr::trajectory::{Trajectory, TrajectoryKind};
    let still = common::robot("cdpr4");
    let centre = still.workspace.centre();
    assert!(path_feasibility(&still, &[centre; 5], still.config.dt).iter().all(|f| *f));
    let infeasible = |mass: f64| {
        let robot =
            common::robot_with("cdpr4", Some(&format!("mass: {mass}\ntrajectories: {{spiral: {{j_max: 12}}}}")));
        let path = Trajectory::new(&robot, TrajectoryKind::Spiral, None).unwrap().path().unwrap().to_vec();
        path_feasibility(&robot, &path, robot.config.dt).iter().filter(|f| !**f).count()
    };
    let (light, nominal, heavy) = (infeasible(0.5), infeasible(1.0), infeasible(2.0));
    // The spiral's radius steps at every turn (eq. 3.16): those few points need a jump in
    // speed, so no mass can follow them.
    assert!(light <= nominal && nominal < heavy, "{light} {nominal} {heavy}");
    assert!(heavy > 300, "2 kg: {heavy} of 961 points infeasible");
}

/// A caller's force box, point and plane axis are checked and name the argument at fault;
/// `None` is the robot's configured box.
#[test]
fn caller_arguments_are_checked() {
    let robot = robot("cdpr8");
    assert_eq!(ForceBox::given_or_configured(&robot, None).unwrap(), ForceBox::of_robot(&robot));
    let (lo, hi) = ([-1.0, 0.0, -2.0], [1.0, 0.5, 2.0]);
    assert_eq!(
        ForceBox::given_or_configured(&robot, Some((&lo, &hi))).unwrap(),
        ForceBox::from_corners(&lo, &hi, robot.dof)
    );
    let field = |min: &[f64], max: &[f64]| ForceBox::given_or_configured(&robot, Some((min, max))).unwrap_err().field;
    assert_eq!(field(&[0.0, 0.0], &hi), "wrench.min");
    assert_eq!(field(&lo, &[1.0, f64::NAN, 2.0]), "wrench.max");
    assert_eq!(field(&hi, &lo), "wrench");

    assert_eq!(checked_point(&[1.0, 2.0], 2, "position").unwrap(), Vec3::new(1.0, 0.0, 2.0));
    let short = checked_point(&[1.0, 2.0], 3, "position").unwrap_err();
    assert_eq!(short.to_string(), "`position`: must have 3 coordinates, got 2");
    assert_eq!(checked_point(&[1.0, f64::INFINITY], 2, "target").unwrap_err().field, "target");

    assert_eq!(plane_axis("y").unwrap(), 1);
    assert_eq!(plane_axis("w").unwrap_err().to_string(), "`plane`: axis must be one of x, y, z, got \"w\"");
}

/// A single-pose check is every check, switched on or not, and feasibility at one pose
/// is the method's answer.
#[test]
fn single_pose_checks_run_every_check() {
    let robot =
        robot_with("cdpr8_crossed", Some("{checks: {collisions: false, wrench_feasibility: false, terminate_on: []}}"));
    let x = robot.start;
    let report = check_pose(&robot, &x).unwrap();
    assert_eq!(report.collision, CollisionModel::new(&robot).unwrap().check(&x));
    assert_eq!(report.wrench, WrenchModel::new(&robot).check(&x));
    let required = ForceBox::of_robot(&robot);
    for method in [FeasibilityMethod::Lp, FeasibilityMethod::HyperplaneShifting] {
        assert!(wrench_feasible(&robot, &x, required, method).unwrap(), "{method:?} at the start");
    }
    let mut top = robot.start;
    top.z = robot.frame.max.z + 1.0;
    assert_eq!(
        wrench_feasible(&robot, &top, required, FeasibilityMethod::HyperplaneShifting).unwrap(),
        feasible_by_lp(&robot, &top, &required).unwrap()
    );
}
