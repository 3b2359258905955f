//! The MCAP recording of a run, for Foxglove: protobuf messages (with their descriptors as
//! schemas) in zstd chunks, log time = simulation time.
//!
//! | topic | schema | rate |
//! |---|---|---|
//! | `/control` | `armcheck.ControlStep` (planned and simulated state, torques, tracking error) | every control step |
//! | `/limits` | `armcheck.Limits` | at t = 0 and at the end (a line over the run in a plot) |
//! | `/knots` | `armcheck.Knot` | once per knot, at its time |
//! | `/tf` | `foxglove.FrameTransforms` | [`GEOMETRY_RATE`] |
//! | `/scene` | `foxglove.SceneUpdate` (links locked to their `/tf` frames, via points, tip paths) | once, at t = 0 |
//!
//! Every number is the f64 the run computed (protobuf `double`, NaN and infinities included):
//! the file is lossless. A step's time is its log time, in integer nanoseconds; knot times,
//! which fall between steps, are also carried exactly in `Knot.t`. The scenario file and the
//! run summary are MCAP metadata records `scenario` and `summary`.
//!
//! The `foxglove.*` messages and their schemas are the Foxglove SDK's; armcheck's own are
//! prost messages whose descriptors [`schema`] builds (package `armcheck`).
//!
//! A run's file is streamed ([`Stream`]): the simulation hands each control step to a writer
//! thread while it runs, so writing overlaps simulating; what is known only at the end (the
//! scene with the tip paths, the summary) is written last. Messages are in log-time order but
//! for the scene (log time 0, written at the end). [`write()`] gives the same bytes from a
//! finished record.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use foxglove::schemas::{
    Color, Duration, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3, line_primitive,
};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use prost::Message;

use crate::model::Arm;
use crate::output::PendingFile;
use crate::record::Recording;
use crate::scenario::Scenario;
use crate::simulate::{Observer, SimRecord};
use crate::trajectory::Trajectory;

/// zstd level of the chunks, chosen by measurement on P3 (see the README's recording sizes).
const ZSTD_LEVEL: u32 = 3;

/// Rate of the geometry topic `/tf`, Hz.
pub const GEOMETRY_RATE: f64 = 25.0;

/// armcheck's messages. Arrays are per joint, in the order of `joints`; an empty limit array
/// means no limit on that quantity.
pub mod messages {
    /// `armcheck.ControlStep`: everything the run computed at one control step, one message
    /// per step (a message per quantity would cost MCAP's 16-byte index entry and record
    /// header four times over: P3's file was a quarter larger).
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ControlStep {
        /// Joint names, in the order of every array.
        #[prost(string, repeated, tag = "1")]
        pub joints: Vec<String>,
        /// The plan's state: what the controller tracks.
        #[prost(message, optional, tag = "2")]
        pub planned: Option<JointState>,
        /// The plant's state.
        #[prost(message, optional, tag = "3")]
        pub simulated: Option<JointState>,
        /// The torques.
        #[prost(message, optional, tag = "4")]
        pub torque: Option<JointTorque>,
        /// rad, planned - simulated position.
        #[prost(double, repeated, tag = "5")]
        pub tracking_error: Vec<f64>,
    }

    /// `armcheck.JointState`, per joint.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct JointState {
        /// rad
        #[prost(double, repeated, tag = "1")]
        pub position: Vec<f64>,
        /// rad/s
        #[prost(double, repeated, tag = "2")]
        pub velocity: Vec<f64>,
        /// rad/s², planned states only: the plant's is the difference of its velocity over
        /// the next step, `(velocity[k+1] - velocity[k]) / (1 / control_rate)`, left out to keep
        /// the file small (P3: 5.6 MB with it).
        #[prost(double, repeated, tag = "3")]
        pub acceleration: Vec<f64>,
    }

    /// `armcheck.JointTorque`, per joint.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct JointTorque {
        /// N m, the inverse dynamics of the plan.
        #[prost(double, repeated, tag = "1")]
        pub feedforward: Vec<f64>,
        /// N m, the controller's output.
        #[prost(double, repeated, tag = "2")]
        pub commanded: Vec<f64>,
        /// N m, after the actuator's saturation: what drives the plant.
        #[prost(double, repeated, tag = "3")]
        pub applied: Vec<f64>,
        /// The actuator clamped the command.
        #[prost(bool, repeated, tag = "4")]
        pub saturated: Vec<bool>,
    }

    /// `armcheck.Limits`, SI units.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Limits {
        /// Joint names, in the order of every array.
        #[prost(string, repeated, tag = "1")]
        pub joints: Vec<String>,
        /// rad/s (empty: no limit).
        #[prost(double, repeated, tag = "2")]
        pub velocity: Vec<f64>,
        /// rad/s² (empty: no limit).
        #[prost(double, repeated, tag = "3")]
        pub acceleration: Vec<f64>,
        /// rad/s³ (empty: no limit).
        #[prost(double, repeated, tag = "4")]
        pub jerk: Vec<f64>,
        /// N m (empty: no limit).
        #[prost(double, repeated, tag = "5")]
        pub torque: Vec<f64>,
    }

    /// `armcheck.Knot`: a knot of the plan's splines.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Knot {
        /// Joint names, in the order of `position`.
        #[prost(string, repeated, tag = "1")]
        pub joints: Vec<String>,
        /// Its place in the knot sequence, from 0.
        #[prost(uint32, tag = "2")]
        pub index: u32,
        /// s, exact (the log time is rounded to the nanosecond).
        #[prost(double, tag = "3")]
        pub t: f64,
        /// One of the two free knots that let the arm start and stop at rest.
        #[prost(bool, tag = "4")]
        pub r#virtual: bool,
        /// rad
        #[prost(double, repeated, tag = "5")]
        pub position: Vec<f64>,
    }
}

/// The protobuf schemas of [`messages`]: each a serialized `FileDescriptorSet` of one file in
/// package `armcheck`, as MCAP's protobuf profile wants. Written beside the prost attributes
/// above, field by field; the independent Python decoder in the tests reads every message
/// through these descriptors.
pub mod schema {
    use prost::Message;
    use prost_types::field_descriptor_proto::{Label, Type};
    use prost_types::{
        DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet,
    };

    /// A field of a message: name, tag, type.
    pub type Field = (&'static str, i32, Kind);

    /// A field's type.
    #[derive(Clone, Copy, Debug)]
    pub enum Kind {
        /// A repeated (packed) scalar.
        Repeated(Type),
        /// A scalar.
        Single(Type),
        /// Another message of the file.
        Message(&'static str),
    }
    use Kind::*;

    /// A message: its name and fields.
    pub type Spec = (&'static str, &'static [Field]);

    const JOINT_STATE: Spec = (
        "JointState",
        &[
            ("position", 1, Repeated(Type::Double)),
            ("velocity", 2, Repeated(Type::Double)),
            ("acceleration", 3, Repeated(Type::Double)),
        ],
    );
    const JOINT_TORQUE: Spec = (
        "JointTorque",
        &[
            ("feedforward", 1, Repeated(Type::Double)),
            ("commanded", 2, Repeated(Type::Double)),
            ("applied", 3, Repeated(Type::Double)),
            ("saturated", 4, Repeated(Type::Bool)),
        ],
    );
    const JOINTS: Field = ("joints", 1, Repeated(Type::String));

    /// [`super::messages::ControlStep`] and the messages it holds.
    pub const CONTROL_STEP: &[Spec] = &[
        (
            "ControlStep",
            &[
                JOINTS,
                ("planned", 2, Message("JointState")),
                ("simulated", 3, Message("JointState")),
                ("torque", 4, Message("JointTorque")),
                ("tracking_error", 5, Repeated(Type::Double)),
            ],
        ),
        JOINT_STATE,
        JOINT_TORQUE,
    ];
    /// [`super::messages::Limits`].
    pub const LIMITS: &[Spec] = &[(
        "Limits",
        &[
            JOINTS,
            ("velocity", 2, Repeated(Type::Double)),
            ("acceleration", 3, Repeated(Type::Double)),
            ("jerk", 4, Repeated(Type::Double)),
            ("torque", 5, Repeated(Type::Double)),
        ],
    )];
    /// [`super::messages::Knot`].
    pub const KNOT: &[Spec] = &[(
        "Knot",
        &[
            JOINTS,
            ("index", 2, Single(Type::Uint32)),
            ("t", 3, Single(Type::Double)),
            ("virtual", 4, Single(Type::Bool)),
            ("position", 5, Repeated(Type::Double)),
        ],
    )];

    /// The full name of the first message of `specs` (`armcheck.Name`) and the serialized
    /// descriptor set of a file holding them all.
    pub fn descriptor(specs: &[Spec]) -> (String, Vec<u8>) {
        let message = |&(name, fields): &Spec| DescriptorProto {
            name: Some(name.into()),
            field: fields
                .iter()
                .map(|&(field, number, kind)| {
                    let (label, r#type, type_name) = match kind {
                        Repeated(t) => (Label::Repeated, t, None),
                        Single(t) => (Label::Optional, t, None),
                        Message(m) => (
                            Label::Optional,
                            Type::Message,
                            Some(format!(".armcheck.{m}")),
                        ),
                    };
                    FieldDescriptorProto {
                        name: Some(field.into()),
                        number: Some(number),
                        label: Some(label as i32),
                        r#type: Some(r#type as i32),
                        type_name,
                        json_name: Some(field.into()),
                        ..Default::default()
                    }
                })
                .collect(),
            ..Default::default()
        };
        let set = FileDescriptorSet {
            file: vec![FileDescriptorProto {
                name: Some(format!("armcheck/{}.proto", specs[0].0)),
                package: Some("armcheck".into()),
                syntax: Some("proto3".into()),
                message_type: specs.iter().map(message).collect(),
                ..Default::default()
            }],
        };
        (format!("armcheck.{}", specs[0].0), set.encode_to_vec())
    }
}

fn nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// Control steps sent to the writer thread at a time.
const BATCH: usize = 512;

/// The values of the control steps `k`, `k + 1`, ... of a run, copied out of its record for
/// the writer: per step the time and [`field::COUNT`] per-joint arrays, in
/// the order planned q, q̇, q̈; simulated q, q̇; feedforward, commanded, applied torque;
/// tracking error.
#[derive(Debug, Default)]
struct Steps {
    n: usize,
    time: Vec<f64>,
    values: Vec<f64>,
}

/// Where each per-joint array of a step is in [`Steps`] (q̇, and for the plan q̈, follow q).
mod field {
    pub const PLANNED: usize = 0;
    pub const SIMULATED: usize = 3;
    pub const FEEDFORWARD: usize = 5;
    pub const COMMANDED: usize = 6;
    pub const APPLIED: usize = 7;
    pub const ERROR: usize = 8;
    pub const COUNT: usize = 9;
}

impl Steps {
    fn with_capacity(n: usize, steps: usize) -> Self {
        Self {
            n,
            time: Vec::with_capacity(steps),
            values: Vec::with_capacity(steps * field::COUNT * n),
        }
    }

    fn push(&mut self, sim: &SimRecord, k: usize) {
        self.time.push(sim.time[k]);
        let (planned, simulated) = (&sim.planned, &sim.simulated);
        self.values.extend(planned.iter().map(|j| j.position[k]));
        self.values.extend(planned.iter().map(|j| j.velocity[k]));
        self.values
            .extend(planned.iter().map(|j| j.acceleration[k]));
        self.values.extend(simulated.iter().map(|j| j.position[k]));
        self.values.extend(simulated.iter().map(|j| j.velocity[k]));
        for series in [&sim.feedforward, &sim.commanded, &sim.applied, &sim.error] {
            self.values.extend(series.iter().map(|j| j[k]));
        }
    }

    fn len(&self) -> usize {
        self.time.len()
    }

    /// Field `f` (a [`field`] offset) of the `i`-th step, per joint.
    fn field(&self, i: usize, f: usize) -> &[f64] {
        let at = (i * field::COUNT + f) * self.n;
        &self.values[at..at + self.n]
    }
}

/// An MCAP recording being written step by step: [`new`](Self::new) writes the schemas,
/// channels, limits and knots, [`steps`](Self::steps) the messages of each control step in
/// order, [`finish`](Self::finish) the scene, the metadata and the summary section.
struct McapWriter<W: Write + Seek> {
    out: mcap::Writer<W>,
    channels: Channels,
    sequence: u32,
    buf: Vec<u8>,
    arm: Arm,
    /// A URDF arm's visual geometry, drawn in the scene.
    visuals: Option<crate::model::urdf::ArmVisuals>,
    /// Every how many control steps `/tf` gets a message.
    decimate: usize,
    /// The steps written so far.
    written: usize,
    /// After each batch: its last step (time, planned and simulated angles), if that had no
    /// geometry.
    pending_geometry: Option<(f64, Vec<f64>, Vec<f64>)>,
    /// The tip paths, planned and simulated, at the geometry rate.
    tip_paths: [Vec<[f64; 3]>; 2],
    /// The via points' tip positions (the knots but the virtual ones), for the scene.
    via_tips: Vec<[f64; 3]>,
    /// The knots not yet written (time, message), each written before the first step at or
    /// after its time.
    knots: VecDeque<(f64, Vec<u8>)>,
    /// The `/limits` message, written at the start and again at the end: a line over the run.
    limits: Vec<u8>,
    /// The latest log time written (s).
    last_time: f64,
    /// The per-step message, refilled at every step (its joint names stay).
    step: messages::ControlStep,
}

struct Channels {
    control: u16,
    limits: u16,
    knots: u16,
    tf: u16,
    scene: u16,
}

/// `dst` := `src`, keeping `dst`'s allocation.
fn refill<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
    dst.clear();
    dst.extend_from_slice(src);
}

impl<W: Write + Seek> McapWriter<W> {
    fn new(w: W, scenario: &Scenario, traj: &Trajectory) -> anyhow::Result<Self> {
        let mut out = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(4 << 20))
            .profile("")
            .library(concat!("armcheck ", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        let none = BTreeMap::new();
        let mut channel = |topic: &str, (name, data): (String, Vec<u8>)| {
            let id = out.add_schema(&name, "protobuf", &data)?;
            out.add_channel(id, topic, "protobuf", &none)
        };
        let foxglove = |s: Option<foxglove::Schema>| {
            let s = s.expect("the Foxglove SDK's messages have schemas");
            (s.name, s.data.into_owned())
        };
        let channels = Channels {
            control: channel("/control", schema::descriptor(schema::CONTROL_STEP))?,
            limits: channel("/limits", schema::descriptor(schema::LIMITS))?,
            knots: channel("/knots", schema::descriptor(schema::KNOT))?,
            tf: channel(
                "/tf",
                foxglove(<FrameTransforms as foxglove::Encode>::get_schema()),
            )?,
            scene: channel(
                "/scene",
                foxglove(<SceneUpdate as foxglove::Encode>::get_schema()),
            )?,
        };
        let n = scenario.num_joints();
        let joints: Vec<String> = scenario.arm.joints.iter().map(|j| j.name.clone()).collect();
        let l = &scenario.limits;
        let or_none = |x: &Option<Vec<f64>>| x.clone().unwrap_or_default();
        let limits = messages::Limits {
            joints: joints.clone(),
            velocity: or_none(&l.velocity),
            acceleration: or_none(&l.acceleration),
            jerk: or_none(&l.jerk),
            torque: or_none(&l.torque),
        }
        .encode_to_vec();
        let knot_times = traj.knot_times();
        let knot_positions: Vec<Vec<f64>> = (0..n).map(|j| traj.knot_positions(j)).collect();
        let mut knots = VecDeque::new();
        let mut via_tips = Vec::new();
        for (k, &t) in knot_times.iter().enumerate() {
            let position: Vec<f64> = (0..n).map(|j| knot_positions[j][k]).collect();
            let is_virtual = traj.is_virtual_knot(k);
            if !is_virtual {
                via_tips.push(scenario.arm.tip_position(&position));
            }
            let message = messages::Knot {
                joints: joints.clone(),
                index: k as u32,
                t,
                r#virtual: is_virtual,
                position,
            };
            knots.push_back((t, message.encode_to_vec()));
        }
        let mut w = Self {
            out,
            channels,
            sequence: 0,
            buf: Vec::with_capacity(512),
            arm: scenario.arm.clone(),
            visuals: scenario.visuals.clone(),
            decimate: ((1.0 / GEOMETRY_RATE) * scenario.sim.control_rate)
                .round()
                .max(1.0) as usize,
            written: 0,
            pending_geometry: None,
            tip_paths: [Vec::new(), Vec::new()],
            via_tips,
            knots,
            limits,
            last_time: 0.0,
            step: messages::ControlStep {
                joints,
                planned: Some(Default::default()),
                simulated: Some(Default::default()),
                torque: Some(Default::default()),
                tracking_error: Vec::new(),
            },
        };
        w.buf.clone_from(&w.limits);
        w.emit(w.channels.limits, 0.0)?;
        Ok(w)
    }

    /// Writes the knots due by time `t` (all of them if `None`), in log-time order.
    fn knots_until(&mut self, t: Option<f64>) -> mcap::McapResult<()> {
        while let Some((tk, _)) = self.knots.front() {
            if t.is_some_and(|t| *tk > t) {
                break;
            }
            let (tk, message) = self.knots.pop_front().expect("a knot is due");
            self.buf = message;
            self.emit(self.channels.knots, tk)?;
        }
        Ok(())
    }

    /// Writes `self.buf` as the next message on `channel` at time `t`.
    fn emit(&mut self, channel_id: u16, t: f64) -> mcap::McapResult<()> {
        self.sequence += 1;
        self.last_time = self.last_time.max(t);
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        self.out.write_to_known_channel(&header, &self.buf)
    }

    /// Encodes `m` into `self.buf` and writes it on `channel` at time `t`.
    fn emit_message(&mut self, m: &impl Message, channel_id: u16, t: f64) -> anyhow::Result<()> {
        self.buf.clear();
        m.encode(&mut self.buf)?;
        Ok(self.emit(channel_id, t)?)
    }

    /// Writes the messages of the next control steps.
    fn steps(&mut self, steps: &Steps) -> anyhow::Result<()> {
        let mut m = std::mem::take(&mut self.step);
        for i in 0..steps.len() {
            let t = steps.time[i];
            self.knots_until(Some(t))?;
            let planned = m.planned.get_or_insert_default();
            refill(&mut planned.position, steps.field(i, field::PLANNED));
            refill(&mut planned.velocity, steps.field(i, field::PLANNED + 1));
            refill(
                &mut planned.acceleration,
                steps.field(i, field::PLANNED + 2),
            );
            let simulated = m.simulated.get_or_insert_default();
            refill(&mut simulated.position, steps.field(i, field::SIMULATED));
            refill(
                &mut simulated.velocity,
                steps.field(i, field::SIMULATED + 1),
            );
            let torque = m.torque.get_or_insert_default();
            refill(&mut torque.feedforward, steps.field(i, field::FEEDFORWARD));
            refill(&mut torque.commanded, steps.field(i, field::COMMANDED));
            refill(&mut torque.applied, steps.field(i, field::APPLIED));
            // A joint saturated where the actuator's torque is not the commanded one.
            torque.saturated.clear();
            torque.saturated.extend(
                torque
                    .commanded
                    .iter()
                    .zip(&torque.applied)
                    .map(|(c, a)| c != a),
            );
            refill(&mut m.tracking_error, steps.field(i, field::ERROR));
            self.emit_message(&m, self.channels.control, t)?;
            if self.written.is_multiple_of(self.decimate) {
                let q_plan = steps.field(i, field::PLANNED);
                let q_sim = steps.field(i, field::SIMULATED);
                self.tip_paths[0].push(self.arm.tip_position(q_plan));
                self.tip_paths[1].push(self.arm.tip_position(q_sim));
                self.geometry(t, q_plan, q_sim)?;
                self.pending_geometry = None;
            } else if i + 1 == steps.len() {
                // The batch ends without geometry: keep its last step for `finish` (copied
                // once per batch, not at every step).
                self.pending_geometry = Some((
                    t,
                    steps.field(i, field::PLANNED).to_vec(),
                    steps.field(i, field::SIMULATED).to_vec(),
                ));
            }
            self.written += 1;
        }
        self.step = m;
        Ok(())
    }

    /// The `/tf` message of one instant.
    fn geometry(&mut self, t: f64, q_plan: &[f64], q_sim: &[f64]) -> anyhow::Result<()> {
        self.buf.clear();
        frame_transforms(&self.arm, t, q_plan, q_sim).encode(&mut self.buf)?;
        Ok(self.emit(self.channels.tf, t)?)
    }

    /// Writes the last geometry, the scene (at t = 0, shown for the whole run), the
    /// scenario and summary metadata and the summary section, and gives the writer back.
    fn finish(mut self, rec: &Recording) -> anyhow::Result<W> {
        // The run's last instant always has its geometry.
        if let Some((t, q_plan, q_sim)) = self.pending_geometry.take() {
            self.geometry(t, &q_plan, &q_sim)?;
        }
        self.knots_until(None)?;
        self.buf.clone_from(&self.limits);
        self.emit(self.channels.limits, self.last_time)?;
        self.buf.clear();
        scene(
            &self.arm,
            self.visuals.as_ref(),
            &self.via_tips,
            &self.tip_paths,
        )
        .encode(&mut self.buf)?;
        self.emit(self.channels.scene, 0.0)?;
        for (name, entries) in [
            (
                "scenario",
                [
                    ("name", rec.scenario.name.clone()),
                    ("file", rec.source_path.clone()),
                    ("toml", rec.source_text.clone()),
                ]
                .to_vec(),
            ),
            (
                "summary",
                [
                    ("json", rec.summary_json.clone()),
                    ("total_time", format!("{}", rec.total_time)),
                    ("status", rec.status.to_string()),
                    ("passed", rec.passed.to_string()),
                ]
                .to_vec(),
            ),
        ] {
            self.out.write_metadata(&Metadata {
                name: name.into(),
                metadata: entries
                    .into_iter()
                    .map(|(k, v)| (k.to_string(), v))
                    .collect(),
            })?;
        }
        self.out.finish()?;
        Ok(self.out.into_inner())
    }
}

/// Writes the MCAP recording of `rec` to `w` at once and gives `w` back (a run's recording is
/// normally streamed by [`Stream`] while it is simulated; the bytes are the same).
pub fn write<W: Write + Seek>(rec: &Recording, w: W) -> anyhow::Result<W> {
    let mut out = McapWriter::new(w, rec.scenario, rec.trajectory)?;
    let n = rec.scenario.num_joints();
    for first in (0..rec.sim.time.len()).step_by(BATCH) {
        let mut steps = Steps::with_capacity(n, BATCH);
        for k in first..(first + BATCH).min(rec.sim.time.len()) {
            steps.push(rec.sim, k);
        }
        out.steps(&steps)?;
    }
    out.finish(rec)
}

/// The MCAP file of a run, written on a thread of its own while the run is simulated: the
/// simulation (an [`Observer`]) hands it each step, in batches; [`finish`](Self::finish) adds
/// what is known only at the end and puts the file under its final name.
pub struct Stream {
    worker: Result<Worker, anyhow::Error>,
    batch: Steps,
}

type Written = std::io::BufWriter<std::fs::File>;

struct Worker {
    file: PendingFile,
    send: std::sync::mpsc::SyncSender<Steps>,
    thread: std::thread::JoinHandle<anyhow::Result<McapWriter<Written>>>,
}

impl Stream {
    /// Starts the MCAP file `path` of `scenario`'s run along `traj` (errors are reported by
    /// [`finish`](Self::finish)).
    pub fn start(path: &Path, scenario: &Scenario, traj: &Trajectory) -> Self {
        let worker = (|| {
            let (file, f) = PendingFile::create(path)?;
            let mut out = McapWriter::new(std::io::BufWriter::new(f), scenario, traj)?;
            let (send, receive) = std::sync::mpsc::sync_channel::<Steps>(4);
            let thread = std::thread::Builder::new()
                .name("mcap".into())
                .spawn(move || {
                    for steps in receive {
                        out.steps(&steps)?;
                    }
                    Ok(out)
                })?;
            Ok(Worker { file, send, thread })
        })();
        Self {
            worker,
            batch: Steps::with_capacity(scenario.num_joints(), BATCH),
        }
    }

    fn send(&mut self) {
        let n = self.batch.n;
        let batch = std::mem::replace(&mut self.batch, Steps::with_capacity(n, BATCH));
        if let Ok(w) = &self.worker {
            // A closed channel means the writer failed; `finish` reports why.
            let _ = w.send.send(batch);
        }
    }

    /// Writes the rest of the run `rec` (the one this stream observed), syncs the file and
    /// renames it to its final name.
    pub fn finish(mut self, rec: &Recording) -> anyhow::Result<PathBuf> {
        self.send();
        let Worker { file, send, thread } = self.worker?;
        drop(send);
        let out = thread
            .join()
            .map_err(|_| anyhow::anyhow!("the MCAP writer panicked"))??;
        anyhow::ensure!(
            out.written == rec.sim.time.len(),
            "the MCAP stream saw {} of the run's {} steps",
            out.written,
            rec.sim.time.len()
        );
        let mut w = out.finish(rec)?;
        w.flush()?;
        drop(w);
        file.commit()
    }
}

impl Observer for Stream {
    fn step(&mut self, record: &SimRecord, k: usize) {
        self.batch.push(record, k);
        if self.batch.len() == BATCH {
            self.send();
        }
    }
}

fn timestamp(t: f64) -> Timestamp {
    let ns = nanos(t);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn point(p: [f64; 3]) -> Point3 {
    Point3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// The pose at `p` in its frame, unrotated.
fn pose(p: [f64; 3]) -> Pose {
    Pose {
        position: Some(Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

/// Each body's frame relative to its parent, for the planned ("plan/") and simulated ("sim/")
/// arms; the arm's base is the frame "base". Body i's frame is at joint i (the model's joint
/// frame, turned or slid by the joint's coordinate).
fn frame_transforms(arm: &Arm, t: f64, q_plan: &[f64], q_sim: &[f64]) -> FrameTransforms {
    let mut transforms = Vec::new();
    for (prefix, q) in [("plan", q_plan), ("sim", q_sim)] {
        for (i, &qi) in q.iter().enumerate() {
            let parent = if i == 0 {
                "base".to_string()
            } else {
                format!("{prefix}/link{i}")
            };
            let iso = arm.joint_transform(i, qi);
            let (v, r) = (iso.translation.vector, iso.rotation);
            transforms.push(FrameTransform {
                timestamp: Some(timestamp(t)),
                parent_frame_id: parent,
                child_frame_id: format!("{prefix}/link{}", i + 1),
                translation: Some(Vector3 {
                    x: v.x,
                    y: v.y,
                    z: v.z,
                }),
                rotation: Some(Quaternion {
                    x: r.i,
                    y: r.j,
                    z: r.k,
                    w: r.w,
                }),
            });
        }
    }
    FrameTransforms { transforms }
}

/// The whole scene, once: each body of the planned ghost and of the simulated arm as an
/// entity locked to its `/tf` frame (so it moves with `/tf`): a ball at its joint and a line
/// to the next joint (or the tip); the via points' tip positions, and the planned and
/// simulated tip paths over the run, in the base frame; lifetime forever.
fn scene(
    arm: &Arm,
    visuals: Option<&crate::model::urdf::ArmVisuals>,
    via_tips: &[[f64; 3]],
    tip_paths: &[Vec<[f64; 3]>; 2],
) -> SceneUpdate {
    let reach = arm.reach();
    let ball = |p: [f64; 3], diameter: f64, color: Color| SpherePrimitive {
        pose: Some(pose(p)),
        size: Some(Vector3 {
            x: diameter,
            y: diameter,
            z: diameter,
        }),
        color: Some(color),
    };
    let line = |points: &[[f64; 3]], thickness: f64, color: Color| LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose([0.0; 3])),
        thickness,
        scale_invariant: false,
        points: points.iter().map(|&p| point(p)).collect(),
        color: Some(color),
        ..Default::default()
    };
    let entity = |frame_id: String, id: String, spheres, lines| SceneEntity {
        timestamp: Some(timestamp(0.0)),
        frame_id,
        id,
        lifetime: Some(Duration::default()),
        frame_locked: true,
        spheres,
        lines,
        ..Default::default()
    };
    let n = arm.num_joints();
    let mut entities = Vec::new();
    for (prefix, color) in [("plan", PLANNED_COLOR), ("sim", SIMULATED_COLOR)] {
        for i in 0..n {
            let frame = format!("{prefix}/link{}", i + 1);
            let next = arm.next_offset(i);
            let mut spheres = vec![ball([0.0; 3], 0.03 * reach, color)];
            if i + 1 == n {
                spheres.push(ball(next, 0.02 * reach, color));
            }
            let lines = vec![line(&[[0.0; 3], next], 0.01 * reach, color)];
            let mut e = entity(frame.clone(), frame, spheres, lines);
            if let Some(v) = visuals {
                add_visuals(&mut e, v, &v.bodies[i], prefix == "plan", color);
                if v.bodies[i].is_empty() {
                    e.cylinders.extend(capsule(next, 0.03 * reach, color));
                }
            }
            entities.push(e);
        }
    }
    let vias = via_tips
        .iter()
        .map(|&p| ball(p, 0.025 * reach, VIA_COLOR))
        .collect();
    entities.push(entity("base".into(), "via_points".into(), vias, vec![]));
    for (id, points, color) in [
        ("planned_tip_path", &tip_paths[0], PLANNED_COLOR),
        ("simulated_tip_path", &tip_paths[1], SIMULATED_COLOR),
    ] {
        let lines = vec![line(points, 0.004 * reach, color)];
        entities.push(entity("base".into(), id.into(), vec![], lines));
    }
    SceneUpdate {
        deletions: vec![],
        entities,
    }
}

/// A URDF body without visuals: a cylinder from its joint to `next` (its successor's joint or
/// the tip), in the body's frame; none for a zero-length link.
fn capsule(
    next: [f64; 3],
    diameter: f64,
    color: Color,
) -> Option<foxglove::schemas::CylinderPrimitive> {
    let d = nalgebra::Vector3::from(next);
    let length = d.norm();
    if length == 0.0 {
        return None;
    }
    let turn = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), &d)
        .unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                std::f64::consts::PI,
            )
        });
    let mid = d / 2.0;
    Some(foxglove::schemas::CylinderPrimitive {
        pose: Some(Pose {
            position: Some(Vector3 {
                x: mid.x,
                y: mid.y,
                z: mid.z,
            }),
            orientation: Some(Quaternion {
                x: turn.i,
                y: turn.j,
                z: turn.k,
                w: turn.w,
            }),
        }),
        size: Some(Vector3 {
            x: diameter,
            y: diameter,
            z: length,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color),
    })
}

/// A body's URDF visuals as primitives of its scene entity (in the body's frame): boxes,
/// cylinders, spheres, and meshes as model primitives with the file's bytes where it is there
/// (else a small sphere). The ghost keeps its grey; the simulated arm takes the URDF's colours.
fn add_visuals(
    e: &mut SceneEntity,
    visuals: &crate::model::urdf::ArmVisuals,
    list: &[crate::model::urdf::Visual],
    ghost: bool,
    default: Color,
) {
    use crate::model::urdf::Shape;
    for v in list {
        let (t, r) = (v.pose.translation.vector, v.pose.rotation);
        let pose = Some(Pose {
            position: Some(Vector3 {
                x: t.x,
                y: t.y,
                z: t.z,
            }),
            orientation: Some(Quaternion {
                x: r.i,
                y: r.j,
                z: r.k,
                w: r.w,
            }),
        });
        let color = match (ghost, v.rgba) {
            (false, Some([r, g, b, a])) => Color { r, g, b, a },
            _ => default,
        };
        let vec3 = |x: f64, y: f64, z: f64| Some(Vector3 { x, y, z });
        match &v.shape {
            Shape::Box(s) => e.cubes.push(foxglove::schemas::CubePrimitive {
                pose,
                size: vec3(s[0], s[1], s[2]),
                color: Some(color),
            }),
            Shape::Cylinder(radius, length) => {
                e.cylinders.push(foxglove::schemas::CylinderPrimitive {
                    pose,
                    size: vec3(2.0 * radius, 2.0 * radius, *length),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(color),
                })
            }
            Shape::Sphere(radius) => e.spheres.push(SpherePrimitive {
                pose,
                size: vec3(2.0 * radius, 2.0 * radius, 2.0 * radius),
                color: Some(color),
            }),
            Shape::Mesh(file, scale) => {
                let media_type = |p: &Path| match p
                    .extension()
                    .and_then(|x| x.to_str())
                    .map(str::to_lowercase)
                    .as_deref()
                {
                    Some("stl") => Some("model/stl"),
                    Some("obj") => Some("model/obj"),
                    Some("dae") => Some("model/vnd.collada+xml"),
                    Some("glb") => Some("model/gltf-binary"),
                    _ => None,
                };
                let model = visuals.mesh_file(file).and_then(|p| {
                    let kind = media_type(&p)?;
                    Some((std::fs::read(&p).ok()?, kind))
                });
                match model {
                    Some((data, kind)) => e.models.push(foxglove::schemas::ModelPrimitive {
                        pose,
                        scale: vec3(scale[0], scale[1], scale[2]),
                        color: Some(color),
                        override_color: ghost,
                        url: String::new(),
                        media_type: kind.to_string(),
                        data: data.into(),
                    }),
                    None => e.spheres.push(SpherePrimitive {
                        pose,
                        size: vec3(0.05, 0.05, 0.05),
                        color: Some(color),
                    }),
                }
            }
        }
    }
}

/// The planned ghost: translucent grey.
const PLANNED_COLOR: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.6,
    a: 0.5,
};
const SIMULATED_COLOR: Color = Color {
    r: 0.1,
    g: 0.45,
    b: 0.9,
    a: 1.0,
};
const VIA_COLOR: Color = Color {
    r: 0.9,
    g: 0.5,
    b: 0.1,
    a: 1.0,
};
