//! The output table (cdpr::outputs): one buffer per field of the documented size and
//! type, rows that split the same serially and in parallel, and the winding speeds the
//! step saturates with reported as an output.

mod common;

use std::collections::HashSet;

use cdpr::actuator::current;
use cdpr::outputs::{FieldData, OutputDims, Shape};
use cdpr::{BatchOutputs, Env, EnvOptions, RewardMode, TrajectoryKind, OUTPUT_FIELDS};
use common::arc_robot;
use rayon::prelude::*;

#[test]
fn every_field_has_one_buffer_of_its_shape_and_type() {
    let names: HashSet<&str> = OUTPUT_FIELDS.iter().map(|f| f.name).collect();
    assert_eq!(names.len(), OUTPUT_FIELDS.len(), "field names are unique");
    for name in ["winding_speed", "cable_length", "target_position", "current", "set_speed", "central_observation"] {
        assert!(names.contains(name), "{name}: what the PID and the harness read is an output");
    }
    let dims = OutputDims { n_cables: 5, dof: 2, obs_dim: 7 };
    let outputs = BatchOutputs::new(3, dims);
    let fields: Vec<_> = outputs.fields().collect();
    assert_eq!(fields.len(), OUTPUT_FIELDS.len());
    for ((field, data), expected) in fields.into_iter().zip(OUTPUT_FIELDS) {
        assert_eq!(field, expected);
        let (len, dtype) = match data {
            FieldData::F32(d) => (d.len(), "f32"),
            FieldData::F64(d) => (d.len(), "f64"),
            FieldData::Bool(d) => (d.len(), "bool"),
        };
        assert_eq!(dtype, field.dtype, "{}", field.name);
        assert_eq!(len, 3 * field.shape.width(&dims), "{}", field.name);
        let (shape, strides) = field.shape.view(&dims);
        assert_eq!(shape.len(), strides.len(), "{}", field.name);
        // The view stays inside one env's row.
        let last: usize = shape.iter().zip(&strides).map(|(s, t)| (s - 1) * t).sum();
        assert!(last < field.shape.width(&dims), "{}", field.name);
    }
    assert_eq!(Shape::Point.view(&dims), (vec![2], vec![2]), "a planar point shows x and z");
}

/// Rows handed out by the parallel iterator, the serial one (both ends) and `env_mut` are
/// the same rows, in env order.
#[test]
fn rows_split_the_same_serially_and_in_parallel() {
    let dims = OutputDims { n_cables: 4, dof: 3, obs_dim: 6 };
    let num_envs = 37;
    let mut parallel = BatchOutputs::new(num_envs, dims);
    parallel.par_rows_mut().with_min_len(2).enumerate().for_each(|(i, row)| {
        *row.tracking_error = i as f64;
        row.cable_length.fill(i as f64);
        row.observation[0] = i as f32;
    });
    let mut serial = BatchOutputs::new(num_envs, dims);
    let mut rows = serial.rows_mut();
    assert_eq!(rows.len(), num_envs);
    for i in 0..num_envs / 2 {
        let (front, back) = (rows.next().unwrap(), rows.next_back().unwrap());
        for (row, j) in [(front, i), (back, num_envs - 1 - i)] {
            *row.tracking_error = j as f64;
            row.cable_length.fill(j as f64);
            row.observation[0] = j as f32;
        }
    }
    let middle = num_envs / 2;
    let row = rows.next().unwrap();
    assert!(rows.next().is_none());
    *row.tracking_error = middle as f64;
    row.cable_length.fill(middle as f64);
    row.observation[0] = middle as f32;
    assert_eq!(parallel, serial);
    for i in 0..num_envs {
        assert_eq!(*serial.env_mut(i).tracking_error, i as f64);
        assert_eq!(serial.env(i).cable_length, &[i as f64; 4]);
    }
}

/// The reported winding speeds are the v of i = K_motor (u - v): what the step's
/// saturation and the currents use.
#[test]
fn winding_speed_is_the_speed_the_currents_follow() {
    let robot = arc_robot("cdpr4", Some("obs_noise: 0.0"));
    let options = EnvOptions {
        reward_mode: RewardMode::Collaborative,
        trajectory: TrajectoryKind::Spiral,
        max_cycles: 50,
        seed: 1,
    };
    let mut env = Env::new(robot.clone(), options, None).unwrap();
    let out = env.reset(None).unwrap();
    assert!(out.winding_speed.iter().all(|v| v.abs() < 1e-9), "at rest: {:?}", out.winding_speed);
    let motor = &robot.config.motor;
    let mut moved = false;
    for step in 0..30 {
        let actions: Vec<f64> = (0..4).map(|k| 0.05 * ((step + k) % 3) as f64 - 0.05).collect();
        let out = env.step(&actions).unwrap();
        for k in 0..4 {
            assert_eq!(out.current[k], current(motor, out.set_speed[k], out.winding_speed[k]), "step {step} cable {k}");
        }
        moved |= out.winding_speed.iter().any(|v| v.abs() > 1e-6);
    }
    assert!(moved, "the cables should wind");
}
