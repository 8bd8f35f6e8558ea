//! Target trajectories (model.md §6): bounds, speeds, accelerations, recorded tracks.

mod common;

use std::f64::consts::PI;

use cdpr::feasibility::{path_feasibility, trajectory_feasibility};
use cdpr::robot::Aabb;
use cdpr::trajectory::{parse_track_csv, resample, synthesize_insect, track_to_csv, InsectParams, Track, Trajectory};
use cdpr::{TrajectoryKind, Vec3};
use common::{rng, robot, robot_with, ROBOTS};

/// Finite-difference speeds |p_{i+1} - p_i| / dt and accelerations
/// |p_{i+1} - 2 p_i + p_{i-1}| / dt^2 (index i of the middle point).
fn speeds(p: &[Vec3], dt: f64) -> Vec<f64> {
    p.windows(2).map(|w| (w[1] - w[0]).norm() / dt).collect()
}

fn accelerations(p: &[Vec3], dt: f64) -> Vec<f64> {
    p.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).norm() / (dt * dt)).collect()
}

fn path_of(robot: &cdpr::Robot, kind: TrajectoryKind) -> Vec<Vec3> {
    Trajectory::new(robot, kind, None).unwrap().path().unwrap().to_vec()
}

/// Spiral (eq. 3.16-3.17, j_max 24, T = 0.8 s, 80 steps per turn): inside the target box;
/// between turn changes the speed is 2 pi r_j / T <= 2 pi 0.5 / 0.8 = 3.93 m/s (plus the
/// slow y sinusoid, 2 pi 0.3 / 6 = 0.31 m/s, on spatial robots), peaking at about 3.9 m/s,
/// and the acceleration is the centripetal (2 pi / T)^2 r <= 30.8 m/s^2 (+0.33 in y).
/// At each turn change the radius steps by 0.5/24 m (the thesis's integer j): a 2.1 cm
/// jump of the target, which the test pins down exactly.
#[test]
fn spiral_stays_in_the_box_with_bounded_speed() {
    for name in ROBOTS {
        let robot = robot(name);
        let s = &robot.config.trajectories.spiral;
        let dt = robot.config.dt;
        let path = path_of(&robot, TrajectoryKind::Spiral);
        let per_turn = (s.period / dt).round() as usize;
        assert_eq!(path.len(), s.j_max as usize * per_turn + 1, "{name}: spiral length");
        assert!(path.iter().all(|p| robot.target_box.contains(p)), "{name}: spiral leaves the target box");
        let omega = 2.0 * PI / s.period;
        let y_speed = if robot.dof == 3 { s.y_amplitude * 2.0 * PI / s.y_period } else { 0.0 };
        let y_accel = if robot.dof == 3 { s.y_amplitude * (2.0 * PI / s.y_period).powi(2) } else { 0.0 };
        let v_bound = omega * s.radius + y_speed;
        let a_bound = omega * omega * s.radius + y_accel;
        let v = speeds(&path, dt);
        let a = accelerations(&path, dt);
        // Step i -> i+1 crosses a turn change when i+1 is a multiple of the turn length.
        let turn_change = |i: usize| (i + 1) % per_turn == 0;
        let mut peak: f64 = 0.0;
        for (i, &vi) in v.iter().enumerate() {
            if turn_change(i) {
                continue;
            }
            peak = peak.max(vi);
            assert!(vi <= v_bound * (1.0 + 1e-9), "{name}: speed {vi} m/s at step {i} > {v_bound}");
        }
        // The chord at 80 steps per turn is 0.9997 of the arc: the peak is ~3.9 m/s.
        assert!((3.85..=3.95).contains(&peak), "{name}: spiral peak speed {peak} m/s, expected about 3.9");
        for (i, &ai) in a.iter().enumerate() {
            if turn_change(i) || turn_change(i + 1) {
                continue;
            }
            assert!(ai <= a_bound * (1.0 + 1e-9), "{name}: acceleration {ai} m/s^2 at step {} > {a_bound}", i + 1);
        }
        // The radius step at every turn change: exactly radius / 24 along +z.
        for j in 1..s.j_max as usize {
            let i = j * per_turn;
            let before = path[i - 1] + (path[i - 1] - path[i - 2]); // extrapolated
            let jump = (path[i] - before).z;
            assert!((jump - s.radius / 24.0).abs() < 0.005, "{name}: radius step at turn {j}: {jump} m");
        }
        println!("{name}: spiral peak speed (between turn changes) {peak:.3} m/s");
    }
}

/// Cardioid x = a (2 cos t - cos 2t + 0.75), z = a (2 sin t - sin 2t), with the period
/// sweeping 5 s -> 2.5 s -> 5 s. |d/dtheta| <= 4a and |d2/dtheta2| <= 6a, so the speed is
/// <= 4a * 2 pi / T_min = 2.21 m/s and the acceleration <= 6a (2 pi / T_min)^2 = 8.34
/// m/s^2 plus 4a |d omega / dt| <= 0.7 m/s^2 from the changing period: we check 2.22 and
/// 9.1, with both bounds within 25 % of what is reached (the check is tight).
#[test]
fn cardioid_stays_in_the_box_with_bounded_speed() {
    for name in ROBOTS {
        let robot = robot(name);
        let c = &robot.config.trajectories.cardioid;
        let dt = robot.config.dt;
        let path = path_of(&robot, TrajectoryKind::Cardioid);
        assert_eq!(path.len(), (c.duration / dt).round() as usize + 1);
        assert!(path.iter().all(|p| robot.target_box.contains(p)), "{name}: cardioid leaves the target box");
        let omega_max = 2.0 * PI / c.period_range[0];
        let v_bound = 4.0 * c.size * omega_max * 1.005;
        let a_bound = 6.0 * c.size * omega_max * omega_max + 0.75;
        let v_peak = speeds(&path, dt).into_iter().fold(0.0, f64::max);
        let a_peak = accelerations(&path, dt).into_iter().fold(0.0, f64::max);
        assert!(v_peak <= v_bound && v_peak > 0.75 * v_bound, "{name}: cardioid peak speed {v_peak} (bound {v_bound})");
        assert!(
            a_peak <= a_bound && a_peak > 0.75 * a_bound,
            "{name}: cardioid peak acceleration {a_peak} (bound {a_bound})"
        );
        // It stays in its plane (y constant = centre).
        assert!(path.iter().all(|p| p.y == path[0].y));
        println!("{name}: cardioid peak speed {v_peak:.3} m/s, acceleration {a_peak:.2} m/s^2");
    }
}

/// The synthetic insect: inside its box, speed <= max_speed everywhere, acceleration <=
/// max_acceleration except where the box clamps it, hover periods and fast dashes.
#[test]
fn synthetic_insect_respects_its_bounds() {
    for seed in [1, 2, 3] {
        let bounds = Aabb { min: Vec3::new(0.6, 0.5, 0.4), max: Vec3::new(6.2, 2.5, 1.9) };
        let params = InsectParams { duration: 30.0, dt: 0.01, bounds, max_speed: 3.0, max_acceleration: 20.0, seed };
        let track = synthesize_insect(&params);
        assert_eq!(track, synthesize_insect(&params), "the generator is deterministic");
        let p = &track.position;
        assert_eq!(p.len(), 3001);
        assert!(p.iter().all(|x| bounds.contains(x)), "seed {seed}: the insect left its box");
        let v = speeds(p, params.dt);
        for (i, vi) in v.iter().enumerate() {
            assert!(*vi <= params.max_speed * (1.0 + 1e-9), "seed {seed}: speed {vi} at step {i}");
        }
        let on_face = |x: &Vec3| (0..3).any(|a| x[a] == bounds.min[a] || x[a] == bounds.max[a]);
        let mut a_peak: f64 = 0.0;
        for (i, w) in p.windows(3).enumerate() {
            if w.iter().any(on_face) {
                continue; // the box clamp zeroes a velocity component
            }
            let a = (w[2] - 2.0 * w[1] + w[0]).norm() / (params.dt * params.dt);
            a_peak = a_peak.max(a);
            assert!(a <= params.max_acceleration * (1.0 + 1e-9), "seed {seed}: acceleration {a} at step {}", i + 1);
        }
        // Traits of the recorded track: stationary phases and sudden fast dashes.
        let slow = v.iter().filter(|s| **s < 0.1).count() as f64 / v.len() as f64;
        let fast = v.iter().cloned().fold(0.0, f64::max);
        assert!(slow > 0.1, "seed {seed}: only {:.0} % of the time hovering", slow * 100.0);
        assert!(fast > 0.5 * params.max_speed, "seed {seed}: never dashes (peak {fast} m/s)");
        assert!(a_peak > 0.9 * params.max_acceleration, "seed {seed}: no abrupt changes (peak {a_peak} m/s^2)");
    }
    let b = Aabb { min: Vec3::zeros(), max: Vec3::repeat(1.0) };
    let p1 = InsectParams { duration: 5.0, dt: 0.01, bounds: b, max_speed: 2.0, max_acceleration: 20.0, seed: 1 };
    let p2 = InsectParams { seed: 2, ..p1.clone() };
    assert_ne!(synthesize_insect(&p1), synthesize_insect(&p2), "different seeds must give different tracks");
}

/// A trajectory by name is the kind's, and its path's force feasibility is the path's at
/// the robot's control period.
#[test]
fn a_trajectory_by_name() {
    let robot = robot("cdpr4");
    let spiral = Trajectory::named(&robot, "spiral", None).unwrap();
    assert_eq!(spiral.path(), Trajectory::new(&robot, TrajectoryKind::Spiral, None).unwrap().path());
    assert!(Trajectory::named(&robot, "spirl", None).unwrap_err().to_string().contains("spirl"));
    let feasible = trajectory_feasibility(&robot, &spiral).unwrap();
    assert_eq!(feasible, path_feasibility(&robot, spiral.path().unwrap(), robot.config.dt));
    assert_eq!(trajectory_feasibility(&robot, &Trajectory::named(&robot, "random", None).unwrap()), None);
}

/// The parameters a caller gives are checked, naming the one at fault.
#[test]
fn insect_parameters_are_checked() {
    let (lo, hi) = ([0.0; 3], [1.0; 3]);
    let params = InsectParams::new(7, 5.0, 0.01, lo, hi, 2.0, 20.0).unwrap();
    let bounds = Aabb { min: Vec3::from(lo), max: Vec3::from(hi) };
    assert_eq!(
        params,
        InsectParams { duration: 5.0, dt: 0.01, bounds, max_speed: 2.0, max_acceleration: 20.0, seed: 7 }
    );
    let field = |r: Result<InsectParams, cdpr::ConfigError>| r.unwrap_err().field;
    assert_eq!(field(InsectParams::new(7, 0.0, 0.01, lo, hi, 2.0, 20.0)), "duration");
    assert_eq!(field(InsectParams::new(7, 5.0, f64::NAN, lo, hi, 2.0, 20.0)), "dt");
    assert_eq!(field(InsectParams::new(7, 5.0, 0.01, lo, hi, f64::INFINITY, 20.0)), "max_speed");
    assert_eq!(field(InsectParams::new(7, 5.0, 0.01, lo, hi, 2.0, -1.0)), "max_acceleration");
    assert_eq!(field(InsectParams::new(7, 5.0, 0.01, lo, [1.0, 0.0, 1.0], 2.0, 20.0)), "bounds_min");
    assert_eq!(field(InsectParams::new(7, 5.0, 0.01, [f64::NAN, 0.0, 0.0], hi, 2.0, 20.0)), "bounds_min");
}

/// The `insect` kind (the shipped track) fits every robot's target box.
#[test]
fn shipped_insect_track_fits_every_robot() {
    for name in ROBOTS {
        let robot = robot(name);
        let path = path_of(&robot, TrajectoryKind::Insect);
        assert!(path.len() >= 2);
        assert!(path.iter().all(|p| robot.target_box.contains(p)), "{name}");
        if robot.dof == 2 {
            assert!(path.iter().all(|p| p.y == 0.0), "{name}: planar robots use the x-z projection");
        }
        let v_peak = speeds(&path, robot.config.dt).into_iter().fold(0.0, f64::max);
        println!("{name}: shipped insect track: {} steps, peak speed {v_peak:.3} m/s", path.len() - 1);
    }
}

/// `random`: inside the target box for many steps; per-axis speed <= max_speed always
/// (a bounce only shortens the step); per-axis acceleration <= max_acceleration except at
/// the bounces, where the speed is replaced by a random one pointing back inside.
#[test]
fn random_targets_stay_in_the_box_with_bounded_speed_and_acceleration() {
    for name in ROBOTS {
        let robot = robot(name);
        let cfg = &robot.config.trajectories.random;
        let dt = robot.config.dt;
        let b = robot.target_box;
        let mut traj = Trajectory::new(&robot, TrajectoryKind::Random, None).unwrap();
        assert_eq!(traj.steps(), None);
        let mut rng = rng(31);
        let mut p = vec![traj.reset(&robot.start, &mut rng)];
        assert_eq!(p[0], robot.start, "{name}: random targets start at the robot's start");
        for _ in 0..20_000 {
            p.push(traj.advance(&mut rng));
        }
        assert!(p.iter().all(|x| b.contains(x)), "{name}: random target left the target box");
        let axes: &[usize] = if robot.dof == 2 { &[0, 2] } else { &[0, 1, 2] };
        let on_face = |x: &Vec3, a: usize| x[a] == b.min[a] || x[a] == b.max[a];
        let (mut v_peak, mut a_peak, mut bounces): (f64, f64, usize) = (0.0, 0.0, 0);
        for &a in axes {
            for i in 0..p.len() - 1 {
                let v = (p[i + 1][a] - p[i][a]).abs() / dt;
                v_peak = v_peak.max(v);
                assert!(v <= cfg.max_speed * (1.0 + 1e-9), "{name}: axis {a} speed {v} at step {i}");
            }
            for i in 1..p.len() - 1 {
                if on_face(&p[i], a) || on_face(&p[i + 1], a) {
                    bounces += usize::from(on_face(&p[i + 1], a));
                    continue;
                }
                let acc = (p[i + 1][a] - 2.0 * p[i][a] + p[i - 1][a]).abs() / (dt * dt);
                a_peak = a_peak.max(acc);
                // 1e-6 relative: the position sums lose a few ulps of ~5 m over dt^2 = 1e-4.
                assert!(acc <= cfg.max_acceleration * (1.0 + 1e-6), "{name}: axis {a} acceleration {acc} at step {i}");
            }
        }
        // Episodes start at zero speed: the first step moves at most a_max dt^2 per axis.
        assert!((p[1] - p[0]).amax() <= cfg.max_acceleration * dt * dt * (1.0 + 1e-9));
        // The limits are reached (the clip at 2 std is active, the target does hit walls).
        assert!(v_peak > 0.95 * cfg.max_speed, "{name}: peak speed only {v_peak}");
        assert!(a_peak > 0.95 * cfg.max_acceleration, "{name}: peak acceleration only {a_peak}");
        assert!(bounces > 10, "{name}: only {bounces} bounces");
        // No axis stays for long on the y = 0 line of a planar robot.
        if robot.dof == 2 {
            assert!(p.iter().all(|x| x.y == 0.0));
        }
    }
}

/// `random` reset clamps a start outside the target box into it.
#[test]
fn random_reset_clamps_the_start_into_the_box() {
    let robot = robot("cdpr4");
    let mut traj = Trajectory::new(&robot, TrajectoryKind::Random, None).unwrap();
    let mut rng = rng(32);
    let start = Vec3::new(0.1, 0.0, 2.5);
    let p = traj.reset(&start, &mut rng);
    assert_eq!(p, Vec3::new(robot.target_box.min.x, 0.0, robot.target_box.max.z));
}

/// `noisy_fixed` (thesis 4.4.8): x = base + U[-amplitude, amplitude], y and z at the base,
/// constant over each window of hold_steps steps and redrawn at the next.
#[test]
fn noisy_fixed_holds_within_its_amplitude() {
    for name in ROBOTS {
        let robot = robot(name);
        let nf = &robot.config.trajectories.noisy_fixed;
        let base = cdpr::robot::embed(nf.base.as_ref().unwrap(), robot.dof);
        let hold = nf.hold_steps as usize;
        let mut traj = Trajectory::new(&robot, TrajectoryKind::NoisyFixed, None).unwrap();
        assert_eq!(traj.fixed_start(), Some(base));
        let mut rng = rng(33);
        let mut p = vec![traj.reset(&robot.start, &mut rng)];
        for _ in 0..200 * hold - 1 {
            p.push(traj.advance(&mut rng));
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (w, window) in p.chunks(hold).enumerate() {
            assert!(window.iter().all(|x| *x == window[0]), "{name}: target moved inside hold window {w}");
            let dx = window[0].x - base.x;
            assert!(dx.abs() <= nf.amplitude, "{name}: x offset {dx} beyond +-{}", nf.amplitude);
            assert_eq!((window[0].y, window[0].z), (base.y, base.z));
            if w > 0 {
                assert_ne!(window[0], p[(w - 1) * hold], "{name}: not redrawn at window {w}");
            }
            lo = lo.min(dx);
            hi = hi.max(dx);
        }
        // 200 uniform draws cover the interval.
        assert!(lo < -0.9 * nf.amplitude && hi > 0.9 * nf.amplitude, "{name}: offsets only in [{lo}, {hi}]");
        // Restart: the same windows are not repeated (fresh draws), but the base is.
        assert_eq!(traj.reset(&robot.start, &mut rng).y, base.y);
    }
}

/// A noisy_fixed base whose noise would reach outside the target box is a config error.
#[test]
fn noisy_fixed_outside_the_box_is_rejected() {
    let robot = robot_with("cdpr4", Some("trajectories: {noisy_fixed: {base: [6.4, 1.3]}}"));
    let err = Trajectory::new(&robot, TrajectoryKind::NoisyFixed, None).unwrap_err();
    assert_eq!(err.field, "trajectories.noisy_fixed.base");
}

/// A path that leaves the target box (a spiral too large) is a config error naming it.
#[test]
fn oversized_spiral_is_rejected() {
    let robot = robot_with("cdpr4", Some("trajectories: {spiral: {radius: 2.0}}"));
    let err = Trajectory::new(&robot, TrajectoryKind::Spiral, None).unwrap_err();
    assert_eq!(err.field, "trajectories.spiral");
    assert!(err.message.contains("target box"), "{}", err.message);
}

/// Parse errors name the (1-based, physical) line; comments and blank lines count.
#[test]
fn csv_parse_errors_name_the_line() {
    let cases = [
        ("t,x,y,z\n0,1,2,3\n0.1,1,2\n", "line 3", "4 columns"),
        ("0,1,2,3\n0.1,1,x,3\n", "line 2", "numbers"),
        ("# comment\n\n0,1,2,3\n0,1,2,3\n", "line 4", "increase"),
        ("t,x,y,z\n0,1,2,3\n0.1,1,NaN,3\n", "line 3", "finite"),
        ("0,1,2,3\nt,x,y,z\n0.2,1,2,3\n", "line 2", "numbers"),
    ];
    for (text, line, what) in cases {
        let err = parse_track_csv(text, "my_track.csv").unwrap_err();
        assert_eq!(err.field, "my_track.csv", "the error names the file");
        assert!(err.message.contains(line) && err.message.contains(what), "{text:?}: {}", err.message);
    }
    // One row is not a track.
    let err = parse_track_csv("t,x,y,z\n0,1,2,3\n", "one.csv").unwrap_err();
    assert!(err.message.contains("two rows"), "{}", err.message);
    // A header, comments and blank lines are fine.
    let track = parse_track_csv("t,x,y,z\n# c\n\n0,1,2,3\n 0.5 , 1.5 , 2 , 3 \n", "ok.csv").unwrap();
    assert_eq!(track.time, vec![0.0, 0.5]);
    assert_eq!(track.position[1], Vec3::new(1.5, 2.0, 3.0));
    // The header may follow leading comments; a second header is an error.
    let track = parse_track_csv("# recorded 2024\nt,x,y,z\n0,1,2,3\n1,1,2,3\n", "commented.csv").unwrap();
    assert_eq!(track.time, vec![0.0, 1.0]);
    assert!(parse_track_csv("t,x,y,z\nt,x,y,z\n0,1,2,3\n1,1,2,3\n", "twice.csv").is_err());
}

/// Linear resampling at dt hits the original samples where their times are multiples of
/// dt (to 1e-12: t0 + i dt is computed in floating point), interpolates in between and
/// starts at the first time stamp.
#[test]
fn resample_hits_the_original_samples() {
    let time = vec![1.0, 1.03, 1.07, 1.1, 1.25];
    let position: Vec<Vec3> = time.iter().map(|t| Vec3::new(t * t, 2.0 - t, (3.0 * t).sin())).collect();
    let track = Track { time: time.clone(), position: position.clone() };
    let points = resample(&track, 0.01);
    assert_eq!(points.len(), 26, "floor(0.25 / 0.01) + 1 samples");
    for (k, i) in [0usize, 3, 7, 10, 25].into_iter().enumerate() {
        assert!((points[i] - position[k]).norm() < 1e-12, "sample {k} (t = {}) vs resampled step {i}", time[k]);
    }
    // Halfway between t = 1.1 and 1.25 (t = 1.175 is not a step; 1.17 is 7/15 of the way).
    let w = 0.07 / 0.15;
    let expected = position[3] * (1.0 - w) + position[4] * w;
    assert!((points[17] - expected).norm() < 1e-12);
    // A CSV round trip keeps the samples to the printed precision (1e-6 m).
    let round = parse_track_csv(&track_to_csv(&track), "round trip").unwrap();
    for (a, b) in round.position.iter().zip(&position) {
        assert!((a - b).amax() < 1e-6);
    }
}

/// The committed track (scripts/make_insect_track.py: synthesize_insect with max speed
/// 3 m/s and max acceleration 20 m/s^2) has the generator's traits: hover periods, dashes
/// near the speed bound, speed <= 3 m/s and acceleration <= 20 m/s^2 away from the box
/// faces. The CSV keeps 6 decimals (1e-6 m): that adds up to 2e-4 m/s to a finite-
/// difference speed and 0.04 m/s^2 to an acceleration, hence the slack.
#[test]
fn shipped_insect_track_is_insect_like() {
    let track = parse_track_csv(cdpr::trajectory::SHIPPED_INSECT_TRACK, "shipped").unwrap();
    assert!(track.time.len() > 100, "only {} samples: a placeholder?", track.time.len());
    let dt = 0.01;
    let p = resample(&track, dt);
    let v = speeds(&p, dt);
    let peak = v.iter().cloned().fold(0.0, f64::max);
    assert!(peak <= 3.0 + 2e-4, "speed {peak} m/s");
    let (lo, hi) = p.iter().fold((p[0], p[0]), |(lo, hi), x| (lo.inf(x), hi.sup(x)));
    let on_face = |x: &Vec3| (0..3).any(|a| x[a] == lo[a] || x[a] == hi[a]);
    for w in p.windows(3).filter(|w| !w.iter().any(on_face)) {
        let a = (w[2] - 2.0 * w[1] + w[0]).norm() / (dt * dt);
        assert!(a <= 20.0 + 0.05, "acceleration {a} m/s^2");
    }
    let hover = v.iter().filter(|s| **s < 0.1).count() as f64 / v.len() as f64;
    assert!(peak > 1.5, "the shipped insect never dashes (peak {peak} m/s)");
    assert!(hover > 0.1 && hover < 0.9, "hover fraction {hover}");
}
