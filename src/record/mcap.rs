//! The MCAP recording of a run, for Foxglove: JSON messages with JSON Schemas in zstd chunks,
//! log time = simulation time.
//!
//! | topic | schema | rate |
//! |---|---|---|
//! | `/planned/state` | `armcheck.JointStates` | every control step |
//! | `/simulated/state` | `armcheck.JointStates` | every control step |
//! | `/torque` | `armcheck.JointTorques` (feedforward, commanded, applied) | every control step |
//! | `/tracking_error` | `armcheck.TrackingError` | every control step |
//! | `/limits` | `armcheck.Limits` | once, at t = 0 |
//! | `/knots` | `armcheck.Knot` | once per knot, at its time |
//! | `/tf` | `foxglove.FrameTransforms` | [`GEOMETRY_RATE`] |
//! | `/scene` | `foxglove.SceneUpdate` (planned ghost, simulated arm, tip paths) | [`GEOMETRY_RATE`] |
//!
//! The scenario file and the run summary are MCAP metadata records `scenario` and `summary`.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use serde::Serialize;
use serde_json::json;

use crate::record::Recording;
use crate::simulate::simulation::JointSeries;

/// zstd level of the chunks: 1 is the fastest and, on these digit-heavy JSON messages, also
/// smaller than the default 3 (P3: 4.27 MB against 4.45 MB).
const ZSTD_LEVEL: u32 = 1;

/// Rate of the geometry topics (`/tf`, `/scene`), Hz.
pub const GEOMETRY_RATE: f64 = 25.0;

const JOINT_STATES: &str = r#"{"title":"armcheck.JointStates","type":"object","properties":{"t":{"type":"number","description":"simulation time, s"},"position":{"type":"array","items":{"type":"number"},"description":"rad"},"velocity":{"type":"array","items":{"type":"number"},"description":"rad/s"},"acceleration":{"type":"array","items":{"type":"number"},"description":"rad/s^2"}},"required":["t","position","velocity","acceleration"]}"#;
const JOINT_TORQUES: &str = r#"{"title":"armcheck.JointTorques","type":"object","properties":{"t":{"type":"number"},"feedforward":{"type":"array","items":{"type":"number"},"description":"N m, inverse dynamics of the plan"},"commanded":{"type":"array","items":{"type":"number"},"description":"N m, controller output"},"applied":{"type":"array","items":{"type":"number"},"description":"N m, after saturation"},"saturated":{"type":"boolean"}},"required":["t","feedforward","commanded","applied","saturated"]}"#;
const TRACKING_ERROR: &str = r#"{"title":"armcheck.TrackingError","type":"object","properties":{"t":{"type":"number"},"error":{"type":"array","items":{"type":"number"},"description":"planned - simulated position, rad"}},"required":["t","error"]}"#;
const LIMITS: &str = r#"{"title":"armcheck.Limits","type":"object","properties":{"velocity":{"type":["array","null"]},"acceleration":{"type":["array","null"]},"jerk":{"type":["array","null"]},"torque":{"type":["array","null"]}},"required":["velocity","acceleration","jerk","torque"]}"#;
const KNOT: &str = r#"{"title":"armcheck.Knot","type":"object","properties":{"index":{"type":"integer"},"t":{"type":"number"},"virtual":{"type":"boolean"},"position":{"type":"array","items":{"type":"number"}}},"required":["index","t","virtual","position"]}"#;
const FRAME_TRANSFORMS: &str = r#"{"title":"foxglove.FrameTransforms","type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}}"#;
const SCENE_UPDATE: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{"deletions":{"type":"array"},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"arrows":{"type":"array"},"cubes":{"type":"array"},"spheres":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array"},"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

/// Decimal places recorded (values are rounded to these): 1e-10 rad, 1e-5 rad/s,
/// 1e-3 rad/s², 1e-3 N m, 1e-11 rad of tracking error, 1 ns of time. Far below every
/// tolerance (the tracking error recomputed from the recorded angles is exact to 2e-10 rad),
/// and what keeps a 27 s run at 1 kHz within a few MB: full-precision digits do not compress.
const POSITION_DECIMALS: u32 = 10;
const VELOCITY_DECIMALS: u32 = 5;
const ACCELERATION_DECIMALS: u32 = 3;
const TORQUE_DECIMALS: u32 = 3;
const ERROR_DECIMALS: u32 = 11;
const TIME_DECIMALS: u32 = 9;

/// A flat JSON object written straight into a buffer (the per-step messages are the bulk of a
/// recording; building `serde_json::Value`s for them costs more than the simulation).
struct JsonObject<'b> {
    buf: &'b mut Vec<u8>,
}

impl<'b> JsonObject<'b> {
    fn new(buf: &'b mut Vec<u8>, t: f64) -> Self {
        buf.extend_from_slice(b"{\"t\":");
        number(buf, t, TIME_DECIMALS);
        Self { buf }
    }

    fn array(&mut self, key: &str, values: impl Iterator<Item = f64>, decimals: u32) {
        self.key(key);
        self.buf.push(b'[');
        for (i, v) in values.enumerate() {
            if i > 0 {
                self.buf.push(b',');
            }
            number(self.buf, v, decimals);
        }
        self.buf.push(b']');
    }

    fn boolean(&mut self, key: &str, value: bool) {
        self.key(key);
        self.buf
            .extend_from_slice(if value { b"true" } else { b"false" });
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

/// Writes `x` rounded to `decimals` places as a JSON number (null if not finite), without
/// going through `core::fmt` (this is the hot loop of a recording).
fn number(buf: &mut Vec<u8>, x: f64, decimals: u32) {
    if !x.is_finite() {
        buf.extend_from_slice(b"null");
        return;
    }
    let scaled = (x * 10f64.powi(decimals as i32)).round();
    if scaled.abs() >= 9.0e15 {
        buf.extend_from_slice(format!("{x}").as_bytes());
        return;
    }
    let scaled = scaled as i64;
    if scaled < 0 {
        buf.push(b'-');
    }
    let pow = 10u64.pow(decimals);
    let (int, mut frac) = (scaled.unsigned_abs() / pow, scaled.unsigned_abs() % pow);
    push_digits(buf, int, 0);
    if frac > 0 {
        let mut width = decimals;
        while frac % 10 == 0 {
            frac /= 10;
            width -= 1;
        }
        buf.push(b'.');
        push_digits(buf, frac, width);
    }
}

/// Decimal digits of `v`, left-padded with zeros to `width`.
fn push_digits(buf: &mut Vec<u8>, mut v: u64, width: u32) {
    let mut digits = [0u8; 20];
    let mut n = 0;
    while v > 0 || n == 0 {
        digits[n] = b'0' + (v % 10) as u8;
        v /= 10;
        n += 1;
    }
    for _ in n..width as usize {
        buf.push(b'0');
    }
    buf.extend(digits[..n].iter().rev());
}

fn nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// Writes the MCAP recording of `rec` to `w` and gives `w` back.
pub fn write<W: Write + Seek>(rec: &Recording, w: W) -> anyhow::Result<W> {
    let mut out = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .compression_level(ZSTD_LEVEL)
        .compression_threads(0)
        .chunk_size(Some(4 << 20))
        .profile("")
        .library(concat!("armcheck ", env!("CARGO_PKG_VERSION")))
        .create(w)?;
    let none = BTreeMap::new();
    let channel = |out: &mut mcap::Writer<W>,
                   topic: &str,
                   name: &str,
                   schema: &str|
     -> mcap::McapResult<u16> {
        let id = out.add_schema(name, "jsonschema", schema.as_bytes())?;
        out.add_channel(id, topic, "json", &none)
    };
    let planned = channel(
        &mut out,
        "/planned/state",
        "armcheck.JointStates",
        JOINT_STATES,
    )?;
    let simulated = channel(
        &mut out,
        "/simulated/state",
        "armcheck.JointStates",
        JOINT_STATES,
    )?;
    let torque = channel(&mut out, "/torque", "armcheck.JointTorques", JOINT_TORQUES)?;
    let error = channel(
        &mut out,
        "/tracking_error",
        "armcheck.TrackingError",
        TRACKING_ERROR,
    )?;
    let limits = channel(&mut out, "/limits", "armcheck.Limits", LIMITS)?;
    let knots = channel(&mut out, "/knots", "armcheck.Knot", KNOT)?;
    let tf = channel(
        &mut out,
        "/tf",
        "foxglove.FrameTransforms",
        FRAME_TRANSFORMS,
    )?;
    let scene = channel(&mut out, "/scene", "foxglove.SceneUpdate", SCENE_UPDATE)?;

    let mut sequence = 0u32;
    let mut buf = Vec::with_capacity(512);
    let mut emit =
        |out: &mut mcap::Writer<W>, channel_id: u16, t: f64, buf: &[u8]| -> mcap::McapResult<()> {
            sequence += 1;
            let header = MessageHeader {
                channel_id,
                sequence,
                log_time: nanos(t),
                publish_time: nanos(t),
            };
            out.write_to_known_channel(&header, buf)
        };
    let l = &rec.scenario.limits;
    serde_json::to_writer(
        &mut buf,
        &json!({"velocity": l.velocity, "acceleration": l.acceleration, "jerk": l.jerk, "torque": l.torque}),
    )?;
    emit(&mut out, limits, 0.0, &buf)?;
    for (k, &t) in rec.knot_times.iter().enumerate() {
        buf.clear();
        let position: Vec<f64> = rec.knot_positions.iter().map(|j| j[k]).collect();
        serde_json::to_writer(
            &mut buf,
            &json!({"index": k, "t": t, "virtual": rec.is_virtual(k), "position": position}),
        )?;
        emit(&mut out, knots, t, &buf)?;
    }

    let sim = &rec.sim;
    let decimate = ((1.0 / GEOMETRY_RATE) * rec.control_rate).round().max(1.0) as usize;
    buf.clear();
    serde_json::to_writer(&mut buf, &tip_paths(rec, decimate))?;
    emit(&mut out, scene, 0.0, &buf)?;
    for (k, &t) in sim.time.iter().enumerate() {
        for (channel, s) in [(planned, &sim.planned), (simulated, &sim.simulated)] {
            buf.clear();
            let mut m = JsonObject::new(&mut buf, t);
            m.array(
                "position",
                s.iter().map(|j| j.position[k]),
                POSITION_DECIMALS,
            );
            m.array(
                "velocity",
                s.iter().map(|j| j.velocity[k]),
                VELOCITY_DECIMALS,
            );
            m.array(
                "acceleration",
                s.iter().map(|j| j.acceleration[k]),
                ACCELERATION_DECIMALS,
            );
            m.finish();
            emit(&mut out, channel, t, &buf)?;
        }
        buf.clear();
        let mut m = JsonObject::new(&mut buf, t);
        for (key, series) in [
            ("feedforward", &sim.feedforward),
            ("commanded", &sim.commanded),
            ("applied", &sim.applied),
        ] {
            m.array(key, series.iter().map(|j| j[k]), TORQUE_DECIMALS);
        }
        m.boolean("saturated", sim.saturated[k]);
        m.finish();
        emit(&mut out, torque, t, &buf)?;
        buf.clear();
        let mut m = JsonObject::new(&mut buf, t);
        m.array("error", sim.error.iter().map(|j| j[k]), ERROR_DECIMALS);
        m.finish();
        emit(&mut out, error, t, &buf)?;
        if k % decimate == 0 || k + 1 == sim.time.len() {
            let q_plan: Vec<f64> = sim.planned.iter().map(|j| j.position[k]).collect();
            let q_sim: Vec<f64> = sim.simulated.iter().map(|j| j.position[k]).collect();
            buf.clear();
            serde_json::to_writer(&mut buf, &frame_transforms(rec, t, &q_plan, &q_sim))?;
            emit(&mut out, tf, t, &buf)?;
            buf.clear();
            serde_json::to_writer(&mut buf, &scene_update(rec, t, &q_plan, &q_sim))?;
            emit(&mut out, scene, t, &buf)?;
        }
    }
    let mut scenario = BTreeMap::new();
    scenario.insert("name".to_string(), rec.scenario.name.clone());
    scenario.insert("file".to_string(), rec.source_path.clone());
    scenario.insert("toml".to_string(), rec.source_text.clone());
    out.write_metadata(&Metadata {
        name: "scenario".into(),
        metadata: scenario,
    })?;
    let mut summary = BTreeMap::new();
    summary.insert("json".to_string(), rec.summary_json.clone());
    summary.insert("total_time".to_string(), format!("{}", rec.total_time));
    summary.insert("status".to_string(), rec.status.to_string());
    summary.insert("passed".to_string(), rec.passed.to_string());
    out.write_metadata(&Metadata {
        name: "summary".into(),
        metadata: summary,
    })?;
    out.finish()?;
    Ok(out.into_inner())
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
fn frame_transforms(rec: &Recording, t: f64, q_plan: &[f64], q_sim: &[f64]) -> FrameTransforms {
    let mut transforms = Vec::new();
    for (prefix, q) in [("plan", q_plan), ("sim", q_sim)] {
        for (i, qi) in q.iter().enumerate() {
            let parent = if i == 0 {
                "base".to_string()
            } else {
                format!("{prefix}/link{i}")
            };
            let x = if i == 0 {
                0.0
            } else {
                rec.scenario.arm.links[i - 1].length
            };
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
fn scene_update(rec: &Recording, t: f64, q_plan: &[f64], q_sim: &[f64]) -> SceneUpdate {
    let arm = &rec.scenario.arm;
    let radius = 0.03 * rec.reach;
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
        entity(t, id, spheres, vec![line(&joints, 0.01 * rec.reach, color)])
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
fn tip_paths(rec: &Recording, decimate: usize) -> SceneUpdate {
    let arm = &rec.scenario.arm;
    let path = |series: &[JointSeries]| -> Vec<[f64; 2]> {
        (0..rec.sim.time.len())
            .step_by(decimate)
            .map(|k| arm.tip_position(&series.iter().map(|j| j.position[k]).collect::<Vec<_>>()))
            .collect()
    };
    SceneUpdate {
        deletions: [],
        entities: vec![
            entity(
                0.0,
                "planned_tip_path",
                vec![],
                vec![line(
                    &path(&rec.sim.planned),
                    0.004 * rec.reach,
                    PLANNED_COLOR,
                )],
            ),
            entity(
                0.0,
                "simulated_tip_path",
                vec![],
                vec![line(
                    &path(&rec.sim.simulated),
                    0.004 * rec.reach,
                    SIMULATED_COLOR,
                )],
            ),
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
