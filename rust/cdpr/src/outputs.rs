//! What a step reports, declared once (docs/architecture.md, "Outputs").
//!
//! The `output_fields!` table below is the only list of outputs. From it come: one
//! env's mutable row ([`OutputsMut`], what [`crate::env::EnvState`] writes), its read-only
//! row ([`OutputsRef`]), the structure-of-arrays buffers of any number of envs
//! ([`BatchOutputs`], one buffer per field, env-major, allocated once: the single
//! [`crate::Env`] holds a batch of one), their split into per-env rows for rayon
//! ([`RowsMut`]), and the field list the binding and Python derive their views and info
//! keys from ([`OUTPUT_FIELDS`]). Adding an output is one entry in the table, plus the
//! code in `env.rs` that writes it.

use rayon::iter::plumbing::{bridge, Consumer, Producer, ProducerCallback, UnindexedConsumer};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::randomize::parameter_dim;
use crate::robot::{Robot, Vec3};

/// Length of the centralised observation of eq. 5.1.
pub fn central_observation_dim(n: usize, dof: usize) -> usize {
    4 * dof + n
}

/// Length of the centralised state (eq. 5.1 plus the target).
pub fn state_dim(n: usize, dof: usize) -> usize {
    5 * dof + n
}

/// The sizes of one robot that every output's shape follows from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputDims {
    pub n_cables: usize,
    pub dof: usize,
    /// Entries of one agent's observation (the robot's observation layout).
    pub obs_dim: usize,
}

impl OutputDims {
    pub fn of(robot: &Robot) -> Self {
        Self { n_cables: robot.n_cables(), dof: robot.dof, obs_dim: robot.config.observation.layout.dim() }
    }
}

/// The shape of one env's entries of an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// One value.
    Scalar,
    /// One value per cable, `[n]`.
    Cable,
    /// One observation per cable, `[n, obs_dim]`.
    Observation,
    /// A point or vector, stored x, y, z (y = 0 for planar robots), shown as its `dof`
    /// coordinates ((x, z) planar).
    Point,
    /// `[4 dof + n]`.
    CentralObservation,
    /// `[5 dof + n]`.
    State,
    /// `[parameter_dim(n, dof)]`.
    EpisodeParameters,
}

impl Shape {
    pub fn name(self) -> &'static str {
        match self {
            Shape::Scalar => "scalar",
            Shape::Cable => "cable",
            Shape::Observation => "observation",
            Shape::Point => "point",
            Shape::CentralObservation => "central_observation",
            Shape::State => "state",
            Shape::EpisodeParameters => "episode_parameters",
        }
    }

    /// Entries one env stores.
    #[inline]
    pub fn width(self, d: &OutputDims) -> usize {
        match self {
            Shape::Scalar => 1,
            Shape::Cable => d.n_cables,
            Shape::Observation => d.n_cables * d.obs_dim,
            Shape::Point => 3,
            Shape::CentralObservation => central_observation_dim(d.n_cables, d.dof),
            Shape::State => state_dim(d.n_cables, d.dof),
            Shape::EpisodeParameters => parameter_dim(d.n_cables, d.dof),
        }
    }

    /// One env's entries as an array: its shape and strides, in elements.
    pub fn view(self, d: &OutputDims) -> (Vec<usize>, Vec<usize>) {
        match self {
            Shape::Scalar => (vec![], vec![]),
            Shape::Observation => (vec![d.n_cables, d.obs_dim], vec![d.obs_dim, 1]),
            // Planar robots move in x and z: every other stored coordinate.
            Shape::Point => (vec![d.dof], vec![if d.dof == 2 { 2 } else { 1 }]),
            _ => (vec![self.width(d)], vec![1]),
        }
    }
}

/// One entry of the table, for the binding and for Python.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputField {
    pub name: &'static str,
    /// `f32`, `f64` or `bool`.
    pub dtype: &'static str,
    pub shape: Shape,
    /// Whether the env APIs report it among the infos (per agent for [`Shape::Cable`]).
    pub info: bool,
    pub doc: &'static str,
}

/// One buffer of a [`BatchOutputs`], by element type.
#[derive(Debug, Clone, Copy)]
pub enum FieldData<'a> {
    F32(&'a [f32]),
    F64(&'a [f64]),
    Bool(&'a [bool]),
}

impl FieldData<'_> {
    /// Entries of the buffer.
    pub fn len(&self) -> usize {
        match self {
            FieldData::F32(d) => d.len(),
            FieldData::F64(d) => d.len(),
            FieldData::Bool(d) => d.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl<'a> From<&'a [f32]> for FieldData<'a> {
    fn from(data: &'a [f32]) -> Self {
        FieldData::F32(data)
    }
}
impl<'a> From<&'a [f64]> for FieldData<'a> {
    fn from(data: &'a [f64]) -> Self {
        FieldData::F64(data)
    }
}
impl<'a> From<&'a [bool]> for FieldData<'a> {
    fn from(data: &'a [bool]) -> Self {
        FieldData::Bool(data)
    }
}

// One env's entries of a field: a value for `Scalar`, a slice otherwise (read-only
// points as [`Vec3`]).
macro_rules! row_mut {
    (Scalar, $a:lifetime, $t:ty) => { &$a mut $t };
    ($shape:ident, $a:lifetime, $t:ty) => { &$a mut [$t] };
}
macro_rules! row_ref {
    (Scalar, $a:lifetime, $t:ty) => {
        $t
    };
    (Point, $a:lifetime, $t:ty) => {
        Vec3
    };
    ($shape:ident, $a:lifetime, $t:ty) => {
        &$a[$t]
    };
}
macro_rules! as_row {
    (Scalar, $rows:expr) => {
        &mut $rows[0]
    };
    ($shape:ident, $rows:expr) => {
        $rows
    };
}
macro_rules! as_row_ref {
    (Scalar, $rows:expr) => {
        $rows[0]
    };
    (Point, $rows:expr) => {
        Vec3::from_column_slice($rows)
    };
    ($shape:ident, $rows:expr) => {
        $rows
    };
}
macro_rules! row_slice {
    (Scalar, $row:expr) => {
        std::slice::from_ref(&*$row)
    };
    ($shape:ident, $row:expr) => {
        &$row[..]
    };
}
macro_rules! copy_row {
    (Scalar, $dst:expr, $src:expr) => {
        *$dst = *$src
    };
    ($shape:ident, $dst:expr, $src:expr) => {
        $dst.copy_from_slice($src)
    };
}

macro_rules! output_fields {
    ($( $(#[doc = $doc:literal])+ $name:ident: $t:ident, $shape:ident, info = $info:literal; )+) => {
        /// Every output, in table order.
        pub const OUTPUT_FIELDS: &[OutputField] = &[$(
            OutputField {
                name: stringify!($name),
                dtype: stringify!($t),
                shape: Shape::$shape,
                info: $info,
                doc: concat!($($doc, "\n"),+),
            },
        )+];

        /// One env's outputs as mutable slices (a row of a [`BatchOutputs`]), what
        /// [`crate::env::EnvState::reset`] and [`crate::env::EnvState::step`] write. Per-cable
        /// slices have n entries, points 3 (x, y, z; y = 0 for planar robots). The step only
        /// writes these (it never reads back an earlier step's outputs), so whatever a
        /// caller does with the buffers between steps cannot change the physics.
        #[derive(Debug)]
        pub struct OutputsMut<'a> {
            $( $(#[doc = $doc])+ pub $name: row_mut!($shape, 'a, $t), )+
        }

        /// One env's outputs, read-only (scalars and points by value).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct OutputsRef<'a> {
            $( $(#[doc = $doc])+ pub $name: row_ref!($shape, 'a, $t), )+
        }

        impl OutputsMut<'_> {
            /// Copy every output of `other` (same robot) into `self`.
            pub fn copy_from(&mut self, other: &OutputsMut<'_>) {
                $( copy_row!($shape, self.$name, other.$name); )+
            }

            /// Every output of this row with its field, in table order (a scalar as a
            /// slice of one).
            pub fn fields(&self) -> impl Iterator<Item = (&'static OutputField, FieldData<'_>)> {
                OUTPUT_FIELDS.iter().zip([$( FieldData::from(row_slice!($shape, self.$name)), )+])
            }
        }

        /// The outputs of `num_envs` envs of one robot, structure of arrays, env-major:
        /// one buffer per field, env `i`'s entries are row `i` of every buffer.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        pub struct BatchOutputs {
            dims: OutputDims,
            num_envs: usize,
            $( $name: Vec<$t>, )+
        }

        impl BatchOutputs {
            pub fn new(num_envs: usize, dims: OutputDims) -> Self {
                Self { dims, num_envs, $( $name: vec![<$t>::default(); num_envs * Shape::$shape.width(&dims)], )+ }
            }

            $(
                #[doc = concat!("`", stringify!($name), "` of every env, `[num_envs, ...]` flattened.")]
                pub fn $name(&self) -> &[$t] {
                    &self.$name
                }
            )+

            /// Every buffer with its field, in table order.
            pub fn fields(&self) -> impl Iterator<Item = (&'static OutputField, FieldData<'_>)> {
                OUTPUT_FIELDS.iter().zip([$( FieldData::from(&self.$name[..]), )+])
            }

            /// Env `i`'s outputs.
            pub fn env(&self, i: usize) -> OutputsRef<'_> {
                let d = self.dims;
                OutputsRef {
                    $( $name: {
                        let w = Shape::$shape.width(&d);
                        as_row_ref!($shape, &self.$name[i * w..(i + 1) * w])
                    }, )+
                }
            }

            /// Env `i`'s rows as one [`OutputsMut`].
            pub fn env_mut(&mut self, i: usize) -> OutputsMut<'_> {
                let d = self.dims;
                OutputsMut {
                    $( $name: {
                        let w = Shape::$shape.width(&d);
                        as_row!($shape, &mut self.$name[i * w..(i + 1) * w])
                    }, )+
                }
            }

            /// Why `other` cannot be [`assign`](Self::assign)ed to `self` (another shape), if it cannot.
            pub fn shape_mismatch(&self, other: &BatchOutputs) -> Option<String> {
                if (self.dims, self.num_envs) != (other.dims, other.num_envs) {
                    return Some(format!(
                        "outputs of {} envs of {:?}, expected {} of {:?}",
                        other.num_envs, other.dims, self.num_envs, self.dims
                    ));
                }
                $( if other.$name.len() != self.$name.len() {
                    return Some(format!(
                        "output `{}` has {} values, expected {}",
                        stringify!($name), other.$name.len(), self.$name.len()
                    ));
                } )+
                None
            }

            /// Overwrite every buffer with `other`'s, in place (views of the buffers stay
            /// valid); fails, changing nothing, where [`shape_mismatch`](Self::shape_mismatch) does.
            pub fn assign(&mut self, other: &BatchOutputs) -> Result<(), String> {
                if let Some(mismatch) = self.shape_mismatch(other) {
                    return Err(mismatch);
                }
                $( self.$name.copy_from_slice(&other.$name); )+
                Ok(())
            }

            /// Every env's rows, as a splittable (serial or rayon) iterator of [`OutputsMut`].
            pub fn rows_mut(&mut self) -> RowsMut<'_> {
                RowsMut { dims: self.dims, len: self.num_envs, $( $name: &mut self.$name, )+ }
            }
        }

        /// The rows of a range of envs of a [`BatchOutputs`]: an iterator of their
        /// [`OutputsMut`], and a rayon producer that splits them between threads.
        #[derive(Debug)]
        pub struct RowsMut<'a> {
            dims: OutputDims,
            len: usize,
            $( $name: &'a mut [$t], )+
        }

        impl<'a> RowsMut<'a> {
            /// The first `envs` rows and the rest.
            pub fn split_at(self, envs: usize) -> (Self, Self) {
                let d = self.dims;
                assert!(envs <= self.len, "split at env {envs} of {}", self.len);
                $( let $name = self.$name.split_at_mut(envs * Shape::$shape.width(&d)); )+
                (
                    RowsMut { dims: d, len: envs, $( $name: $name.0, )+ },
                    RowsMut { dims: d, len: self.len - envs, $( $name: $name.1, )+ },
                )
            }

            /// Take the first row off (there is one).
            fn pop_front(&mut self) -> OutputsMut<'a> {
                let d = self.dims;
                self.len -= 1;
                OutputsMut {
                    $( $name: {
                        let (row, rest) = std::mem::take(&mut self.$name).split_at_mut(Shape::$shape.width(&d));
                        self.$name = rest;
                        as_row!($shape, row)
                    }, )+
                }
            }

            /// Take the last row off (there is one).
            fn pop_back(&mut self) -> OutputsMut<'a> {
                let d = self.dims;
                self.len -= 1;
                OutputsMut {
                    $( $name: {
                        let rows = std::mem::take(&mut self.$name);
                        let (rest, row) = rows.split_at_mut(rows.len() - Shape::$shape.width(&d));
                        self.$name = rest;
                        as_row!($shape, row)
                    }, )+
                }
            }
        }
    };
}

output_fields! {
    /// n x obs_dim (the robot's [`crate::config::ObservationLayout`]), row-major,
    /// normalised to [-1, 1] (eq. 5.2), noise included.
    observation: f32, Observation, info = false;
    /// Each agent's reward.
    reward: f64, Cable, info = false;
    /// End-effector centre, m.
    ee_position: f64, Point, info = true;
    /// End-effector velocity, m/s.
    ee_velocity: f64, Point, info = true;
    /// The current target, m.
    target_position: f64, Point, info = true;
    /// |X_target - X|, m.
    tracking_error: f64, Scalar, info = true;
    /// Cable lengths L_k, m.
    cable_length: f64, Cable, info = true;
    /// IK of the current target, m.
    target_length: f64, Cable, info = true;
    /// Measured motor currents, A.
    current: f64, Cable, info = true;
    /// Cable tensions, N.
    tension: f64, Cable, info = true;
    /// Set speed the motor received over the last step (after saturation), rps.
    set_speed: f64, Cable, info = true;
    /// Whether the current limits changed the agent's command.
    saturated: bool, Cable, info = true;
    /// Whether the cable is slack (zero tension) at the end of the step (a broken cable is
    /// not: it is gone, `alive` false).
    slack: bool, Cable, info = true;
    /// Whether the cable is intact: false once it broke (docs/model.md §10).
    alive: bool, Cable, info = true;
    /// The cable's failure: 0 none, 1 break, 2 stuck, 3 weak (docs/model.md §10).
    fault_kind: f64, Cable, info = true;
    /// When the cable failed, s (-1 while it works, as `trajectory_component` is -1 for none).
    fault_time: f64, Cable, info = true;
    /// The checks at the end of the step (model.md §8; a check switched off in the
    /// config reads false, or NaN for a number): two cables interfere.
    interference: bool, Scalar, info = true;
    /// Smallest centre-line distance between two tested cables, m.
    min_cable_distance: f64, Scalar, info = true;
    /// A cable crosses the end-effector body, or the body left the frame.
    ee_collision: bool, Scalar, info = true;
    /// A cable or the end effector touches an obstacle.
    obstacle_collision: bool, Scalar, info = true;
    /// Tensions within the limits hold the pose (and the required wrench).
    wrench_feasible: bool, Scalar, info = true;
    /// Capacity margin, N (negative: infeasible).
    capacity_margin: f64, Scalar, info = true;
    /// The agent's action after clipping to [-1, 1].
    action: f64, Cable, info = false;
    /// Measured winding speeds, rps (positive when reeling in): the v_k of
    /// i_k = K_motor (u_k - v_k) that the next step's saturation uses (the PID reads them).
    winding_speed: f64, Cable, info = false;
    /// The episode ended at this step (a check that ends episodes, or a pose not finite).
    terminated: bool, Scalar, info = false;
    /// The episode reached its length.
    truncated: bool, Scalar, info = false;
    /// Conventional centralised observation (eq. 5.1): X_t, X_t-1, e_t, e_t-1, I_t.
    central_observation: f32, CentralObservation, info = false;
    /// Centralised state: eq. 5.1 plus the target position, noise-free.
    state: f32, State, info = false;
    /// What this episode drew (domain randomisation, the mixture's component), in the
    /// order of [`crate::randomize::parameter_names`]; the nominal values when nothing is
    /// drawn. Written at reset.
    episode_parameters: f64, EpisodeParameters, info = false;
}

impl BatchOutputs {
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    pub fn dims(&self) -> OutputDims {
        self.dims
    }

    /// Every env's rows as [`OutputsMut`], as a parallel iterator in env order.
    pub fn par_rows_mut(&mut self) -> ParRowsMut<'_> {
        ParRowsMut(self.rows_mut())
    }
}

impl<'a> Iterator for RowsMut<'a> {
    type Item = OutputsMut<'a>;

    fn next(&mut self) -> Option<Self::Item> {
        (self.len > 0).then(|| self.pop_front())
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.len, Some(self.len))
    }
}

impl DoubleEndedIterator for RowsMut<'_> {
    fn next_back(&mut self) -> Option<Self::Item> {
        (self.len > 0).then(|| self.pop_back())
    }
}

impl ExactSizeIterator for RowsMut<'_> {}

impl<'a> Producer for RowsMut<'a> {
    type Item = OutputsMut<'a>;
    type IntoIter = Self;

    fn into_iter(self) -> Self {
        self
    }

    fn split_at(self, index: usize) -> (Self, Self) {
        RowsMut::split_at(self, index)
    }
}

/// [`RowsMut`] as a rayon parallel iterator (indexed: it zips with the envs).
#[derive(Debug)]
pub struct ParRowsMut<'a>(RowsMut<'a>);

impl<'a> ParallelIterator for ParRowsMut<'a> {
    type Item = OutputsMut<'a>;

    fn drive_unindexed<C: UnindexedConsumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn opt_len(&self) -> Option<usize> {
        Some(self.0.len)
    }
}

impl IndexedParallelIterator for ParRowsMut<'_> {
    fn len(&self) -> usize {
        self.0.len
    }

    fn drive<C: Consumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn with_producer<CB: ProducerCallback<Self::Item>>(self, callback: CB) -> CB::Output {
        callback.callback(self.0)
    }
}
