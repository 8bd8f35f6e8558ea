//! Restoring any bytes as an env's state snapshot: refused with an error, or restored
//! into an env that then resets and steps without panicking. The fuzzer's bytes edit a
//! real snapshot's payload anywhere (each 3 bytes: an offset and a value) or extend it,
//! behind a valid header (magic, version, their CRC-32), so that it explores the decoding
//! and the checks of what is decoded, not only the checksum.
#![no_main]

use std::sync::Arc;

use cdpr::snapshot::{FORMAT_VERSION, MAGIC};
use cdpr::{Env, EnvOptions, RewardMode, Robot, TrajectoryKind};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, payload)) = data.split_first() else { return };
    let names = cdpr::shipped::names();
    let robot = Arc::new(Robot::new(cdpr::shipped::load(names[which as usize % names.len()], None).unwrap()).unwrap());
    let trajectory = [TrajectoryKind::Random, TrajectoryKind::Spiral, TrajectoryKind::NoisyFixed][which as usize % 3];
    let options = EnvOptions { reward_mode: RewardMode::Collaborative, trajectory, max_cycles: 50, seed: 1 };
    let mut env = Env::new(robot.clone(), options, None).unwrap();
    env.reset(None).unwrap();
    env.step(&vec![0.2; robot.n_cables()]).unwrap();
    let mut body = env.save_state().unwrap()[MAGIC.len() + 8..].to_vec();
    for edit in payload.chunks(3) {
        match *edit {
            [hi, lo, value] => {
                let at = usize::from(u16::from_be_bytes([hi, lo]));
                match body.get_mut(at) {
                    Some(byte) => *byte = value,
                    None => body.push(value),
                }
            }
            _ => body.truncate(body.len().saturating_sub(usize::from(edit[0]))),
        }
    }
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    bytes.extend_from_slice(&body);
    if env.restore_state(&bytes).is_ok() {
        let actions = vec![0.1; robot.n_cables()];
        for _ in 0..3 {
            if env.step(&actions).is_err() || env.outputs().terminated || env.outputs().truncated {
                env.reset(None).ok();
            }
        }
    }
});
