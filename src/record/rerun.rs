//! The Rerun recording of a run (rerun 0.36, `.rrd`), on the timeline `sim_time`:
//!
//! | entity | content |
//! |---|---|
//! | `/arm/planned`, `/arm/simulated` | the arm (links as a line strip, joints as points), [`GEOMETRY_RATE`] |
//! | `/arm/planned_tip_path`, `/arm/simulated_tip_path` | the tip paths, static |
//! | `/position/jN/{planned,simulated}` | joint angle (rad), every control step |
//! | `/position/jN/{knots,virtual_knots}` | the spline's knots, marked on the time axis |
//! | `/velocity/jN/{planned,simulated,upper_limit,lower_limit}` | rad/s |
//! | `/acceleration/jN/{planned,simulated,upper_limit,lower_limit}` | rad/s² |
//! | `/jerk/jN/{planned,upper_limit,lower_limit}` | rad/s³ |
//! | `/torque/jN/{feedforward,commanded,applied,upper_limit,lower_limit}` | N m |
//! | `/tracking_error/jN` | planned - simulated angle (rad) |
//! | `/scenario`, `/summary` | the scenario file and the run summary, as text documents |
//!
//! Series are sent as columns (`send_columns`) at [`SERIES_RATE`], styled statically, and the
//! file carries a blueprint: the 3D arm beside the time-series panels.

use std::path::Path;

use rerun::blueprint::{
    Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TextDocumentView, TimeSeriesView,
    Vertical,
};
use rerun::{
    Color, LineStrips3D, Points3D, Scalars, SeriesLines, SeriesPoints, TextDocument, TimeColumn,
};

use crate::record::Recording;
use crate::record::mcap::GEOMETRY_RATE;

/// Rate of the time series in the `.rrd` (Hz): smooth plots at a fraction of the size; the
/// MCAP file has every control step.
pub const SERIES_RATE: f64 = 200.0;

/// The planned arm: a translucent grey ghost around the simulated one.
const GHOST: Color = Color(rerun::datatypes::Rgba32(0x9696964c));
const SIMULATED: Color = Color(rerun::datatypes::Rgba32(0x1973e6ff));
const LIMIT: Color = Color(rerun::datatypes::Rgba32(0xdc3232ff));
const COMMANDED: Color = Color(rerun::datatypes::Rgba32(0xf09614ff));
const KNOT: Color = Color(rerun::datatypes::Rgba32(0x28a03cff));

/// The recording id of a run: the scenario's name and a hash of everything its results
/// depend on (armcheck's version and the scenario file's text). Two different runs never
/// share one, so a viewer shows them side by side; a rerun of the same inputs, which gives
/// the same results, has the same id.
pub fn recording_id(rec: &Recording) -> String {
    // FNV-1a (64 bit): stable across Rust versions and platforms, unlike std's hasher.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for part in [env!("CARGO_PKG_VERSION"), "\0", rec.source_text.as_str()] {
        for b in part.bytes() {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("armcheck-{}-{hash:016x}", rec.scenario.name)
}

/// Writes the `.rrd` of `rec` to `path`.
pub fn write(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let stream = rerun::RecordingStreamBuilder::new("armcheck")
        .recording_id(recording_id(rec))
        .recording_name(rec.scenario.name.clone())
        .recording_started(rerun::components::Timestamp::now())
        // Setting the id switches the properties (name, start time) off: back on.
        .send_properties(true)
        // A recording is a product of the run: write it even if RERUN=off is set.
        .enabled(true)
        .save(path)?;
    let sim = rec.sim;
    // Series at SERIES_RATE (every control step is in the MCAP file).
    let every = (rec.control_rate / SERIES_RATE).round().max(1.0) as usize;
    let rows: Vec<usize> = (0..sim.time.len()).step_by(every).collect();
    let times = || TimeColumn::new_duration_secs("sim_time", rows.iter().map(|&k| sim.time[k]));
    let t_end = sim.time.last().copied().unwrap_or(0.0);

    let series = |entity: String,
                  values: &[f64],
                  name: String,
                  color: Color,
                  width: f32|
     -> anyhow::Result<()> {
        stream.log_static(
            entity.as_str(),
            &SeriesLines::new()
                .with_colors([color])
                .with_names([name])
                .with_widths([width]),
        )?;
        stream.send_columns(
            entity.as_str(),
            [times()],
            Scalars::new(rows.iter().map(|&k| values[k])).columns_of_unit_batches()?,
        )?;
        Ok(())
    };
    // A constant line over the run, named with its value (limits, tolerance bands).
    let level = |entity: String, value: f64, name: String, color: Color| -> anyhow::Result<()> {
        stream.log_static(
            entity.as_str(),
            &SeriesLines::new()
                .with_colors([color])
                .with_names([name])
                .with_widths([1.0]),
        )?;
        let t = TimeColumn::new_duration_secs("sim_time", [0.0, t_end]);
        stream.send_columns(
            entity.as_str(),
            [t],
            Scalars::new([value, value]).columns_of_unit_batches()?,
        )?;
        Ok(())
    };
    let limit = |base: &str, joint: &str, limit: Option<f64>, unit: &str, color: Color| {
        let Some(l) = limit else { return Ok(()) };
        for (suffix, v, word) in [("upper_limit", l, "+"), ("lower_limit", -l, "-")] {
            level(
                format!("{base}/{suffix}"),
                v,
                format!("{joint} limit {word}{} {unit}", crate::format::num(l)),
                color,
            )?;
        }
        anyhow::Ok(())
    };
    let lim = &rec.scenario.limits;
    let bound = rec.scenario.checks.max_tracking_error;
    for (j, name) in rec.joint_names.iter().enumerate() {
        let (p, s) = (&sim.planned[j], &sim.simulated[j]);
        // One colour per joint, in the SVG's order: the simulated series in it, the plan
        // lighter, limits darker; thin plan, thick simulation.
        let [r, g, b] = crate::record::JOINT_RGB[j % crate::record::JOINT_RGB.len()];
        let shade = |f: f32, toward: u8| {
            let mix = |c: u8| (c as f32 + f * (toward as f32 - c as f32)).round() as u8;
            Color::from_rgb(mix(r), mix(g), mix(b))
        };
        let (full, light, dark) = (shade(0.0, 0), shade(0.55, 255), shade(0.45, 0));
        for (quantity, planned, simulated, unit, limits) in [
            ("position", &p.position, Some(&s.position), "rad", None),
            (
                "velocity",
                &p.velocity,
                Some(&s.velocity),
                "rad/s",
                lim.velocity.as_ref(),
            ),
            (
                "acceleration",
                &p.acceleration,
                Some(&s.acceleration),
                "rad/s^2",
                lim.acceleration.as_ref(),
            ),
        ] {
            series(
                format!("/{quantity}/{name}/planned"),
                planned,
                format!("{name} planned"),
                light,
                1.5,
            )?;
            if let Some(sv) = simulated {
                series(
                    format!("/{quantity}/{name}/simulated"),
                    sv,
                    format!("{name} simulated"),
                    full,
                    2.5,
                )?;
            }
            // A sliding joint's quantities are in m, m/s, ... (the panel titles say rad).
            let unit = if rec.scenario.arm.is_prismatic(j) {
                crate::format::prismatic_unit(unit)
            } else {
                unit.to_string()
            };
            limit(
                &format!("/{quantity}/{name}"),
                name,
                limits.map(|v| v[j]),
                &unit,
                dark,
            )?;
        }
        let jerk: Vec<f64> = sim.time.iter().map(|&t| rec.jerk_at(j, t)).collect();
        series(
            format!("/jerk/{name}/planned"),
            &jerk,
            format!("{name} planned"),
            light,
            1.5,
        )?;
        limit(
            &format!("/jerk/{name}"),
            name,
            lim.jerk.as_ref().map(|v| v[j]),
            "rad/s^3",
            dark,
        )?;
        // Torque: what the plan needs, what the controller asks, what the actuator gives (on
        // top, thickest).
        for (entity, values, role, color, width) in [
            (
                "feedforward",
                &sim.feedforward[j],
                "feedforward",
                light,
                1.5,
            ),
            ("commanded", &sim.commanded[j], "commanded", COMMANDED, 1.5),
            ("applied", &sim.applied[j], "applied", full, 3.0),
        ] {
            series(
                format!("/torque/{name}/{entity}"),
                values,
                format!("{name} {role}"),
                color,
                width,
            )?;
        }
        limit(
            &format!("/torque/{name}"),
            name,
            lim.torque.as_ref().map(|v| v[j]),
            "N m",
            dark,
        )?;
        series(
            format!("/tracking_error/{name}/error"),
            &sim.error[j],
            format!("{name} error"),
            full,
            2.0,
        )?;
        // Knots on the time axis: real ones as circles, virtual ones as crosses.
        for (entity, keep, marker) in [("knots", false, "circle"), ("virtual_knots", true, "cross")]
        {
            let idx: Vec<usize> = (0..rec.knot_times.len())
                .filter(|&k| rec.is_virtual(k) == keep)
                .collect();
            let entity = format!("/position/{name}/{entity}");
            stream.log_static(
                entity.as_str(),
                &SeriesPoints::new()
                    .with_colors([dark])
                    .with_names([format!(
                        "{name} {}",
                        entity.rsplit('/').next().unwrap_or("").replace('_', " ")
                    )])
                    .with_markers([marker_of(marker)])
                    .with_marker_sizes([4.0]),
            )?;
            let t =
                TimeColumn::new_duration_secs("sim_time", idx.iter().map(|&k| rec.knot_times[k]));
            stream.send_columns(
                entity.as_str(),
                [t],
                Scalars::new(idx.iter().map(|&k| rec.knot_positions[j][k]))
                    .columns_of_unit_batches()?,
            )?;
        }
    }
    // The tolerance band of the tracking error, and where the actuators saturated.
    for (suffix, v, word) in [("upper_bound", bound, "+"), ("lower_bound", -bound, "-")] {
        level(
            format!("/tracking_error/{suffix}"),
            v,
            format!("tolerance {word}{} rad", crate::format::short(bound)),
            LIMIT,
        )?;
    }
    let saturated: Vec<usize> = (0..sim.time.len()).filter(|&k| sim.saturated[k]).collect();
    if !saturated.is_empty() {
        stream.log_static(
            "/tracking_error/saturated",
            &SeriesPoints::new()
                .with_colors([LIMIT])
                .with_names(["actuator saturated"])
                .with_markers([marker_of("cross")])
                .with_marker_sizes([3.0]),
        )?;
        let t = TimeColumn::new_duration_secs("sim_time", saturated.iter().map(|&k| sim.time[k]));
        stream.send_columns(
            "/tracking_error/saturated",
            [t],
            Scalars::new(saturated.iter().map(|_| 0.0)).columns_of_unit_batches()?,
        )?;
    }

    // The arm, planned (a translucent, thinner ghost) and simulated, at the geometry rate, and
    // the tip paths. A planar arm's plane is x-y with gravity along -y: y up; a spatial arm
    // has z up (URDF's convention).
    let arm = &rec.scenario.arm;
    let planar = arm.planar.is_some();
    let up = if planar {
        rerun::ViewCoordinates::RIGHT_HAND_Y_UP()
    } else {
        rerun::ViewCoordinates::RIGHT_HAND_Z_UP()
    };
    stream.log_static("/arm", &up)?;
    // A spatial arm's first joint may stand off the base: draw the base point too.
    let from_base = arm.joints[0].translation != [0.0; 3];
    let decimate = ((1.0 / GEOMETRY_RATE) * rec.control_rate).round().max(1.0) as usize;
    let frames: Vec<usize> = (0..sim.time.len()).step_by(decimate).collect();
    let radius = (0.01 * rec.reach) as f32;
    let to3 = |p: &[f64; 3]| [p[0] as f32, p[1] as f32, p[2] as f32];
    for (entity, data, color, scale) in [
        ("/arm/planned", &sim.planned, GHOST, 1.6),
        ("/arm/simulated", &sim.simulated, SIMULATED, 1.0),
    ] {
        let mut tips = Vec::with_capacity(frames.len());
        for &k in &frames {
            let q: Vec<f64> = data.iter().map(|s| s.position[k]).collect();
            let mut points: Vec<[f32; 3]> = arm.joint_positions(&q).iter().map(to3).collect();
            if from_base {
                points.insert(0, [0.0; 3]);
            }
            tips.push(*points.last().expect("an arm has a tip"));
            stream.set_duration_secs("sim_time", sim.time[k]);
            stream.log(
                format!("{entity}/links"),
                &LineStrips3D::new([points.clone()])
                    .with_colors([color])
                    .with_radii([scale * radius]),
            )?;
            stream.log(
                format!("{entity}/joints"),
                &Points3D::new(points)
                    .with_colors([color])
                    .with_radii([scale * 2.0 * radius]),
            )?;
        }
        stream.log_static(
            format!("{entity}_tip_path"),
            &LineStrips3D::new([tips])
                .with_colors([color])
                .with_radii([0.4 * radius]),
        )?;
    }
    // The via points where the tip passes them, numbered; and the whole workspace (a disc of
    // the arm's reach) as a faint box, so the default camera frames every pose.
    let vias: Vec<[f32; 3]> = rec
        .scenario
        .points
        .iter()
        .map(|q| to3(&arm.tip_position(q)))
        .collect();
    stream.log_static(
        "/arm/via_points",
        &Points3D::new(vias.clone())
            .with_colors([KNOT])
            .with_radii([2.5 * radius])
            .with_labels((1..=vias.len()).map(|i| format!("P{i}"))),
    )?;
    let reach = rec.reach as f32;
    stream.log_static(
        "/arm/workspace",
        &rerun::Boxes3D::from_half_sizes([[
            reach,
            reach,
            if planar { 0.05 * reach } else { reach },
        ]])
        .with_colors([Color::from_rgb(90, 90, 90)])
        .with_radii([0.1 * radius])
        .with_fill_mode(rerun::FillMode::MajorWireframe),
    )?;
    if let Some(visuals) = &rec.scenario.visuals {
        log_bodies(&stream, rec, visuals, &frames, radius)?;
    }
    stream.log_static(
        "/verdict",
        &TextDocument::from_markdown(rec.verdict.clone()),
    )?;
    stream.log_static("/scenario", &TextDocument::new(rec.source_text.clone()))?;
    stream.log_static("/summary", &TextDocument::new(rec.summary_json.clone()))?;

    // Panel titles carry the units; everything is SI, whatever the scenario's angle unit.
    let si = if rec.scenario.angle_unit == "rad" {
        String::new()
    } else {
        format!(", SI (the scenario is in {})", rec.scenario.angle_unit)
    };
    let sliding = (0..rec.scenario.arm.num_joints()).any(|j| rec.scenario.arm.is_prismatic(j));
    let panel = |origin: &str, unit: &str| {
        let note = if unit.starts_with("rad") {
            si.as_str()
        } else {
            ""
        };
        let unit = if sliding && (unit.starts_with("rad") || unit == "N m") {
            let slide = crate::format::prismatic_unit(unit);
            format!("{unit}; prismatic joints {slide}")
        } else {
            unit.to_string()
        };
        TimeSeriesView::new(format!(
            "{} [{unit}]{note}",
            origin.trim_start_matches('/').replace('_', " ")
        ))
        .with_origin(origin)
    };
    // The arm and the verdict beside two columns of time series: the kinematics, then jerk,
    // torque and error.
    let column =
        |panels: [(&str, &str); 3]| Vertical::new(panels.map(|(o, u)| panel(o, u).into())).into();
    let blueprint = Blueprint::new(Horizontal::new([
        Vertical::new([
            Spatial3DView::new("arm (planned: translucent ghost)")
                .with_origin("/arm")
                .into(),
            TextDocumentView::new("verdict")
                .with_origin("/verdict")
                .into(),
        ])
        .with_row_shares([3.0, 1.0])
        .into(),
        column([
            ("/position", "rad"),
            ("/velocity", "rad/s"),
            ("/acceleration", "rad/s^2"),
        ]),
        column([
            ("/jerk", "rad/s^3"),
            ("/torque", "N m"),
            ("/tracking_error", "rad"),
        ]),
    ]));
    blueprint.send(
        &stream,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )?;
    stream.flush_blocking()?;
    drop(stream);
    Ok(())
}

fn marker_of(name: &str) -> rerun::components::MarkerShape {
    match name {
        "cross" => rerun::components::MarkerShape::Cross,
        _ => rerun::components::MarkerShape::Circle,
    }
}

/// A pose as a Rerun transform.
fn transform(iso: &nalgebra::Isometry3<f64>) -> rerun::Transform3D {
    let (t, r) = (iso.translation.vector, iso.rotation);
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([r.i as f32, r.j as f32, r.k as f32, r.w as f32]),
    )
}

thread_local! {
    /// Whether this thread is inside [`quietly`].
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, catching a panic without printing it (the panic hook installed on first use
/// defers to the previous one on every other thread and outside `f`).
fn quietly<R>(f: impl FnOnce() -> R) -> std::thread::Result<R> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    result
}

/// A URDF mesh as Rerun draws it.
#[derive(Clone)]
enum Mesh {
    /// A file Rerun reads itself (STL, OBJ, GLB, glTF).
    Asset(Box<rerun::Asset3D>),
    /// A COLLADA file's triangles, without a colour.
    Triangles(Box<rerun::Mesh3D>),
}

/// The URDF's mesh files, each read once for every body and arm that shows it: per file, its
/// mesh or `None` when it cannot be drawn.
#[derive(Default)]
struct Meshes(std::collections::HashMap<std::path::PathBuf, Option<Mesh>>);

impl Meshes {
    fn get(&mut self, file: &std::path::Path) -> Option<Mesh> {
        self.0
            .entry(file.to_path_buf())
            .or_insert_with(|| read_mesh(file))
            .clone()
    }
}

/// The mesh in `file`, if it can be drawn: COLLADA, which Rerun's `Asset3D` does not read, as
/// a `Mesh3D` of its triangles read by `mesh-loader` (its units and node transforms applied),
/// anything else as an `Asset3D`.
fn read_mesh(file: &std::path::Path) -> Option<Mesh> {
    let collada = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("dae"));
    if !collada {
        let asset = rerun::Asset3D::from_file_path(file).ok()?;
        return Some(Mesh::Asset(Box::new(asset)));
    }
    // mesh-loader 0.1 panics on some malformed files (an accessor longer than its array, an
    // index past the vertices): such a file is one that cannot be drawn, not a failed run.
    let Ok(Ok(scene)) = quietly(|| mesh_loader::Loader::default().load_collada(file)) else {
        return None;
    };
    let merged = mesh_loader::Mesh::merge(scene.meshes);
    let finite = merged.vertices.iter().flatten().all(|x| x.is_finite());
    let in_range = merged
        .faces
        .iter()
        .flatten()
        .all(|&i| (i as usize) < merged.vertices.len());
    if merged.faces.is_empty() || !finite || !in_range {
        return None;
    }
    let mut triangles = rerun::Mesh3D::new(merged.vertices.iter().copied()).with_triangle_indices(
        merged
            .faces
            .iter()
            .map(|&[a, b, c]| rerun::TriangleIndices([a, b, c].into())),
    );
    if merged.normals.len() == merged.vertices.len() {
        triangles = triangles.with_vertex_normals(merged.normals.iter().copied());
    }
    Some(Mesh::Triangles(Box::new(triangles)))
}

/// One URDF visual at `path`: its pose (scaled for a mesh) and its shape in `color`; a mesh
/// whose file is not there, or that cannot be drawn, is a small sphere.
fn log_visual(
    stream: &rerun::RecordingStream,
    path: String,
    v: &crate::model::urdf::Visual,
    color: Color,
    visuals: &crate::model::urdf::ArmVisuals,
    meshes: &mut Meshes,
    radius: f32,
) -> anyhow::Result<()> {
    use crate::model::urdf::Shape;
    let f = |x: f64| x as f32;
    let pose = transform(&v.pose);
    match &v.shape {
        Shape::Box(size) => {
            stream.log_static(path.clone(), &pose)?;
            stream.log_static(
                path,
                &rerun::Boxes3D::from_sizes([[f(size[0]), f(size[1]), f(size[2])]])
                    .with_colors([color])
                    .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        Shape::Cylinder(r, l) => {
            stream.log_static(path.clone(), &pose)?;
            stream.log_static(
                path,
                &rerun::Cylinders3D::from_lengths_and_radii([f(*l)], [f(*r)])
                    .with_colors([color])
                    .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        Shape::Sphere(r) => {
            stream.log_static(path.clone(), &pose)?;
            stream.log_static(
                path,
                &rerun::Ellipsoids3D::from_radii([f(*r)])
                    .with_colors([color])
                    .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        Shape::Mesh(file, scale) => {
            let scaled = || {
                pose.clone()
                    .with_scale([f(scale[0]), f(scale[1]), f(scale[2])])
            };
            match visuals.mesh_file(file).and_then(|found| meshes.get(&found)) {
                Some(Mesh::Asset(asset)) => {
                    stream.log_static(path.clone(), &scaled())?;
                    stream.log_static(path, &*asset)?;
                }
                Some(Mesh::Triangles(triangles)) => {
                    stream.log_static(path.clone(), &scaled())?;
                    stream.log_static(path, &triangles.with_albedo_factor(color.0))?;
                }
                None => {
                    stream.log_static(path.clone(), &pose)?;
                    stream.log_static(
                        path,
                        &rerun::Ellipsoids3D::from_radii([2.0 * radius]).with_colors([color]),
                    )?;
                }
            }
        }
    }
    Ok(())
}

/// A URDF arm's bodies: each body an entity moved by its pose at the geometry rate, holding
/// its URDF visuals or, without any, a capsule from its joint to the next; for the planned
/// ghost and the simulated arm (the URDF's colours; the ghost keeps its grey); and the base's
/// visuals, fixed.
fn log_bodies(
    stream: &rerun::RecordingStream,
    rec: &Recording,
    visuals: &crate::model::urdf::ArmVisuals,
    frames: &[usize],
    radius: f32,
) -> anyhow::Result<()> {
    let arm = &rec.scenario.arm;
    let sim = &rec.sim;
    let mut meshes = Meshes::default();
    for (entity, data, ghost) in [
        ("/arm/planned", &sim.planned, true),
        ("/arm/simulated", &sim.simulated, false),
    ] {
        let color = |rgba: Option<[f64; 4]>| match rgba.filter(|_| !ghost) {
            Some(c) => {
                let [r, g, b, a] = c.map(|x| (x * 255.0).round() as u8);
                Color::from_unmultiplied_rgba(r, g, b, a)
            }
            None if ghost => GHOST,
            None => SIMULATED,
        };
        for (k, list) in visuals.bodies.iter().enumerate() {
            let body = format!("{entity}/body{}", k + 1);
            if list.is_empty() {
                let next = arm.next_offset(k).map(|x| x as f32);
                stream.log_static(
                    format!("{body}/capsule"),
                    &rerun::Capsules3D::from_endpoints_and_radii(
                        [[0.0f32; 3]],
                        [next],
                        [1.5 * radius],
                    )
                    .with_colors([color(None)]),
                )?;
            }
            for (m, v) in list.iter().enumerate() {
                let path = format!("{body}/visual{}", m + 1);
                log_visual(stream, path, v, color(v.rgba), visuals, &mut meshes, radius)?;
            }
        }
        for &i in frames {
            let q: Vec<f64> = data.iter().map(|s| s.position[i]).collect();
            stream.set_duration_secs("sim_time", sim.time[i]);
            for (k, pose) in arm.body_poses(&q).iter().enumerate() {
                stream.log(format!("{entity}/body{}", k + 1), &transform(pose))?;
            }
        }
    }
    for (m, v) in visuals.base.iter().enumerate() {
        let path = format!("/arm/base/visual{}", m + 1);
        log_visual(stream, path, v, GHOST, visuals, &mut meshes, radius)?;
    }
    Ok(())
}
