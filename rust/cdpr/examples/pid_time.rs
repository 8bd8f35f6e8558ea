//! Time of one PID baseline step (forward kinematics, PID, Jacobian, tension QP) next to
//! one env step, per shipped robot, on the spiral (no Python involved).
//!
//! cargo run --release -p cdpr --example pid_time
//!
//! Prints one JSON object per robot: medians over 7 repeats of one spiral episode of the
//! mean wall time of `PidController::act` and of `Env::step`.

use std::sync::Arc;
use std::time::Instant;

use cdpr::{shipped, Env, EnvOptions, PidConfig, PidController, RewardMode, Robot, TrajectoryKind};

const REPEATS: usize = 7;

fn main() {
    for name in shipped::names() {
        let robot = Arc::new(Robot::new(shipped::load(name, None).expect("shipped config")).expect("valid robot"));
        let options = EnvOptions {
            reward_mode: RewardMode::Collaborative,
            trajectory: TrajectoryKind::Spiral,
            max_cycles: 5000,
            seed: 0,
        };
        let mut env = Env::new(Arc::clone(&robot), options, None).expect("env");
        let mut pid =
            PidController::new(Arc::clone(&robot), PidConfig::shipped(None).expect("pid config"), 0).expect("pid");
        let mut actions = vec![0.0; robot.n_cables()];
        let (mut act_s, mut step_s) = (Vec::new(), Vec::new());
        let mut steps = 0;
        for _ in 0..REPEATS {
            env.reset(Some(0)).expect("reset");
            pid.reset(Some(0));
            let (mut act, mut step) = (0.0, 0.0);
            steps = 0;
            loop {
                let out = env.outputs();
                let start = Instant::now();
                pid.act(out.cable_length, out.winding_speed, &out.target_position, &mut actions).expect("act");
                let acted = Instant::now();
                let out = env.step(&actions).expect("step");
                step += acted.elapsed().as_secs_f64();
                act += (acted - start).as_secs_f64();
                steps += 1;
                if out.terminated || out.truncated {
                    break;
                }
            }
            act_s.push(act / steps as f64);
            step_s.push(step / steps as f64);
        }
        act_s.sort_by(f64::total_cmp);
        step_s.sort_by(f64::total_cmp);
        println!(
            "{{\"robot\": \"{name}\", \"cables\": {}, \"steps\": {steps}, \"pid_act_us_median\": {:.2}, \"env_step_us_median\": {:.2}}}",
            robot.n_cables(),
            act_s[REPEATS / 2] * 1e6,
            step_s[REPEATS / 2] * 1e6
        );
    }
}
