//! The MCAP recording of a run, for Foxglove: JSON messages with JSON Schemas in zstd chunks,
//! log time = simulation time.
//!
//! | topic | schema | rate |
//! |---|---|---|
//! | `/planned/state` | `armcheck.JointStates` | every control step |
//! | `/simulated/state` | `armcheck.JointStates` | every control step |
//! | `/torque` | `armcheck.JointTorques` (feedforward, commanded, applied) | every control step |
//! | `/tracking_error` | `armcheck.TrackingError` | every control step |
//! | `/limits` | `armcheck.Limits` | at t = 0 and at the end (a line over the run in a plot) |
//! | `/knots` | `armcheck.Knot` | once per knot, at its time |
//! | `/tf` | `foxglove.FrameTransforms` | [`GEOMETRY_RATE`] |
//! | `/scene` | `foxglove.SceneUpdate` (planned ghost, simulated arm, tip paths) | [`GEOMETRY_RATE`] |
//!
//! The scenario file and the run summary are MCAP metadata records `scenario` and `summary`.
//!
//! A run's file is streamed ([`Stream`]): the simulation hands each control step to a writer
//! thread while it runs, so writing overlaps simulating; what is known only at the end (the
//! simulated tip path, the summary) is written last. Messages are in log-time order but for
//! the tip paths (log time 0, written at the end). [`write()`] gives the same bytes from a
//! finished record.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use serde::Serialize;
use serde_json::json;

use crate::model::Arm;
use crate::output::PendingFile;
use crate::plan::Trajectory;
use crate::record::Recording;
use crate::scenario::Scenario;
use crate::simulate::{Observer, SimRecord};

/// zstd level of the chunks: 1 is the fastest and, on these digit-heavy JSON messages, also
/// smaller than the default 3 (P3: 4.27 MB against 4.45 MB).
const ZSTD_LEVEL: u32 = 1;

/// Rate of the geometry topics (`/tf`, `/scene`), Hz.
pub const GEOMETRY_RATE: f64 = 25.0;

const JOINT_STATES: &str = r#"{"title":"armcheck.JointStates","type":"object","properties":{"joints":{"type":"array","items":{"type":"string"},"description":"joint names, in the order of every array"},"t":{"type":"number","description":"simulation time, s"},"position":{"type":"array","items":{"type":"number"},"description":"rad"},"velocity":{"type":"array","items":{"type":"number"},"description":"rad/s"},"acceleration":{"type":"array","items":{"type":"number"},"description":"rad/s^2"}},"required":["joints","t","position","velocity","acceleration"]}"#;
const JOINT_TORQUES: &str = r#"{"title":"armcheck.JointTorques","type":"object","properties":{"joints":{"type":"array","items":{"type":"string"},"description":"joint names, in the order of every array"},"t":{"type":"number"},"feedforward":{"type":"array","items":{"type":"number"},"description":"N m, inverse dynamics of the plan"},"commanded":{"type":"array","items":{"type":"number"},"description":"N m, controller output"},"applied":{"type":"array","items":{"type":"number"},"description":"N m, after saturation"},"saturated":{"type":"array","items":{"type":"boolean"},"description":"per joint: the actuator clamped the command"}},"required":["joints","t","feedforward","commanded","applied","saturated"]}"#;
const TRACKING_ERROR: &str = r#"{"title":"armcheck.TrackingError","type":"object","properties":{"joints":{"type":"array","items":{"type":"string"},"description":"joint names, in the order of every array"},"t":{"type":"number"},"error":{"type":"array","items":{"type":"number"},"description":"planned - simulated position, rad"}},"required":["joints","t","error"]}"#;
const LIMITS: &str = r#"{"title":"armcheck.Limits","type":"object","properties":{"velocity":{"type":["array","null"]},"acceleration":{"type":["array","null"]},"jerk":{"type":["array","null"]},"torque":{"type":["array","null"]}},"required":["velocity","acceleration","jerk","torque"]}"#;
const KNOT: &str = r#"{"title":"armcheck.Knot","type":"object","properties":{"index":{"type":"integer"},"t":{"type":"number"},"virtual":{"type":"boolean"},"position":{"type":"array","items":{"type":"number"}}},"required":["index","t","virtual","position"]}"#;
const FRAME_TRANSFORMS: &str = r#"{"title":"foxglove.FrameTransforms","type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}}"#;
const SCENE_UPDATE: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{"deletions":{"type":"array"},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"arrows":{"type":"array"},"cubes":{"type":"array"},"spheres":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array"},"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

/// A flat JSON object written straight into a buffer (the per-step messages are the bulk of a
/// recording; building `serde_json::Value`s for them costs more than the simulation).
struct JsonObject<'b> {
    buf: &'b mut Vec<u8>,
}

impl<'b> JsonObject<'b> {
    fn new(buf: &'b mut Vec<u8>, t: f64) -> Self {
        buf.extend_from_slice(b"{\"t\":");
        number(buf, t);
        Self { buf }
    }

    fn array(&mut self, key: &str, values: &[f64]) {
        self.key(key);
        self.buf.push(b'[');
        for (i, &v) in values.iter().enumerate() {
            if i > 0 {
                self.buf.push(b',');
            }
            number(self.buf, v);
        }
        self.buf.push(b']');
    }

    fn booleans(&mut self, key: &str, values: &[bool]) {
        self.key(key);
        self.buf.push(b'[');
        for (i, &v) in values.iter().enumerate() {
            if i > 0 {
                self.buf.push(b',');
            }
            self.buf
                .extend_from_slice(if v { b"true" } else { b"false" });
        }
        self.buf.push(b']');
    }

    /// A ready-made `"key":value` member.
    fn member(&mut self, member: &[u8]) {
        self.buf.push(b',');
        self.buf.extend_from_slice(member);
    }

    fn key(&mut self, key: &str) {
        self.buf.extend_from_slice(b",\"");
        self.buf.extend_from_slice(key.as_bytes());
        self.buf.extend_from_slice(b"\":");
    }

    fn finish(self) {
        self.buf.push(b'}');
    }
}

/// Writes `x` as a JSON number in the shortest form that parses back to the same f64 (`null`
/// if not finite): recordings are lossless. Without going through `core::fmt`: this is the hot
/// loop of a recording (P3: over a million numbers).
fn number(buf: &mut Vec<u8>, x: f64) {
    if !x.is_finite() {
        buf.extend_from_slice(b"null");
        return;
    }
    let mut r = ryu::Buffer::new();
    let text = r.format_finite(x);
    buf.extend_from_slice(text.strip_suffix(".0").unwrap_or(text).as_bytes());
}

fn nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// Control steps sent to the writer thread at a time.
const BATCH: usize = 512;

/// The values of the control steps `k`, `k + 1`, ... of a run, copied out of its record for
/// the writer: per step the time and [`field::COUNT`] per-joint arrays, in
/// the order planned q, q̇, q̈; simulated q, q̇, q̈; feedforward, commanded, applied torque;
/// tracking error.
#[derive(Debug, Default)]
struct Steps {
    n: usize,
    time: Vec<f64>,
    values: Vec<f64>,
}

/// Where each per-joint array of a step is in [`Steps`] (q̇ and q̈ follow q).
mod field {
    pub const PLANNED: usize = 0;
    pub const SIMULATED: usize = 3;
    pub const FEEDFORWARD: usize = 6;
    pub const COMMANDED: usize = 7;
    pub const APPLIED: usize = 8;
    pub const ERROR: usize = 9;
    pub const COUNT: usize = 10;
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
        for s in [&sim.planned, &sim.simulated] {
            self.values.extend(s.iter().map(|j| j.position[k]));
            self.values.extend(s.iter().map(|j| j.velocity[k]));
            self.values.extend(s.iter().map(|j| j.acceleration[k]));
        }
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
/// order, [`finish`](Self::finish) the tip paths, the metadata and the summary section.
struct McapWriter<W: Write + Seek> {
    out: mcap::Writer<W>,
    channels: Channels,
    sequence: u32,
    buf: Vec<u8>,
    arm: Arm,
    reach: f64,
    /// Every how many control steps the geometry topics get a message.
    decimate: usize,
    /// The steps written so far.
    written: usize,
    /// The last step written (time, planned and simulated angles), if it had no geometry yet.
    pending_geometry: Option<(f64, Vec<f64>, Vec<f64>)>,
    /// The tip paths, planned and simulated, at the geometry rate.
    tip_paths: [Vec<[f64; 2]>; 2],
    /// The knots not yet written (time, message), each written before the first step at or
    /// after its time.
    knots: VecDeque<(f64, Vec<u8>)>,
    /// The `/limits` message, written at the start and again at the end: a line over the run.
    limits: Vec<u8>,
    /// The latest log time written (s).
    last_time: f64,
    /// `"joints":["j1",...]`, in every per-step message.
    joints: Vec<u8>,
    /// Per joint, whether its actuator saturated at the step being written.
    saturated: Vec<bool>,
}

struct Channels {
    planned: u16,
    simulated: u16,
    torque: u16,
    error: u16,
    limits: u16,
    knots: u16,
    tf: u16,
    scene: u16,
}

impl<W: Write + Seek> McapWriter<W> {
    fn new(w: W, scenario: &Scenario, traj: &Trajectory<f64>) -> anyhow::Result<Self> {
        let mut out = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(4 << 20))
            .profile("")
            .library(concat!("armcheck ", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        let none = BTreeMap::new();
        let mut channel = |topic: &str, name: &str, schema: &str| -> mcap::McapResult<u16> {
            let id = out.add_schema(name, "jsonschema", schema.as_bytes())?;
            out.add_channel(id, topic, "json", &none)
        };
        let channels = Channels {
            planned: channel("/planned/state", "armcheck.JointStates", JOINT_STATES)?,
            simulated: channel("/simulated/state", "armcheck.JointStates", JOINT_STATES)?,
            torque: channel("/torque", "armcheck.JointTorques", JOINT_TORQUES)?,
            error: channel("/tracking_error", "armcheck.TrackingError", TRACKING_ERROR)?,
            limits: channel("/limits", "armcheck.Limits", LIMITS)?,
            knots: channel("/knots", "armcheck.Knot", KNOT)?,
            tf: channel("/tf", "foxglove.FrameTransforms", FRAME_TRANSFORMS)?,
            scene: channel("/scene", "foxglove.SceneUpdate", SCENE_UPDATE)?,
        };
        let l = &scenario.limits;
        let limits = serde_json::to_vec(
            &json!({"velocity": l.velocity, "acceleration": l.acceleration, "jerk": l.jerk, "torque": l.torque}),
        )?;
        let arm = scenario.arm.clone();
        let reach = arm.links.iter().map(|l| l.length).sum();
        let names: Vec<String> = (1..=arm.num_joints()).map(|j| format!("j{j}")).collect();
        let joints = format!("\"joints\":{}", serde_json::to_string(&names)?).into_bytes();
        let mut w = Self {
            saturated: vec![false; arm.num_joints()],
            joints,
            out,
            channels,
            sequence: 0,
            buf: Vec::with_capacity(512),
            arm,
            reach,
            decimate: ((1.0 / GEOMETRY_RATE) * scenario.sim.control_rate)
                .round()
                .max(1.0) as usize,
            written: 0,
            pending_geometry: None,
            tip_paths: [Vec::new(), Vec::new()],
            knots: VecDeque::new(),
            limits,
            last_time: 0.0,
        };
        w.buf.clone_from(&w.limits);
        w.emit(w.channels.limits, 0.0)?;
        let knot_times = traj.knot_times();
        for (k, &t) in knot_times.iter().enumerate() {
            let position: Vec<f64> = (0..traj.num_joints())
                .map(|j| traj.joint(j).knot_positions()[k])
                .collect();
            let is_virtual = k == 1 || k + 2 == knot_times.len();
            let message = serde_json::to_vec(
                &json!({"index": k, "t": t, "virtual": is_virtual, "position": position}),
            )?;
            w.knots.push_back((t, message));
        }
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

    /// Writes the messages of the next control steps.
    fn steps(&mut self, steps: &Steps) -> anyhow::Result<()> {
        for i in 0..steps.len() {
            let t = steps.time[i];
            self.knots_until(Some(t))?;
            for (channel, first) in [
                (self.channels.planned, field::PLANNED),
                (self.channels.simulated, field::SIMULATED),
            ] {
                self.buf.clear();
                let mut m = JsonObject::new(&mut self.buf, t);
                m.member(&self.joints);
                m.array("position", steps.field(i, first));
                m.array("velocity", steps.field(i, first + 1));
                m.array("acceleration", steps.field(i, first + 2));
                m.finish();
                self.emit(channel, t)?;
            }
            // A joint saturated where the actuator's torque is not the commanded one.
            let (commanded, applied) = (
                steps.field(i, field::COMMANDED),
                steps.field(i, field::APPLIED),
            );
            for (s, (c, a)) in self.saturated.iter_mut().zip(commanded.iter().zip(applied)) {
                *s = c != a;
            }
            self.buf.clear();
            let mut m = JsonObject::new(&mut self.buf, t);
            m.member(&self.joints);
            for (f, key) in [
                (field::FEEDFORWARD, "feedforward"),
                (field::COMMANDED, "commanded"),
                (field::APPLIED, "applied"),
            ] {
                m.array(key, steps.field(i, f));
            }
            m.booleans("saturated", &self.saturated);
            m.finish();
            self.emit(self.channels.torque, t)?;
            self.buf.clear();
            let mut m = JsonObject::new(&mut self.buf, t);
            m.member(&self.joints);
            m.array("error", steps.field(i, field::ERROR));
            m.finish();
            self.emit(self.channels.error, t)?;
            let q_plan = steps.field(i, field::PLANNED);
            let q_sim = steps.field(i, field::SIMULATED);
            if self.written.is_multiple_of(self.decimate) {
                self.tip_paths[0].push(self.arm.tip_position(q_plan));
                self.tip_paths[1].push(self.arm.tip_position(q_sim));
                self.geometry(t, q_plan, q_sim)?;
                self.pending_geometry = None;
            } else {
                self.pending_geometry = Some((t, q_plan.to_vec(), q_sim.to_vec()));
            }
            self.written += 1;
        }
        Ok(())
    }

    /// The `/tf` and `/scene` messages of one instant.
    fn geometry(&mut self, t: f64, q_plan: &[f64], q_sim: &[f64]) -> anyhow::Result<()> {
        self.buf.clear();
        serde_json::to_writer(
            &mut self.buf,
            &frame_transforms(&self.arm, t, q_plan, q_sim),
        )?;
        self.emit(self.channels.tf, t)?;
        self.buf.clear();
        serde_json::to_writer(
            &mut self.buf,
            &scene_update(&self.arm, self.reach, t, q_plan, q_sim),
        )?;
        self.emit(self.channels.scene, t)?;
        Ok(())
    }

    /// Writes the last geometry, the tip paths (at t = 0, shown for the whole run), the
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
        let paths = tip_paths(self.reach, &self.tip_paths[0], &self.tip_paths[1]);
        serde_json::to_writer(&mut self.buf, &paths)?;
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
    pub fn start(path: &Path, scenario: &Scenario, traj: &Trajectory<f64>) -> Self {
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

#[derive(Serialize)]
struct Time {
    sec: u64,
    nsec: u64,
}

#[derive(Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Pose {
    position: Vec3,
    orientation: Quat,
}

#[derive(Serialize, Clone, Copy)]
struct Rgba {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

/// `foxglove.FrameTransform`.
#[derive(Serialize)]
struct FrameTransform {
    timestamp: Time,
    parent_frame_id: String,
    child_frame_id: String,
    translation: Vec3,
    rotation: Quat,
}

/// `foxglove.FrameTransforms`.
#[derive(Serialize)]
struct FrameTransforms {
    transforms: Vec<FrameTransform>,
}

/// `foxglove.SpherePrimitive`.
#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Vec3,
    color: Rgba,
}

/// `foxglove.LinePrimitive` (type 0: line strip).
#[derive(Serialize)]
struct Line {
    r#type: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Vec3>,
    color: Rgba,
    colors: [Rgba; 0],
    indices: [u32; 0],
}

/// `foxglove.SceneEntity`: every array field present, as Foxglove requires.
#[derive(Serialize)]
struct Entity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [(); 0],
    arrows: [(); 0],
    cubes: [(); 0],
    spheres: Vec<Sphere>,
    cylinders: [(); 0],
    lines: Vec<Line>,
    triangles: [(); 0],
    texts: [(); 0],
    models: [(); 0],
}

/// `foxglove.SceneUpdate`.
#[derive(Serialize)]
struct SceneUpdate {
    deletions: [(); 0],
    entities: Vec<Entity>,
}

fn time(t: f64) -> Time {
    let ns = nanos(t);
    Time {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}

fn vec3(p: [f64; 2]) -> Vec3 {
    Vec3 {
        x: p[0],
        y: p[1],
        z: 0.0,
    }
}

fn pose(p: [f64; 2]) -> Pose {
    Pose {
        position: vec3(p),
        orientation: Quat {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    }
}

/// Each link's frame relative to its parent, for the planned ("plan/") and simulated ("sim/")
/// arms; the arm's base is the frame "base".
fn frame_transforms(arm: &Arm, t: f64, q_plan: &[f64], q_sim: &[f64]) -> FrameTransforms {
    let mut transforms = Vec::new();
    for (prefix, q) in [("plan", q_plan), ("sim", q_sim)] {
        for (i, qi) in q.iter().enumerate() {
            let parent = if i == 0 {
                "base".to_string()
            } else {
                format!("{prefix}/link{i}")
            };
            let x = if i == 0 { 0.0 } else { arm.links[i - 1].length };
            let half = qi / 2.0;
            transforms.push(FrameTransform {
                timestamp: time(t),
                parent_frame_id: parent,
                child_frame_id: format!("{prefix}/link{}", i + 1),
                translation: Vec3 { x, y: 0.0, z: 0.0 },
                rotation: Quat {
                    x: 0.0,
                    y: 0.0,
                    z: half.sin(),
                    w: half.cos(),
                },
            });
        }
    }
    FrameTransforms { transforms }
}

/// Line strips and joint spheres of the planned ghost and simulated arm, in the base frame.
fn scene_update(arm: &Arm, reach: f64, t: f64, q_plan: &[f64], q_sim: &[f64]) -> SceneUpdate {
    let radius = 0.03 * reach;
    let arm_entity = |id: &'static str, q: &[f64], color: Rgba| {
        let joints = arm.joint_positions(q);
        let spheres = joints
            .iter()
            .map(|&p| Sphere {
                pose: pose(p),
                size: Vec3 {
                    x: radius,
                    y: radius,
                    z: radius,
                },
                color,
            })
            .collect();
        entity(t, id, spheres, vec![line(&joints, 0.01 * reach, color)])
    };
    SceneUpdate {
        deletions: [],
        entities: vec![
            arm_entity("planned", q_plan, PLANNED_COLOR),
            arm_entity("simulated", q_sim, SIMULATED_COLOR),
        ],
    }
}

/// The tip paths of the planned and simulated arm over the whole run, once (lifetime forever).
fn tip_paths(reach: f64, planned: &[[f64; 2]], simulated: &[[f64; 2]]) -> SceneUpdate {
    let path =
        |id, points, color| entity(0.0, id, vec![], vec![line(points, 0.004 * reach, color)]);
    SceneUpdate {
        deletions: [],
        entities: vec![
            path("planned_tip_path", planned, PLANNED_COLOR),
            path("simulated_tip_path", simulated, SIMULATED_COLOR),
        ],
    }
}

const PLANNED_COLOR: Rgba = Rgba {
    r: 0.6,
    g: 0.6,
    b: 0.6,
    a: 0.5,
};
const SIMULATED_COLOR: Rgba = Rgba {
    r: 0.1,
    g: 0.45,
    b: 0.9,
    a: 1.0,
};

fn line(points: &[[f64; 2]], thickness: f64, color: Rgba) -> Line {
    Line {
        r#type: 0,
        pose: pose([0.0, 0.0]),
        thickness,
        scale_invariant: false,
        points: points.iter().map(|&p| vec3(p)).collect(),
        color,
        colors: [],
        indices: [],
    }
}

/// A scene entity in the base frame.
fn entity(t: f64, id: &'static str, spheres: Vec<Sphere>, lines: Vec<Line>) -> Entity {
    Entity {
        timestamp: time(t),
        frame_id: "base",
        id,
        lifetime: Time { sec: 0, nsec: 0 },
        frame_locked: false,
        metadata: [],
        arrows: [],
        cubes: [],
        spheres,
        cylinders: [],
        lines,
        triangles: [],
        texts: [],
        models: [],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn text(x: f64) -> String {
        let mut buf = Vec::new();
        number(&mut buf, x);
        String::from_utf8(buf).expect("ASCII")
    }

    #[test]
    fn numbers_are_shortest_json() {
        assert_eq!(text(0.0), "0");
        assert_eq!(text(-1e-12), "-1e-12");
        assert_eq!(text(1.5), "1.5");
        assert_eq!(text(-0.000_123), "-0.000123");
        assert_eq!(text(12.0), "12");
        assert_eq!(text(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(text(f64::NAN), "null");
        assert_eq!(text(1e300), "1e300");
    }

    proptest! {
        /// The text is a JSON number that parses back to exactly the same f64.
        #[test]
        fn numbers_round_trip(bits in any::<u64>()) {
            let x = f64::from_bits(bits);
            let s = text(x);
            if !x.is_finite() {
                prop_assert_eq!(s, "null");
            } else {
                let parsed: f64 = serde_json::from_str(&s).expect("JSON number");
                prop_assert_eq!(parsed.to_bits(), (x + 0.0).to_bits(), "{}", s);
            }
        }
    }
}
