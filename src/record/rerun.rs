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
    Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimeSeriesView, Vertical,
};
use rerun::{
    Color, LineStrips3D, Points3D, Scalars, SeriesLines, SeriesPoints, TextDocument, TimeColumn,
};

use crate::record::Recording;
use crate::record::mcap::GEOMETRY_RATE;

/// Rate of the time series in the `.rrd` (Hz): smooth plots at a fraction of the size; the
/// MCAP file has every control step.
pub const SERIES_RATE: f64 = 200.0;

const PLANNED: Color = Color(rerun::datatypes::Rgba32(0x969696ff));
const SIMULATED: Color = Color(rerun::datatypes::Rgba32(0x1973e6ff));
const LIMIT: Color = Color(rerun::datatypes::Rgba32(0xdc3232ff));
const COMMANDED: Color = Color(rerun::datatypes::Rgba32(0xf09614ff));
const KNOT: Color = Color(rerun::datatypes::Rgba32(0x28a03cff));

/// Writes the `.rrd` of `rec` to `path`.
pub fn write(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let stream = rerun::RecordingStreamBuilder::new("armcheck")
        .recording_id(format!("armcheck-{}", rec.scenario.name))
        // A recording is a product of the run: write it even if RERUN=off is set.
        .enabled(true)
        .save(path)?;
    let sim = rec.sim;
    // Series at SERIES_RATE (every control step is in the MCAP file).
    let every = (rec.control_rate / SERIES_RATE).round().max(1.0) as usize;
    let rows: Vec<usize> = (0..sim.time.len()).step_by(every).collect();
    let times = || TimeColumn::new_duration_secs("sim_time", rows.iter().map(|&k| sim.time[k]));
    let t_end = sim.time.last().copied().unwrap_or(0.0);

    let series = |entity: String, values: &[f64], name: &str, color: Color| -> anyhow::Result<()> {
        stream.log_static(
            entity.as_str(),
            &SeriesLines::new().with_colors([color]).with_names([name]),
        )?;
        stream.send_columns(
            entity.as_str(),
            [times()],
            Scalars::new(rows.iter().map(|&k| values[k])).columns_of_unit_batches()?,
        )?;
        Ok(())
    };
    let limit = |base: &str, limit: Option<f64>| -> anyhow::Result<()> {
        let Some(l) = limit else { return Ok(()) };
        for (suffix, v) in [("upper_limit", l), ("lower_limit", -l)] {
            let entity = format!("{base}/{suffix}");
            stream.log_static(
                entity.as_str(),
                &SeriesLines::new().with_colors([LIMIT]).with_names([suffix]),
            )?;
            let t = TimeColumn::new_duration_secs("sim_time", [0.0, t_end]);
            stream.send_columns(
                entity.as_str(),
                [t],
                Scalars::new([v, v]).columns_of_unit_batches()?,
            )?;
        }
        Ok(())
    };
    let lim = &rec.scenario.limits;
    for (j, name) in rec.joint_names.iter().enumerate() {
        let (p, s) = (&sim.planned[j], &sim.simulated[j]);
        series(
            format!("/position/{name}/planned"),
            &p.position,
            "planned",
            PLANNED,
        )?;
        series(
            format!("/position/{name}/simulated"),
            &s.position,
            "simulated",
            SIMULATED,
        )?;
        series(
            format!("/velocity/{name}/planned"),
            &p.velocity,
            "planned",
            PLANNED,
        )?;
        series(
            format!("/velocity/{name}/simulated"),
            &s.velocity,
            "simulated",
            SIMULATED,
        )?;
        limit(
            &format!("/velocity/{name}"),
            lim.velocity.as_ref().map(|v| v[j]),
        )?;
        series(
            format!("/acceleration/{name}/planned"),
            &p.acceleration,
            "planned",
            PLANNED,
        )?;
        series(
            format!("/acceleration/{name}/simulated"),
            &s.acceleration,
            "simulated",
            SIMULATED,
        )?;
        limit(
            &format!("/acceleration/{name}"),
            lim.acceleration.as_ref().map(|v| v[j]),
        )?;
        let jerk: Vec<f64> = sim.time.iter().map(|&t| rec.jerk_at(j, t)).collect();
        series(format!("/jerk/{name}/planned"), &jerk, "planned", PLANNED)?;
        limit(&format!("/jerk/{name}"), lim.jerk.as_ref().map(|v| v[j]))?;
        series(
            format!("/torque/{name}/feedforward"),
            &sim.feedforward[j],
            "feedforward",
            PLANNED,
        )?;
        series(
            format!("/torque/{name}/commanded"),
            &sim.commanded[j],
            "commanded",
            COMMANDED,
        )?;
        series(
            format!("/torque/{name}/applied"),
            &sim.applied[j],
            "applied",
            SIMULATED,
        )?;
        limit(
            &format!("/torque/{name}"),
            lim.torque.as_ref().map(|v| v[j]),
        )?;
        series(
            format!("/tracking_error/{name}"),
            &sim.error[j],
            "error",
            SIMULATED,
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
                    .with_colors([KNOT])
                    .with_names([entity.rsplit('/').next().unwrap_or("")])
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

    // The arm, planned (ghost) and simulated, at the geometry rate, and the tip paths.
    let arm = &rec.scenario.arm;
    let decimate = ((1.0 / GEOMETRY_RATE) * rec.control_rate).round().max(1.0) as usize;
    let frames: Vec<usize> = (0..sim.time.len()).step_by(decimate).collect();
    let radius = (0.01 * rec.reach) as f32;
    for (entity, data, color) in [
        ("/arm/planned", &sim.planned, PLANNED),
        ("/arm/simulated", &sim.simulated, SIMULATED),
    ] {
        let mut tips = Vec::with_capacity(frames.len());
        for &k in &frames {
            let q: Vec<f64> = data.iter().map(|s| s.position[k]).collect();
            let points: Vec<[f32; 3]> = arm
                .joint_positions(&q)
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32, 0.0])
                .collect();
            tips.push(*points.last().expect("an arm has a tip"));
            stream.set_duration_secs("sim_time", sim.time[k]);
            stream.log(
                format!("{entity}/links"),
                &LineStrips3D::new([points.clone()])
                    .with_colors([color])
                    .with_radii([radius]),
            )?;
            stream.log(
                format!("{entity}/joints"),
                &Points3D::new(points)
                    .with_colors([color])
                    .with_radii([2.0 * radius]),
            )?;
        }
        stream.log_static(
            format!("{entity}_tip_path"),
            &LineStrips3D::new([tips])
                .with_colors([color])
                .with_radii([0.4 * radius]),
        )?;
    }
    stream.log_static("/scenario", &TextDocument::new(rec.source_text.clone()))?;
    stream.log_static("/summary", &TextDocument::new(rec.summary_json.clone()))?;

    let panel =
        |origin: &str| TimeSeriesView::new(origin.trim_start_matches('/')).with_origin(origin);
    // The arm beside two columns of time series: the kinematics, then jerk, torque and error.
    let column = |origins: [&str; 3]| Vertical::new(origins.map(|o| panel(o).into())).into();
    let blueprint = Blueprint::new(Horizontal::new([
        Spatial3DView::new("arm").with_origin("/arm").into(),
        column(["/position", "/velocity", "/acceleration"]),
        column(["/jerk", "/torque", "/tracking_error"]),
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
