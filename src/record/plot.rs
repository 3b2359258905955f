//! A static SVG of a run, like the source thesis's figures: position, velocity, acceleration,
//! jerk, torque (feedforward, commanded, applied) and tracking error over time, planned (thin)
//! against simulated (thick), one colour per joint, limits dashed in the joint's colour and
//! labelled, the tracking tolerance dashed red, knots as vertical lines (virtual ones dotted),
//! legends in a column beside each panel: every curve named while that fits, else one row per
//! joint (its colour and limit) and one per line style; panels grow to fit the longest.

use std::path::Path;

use plotters::prelude::*;

use crate::record::Recording;
use crate::simulate::simulation::JointSeries;

/// Most knots drawn as vertical lines in a panel.
const MAX_KNOT_LINES: usize = 64;

/// Joint `j`'s colour.
fn joint_color(j: usize) -> RGBColor {
    let [r, g, b] = crate::record::JOINT_RGB[j % crate::record::JOINT_RGB.len()];
    RGBColor(r, g, b)
}

/// One curve family of a panel: per joint a series, drawn with this width and opacity, named
/// `jN <role>` in the legend (dashed when `dashed`).
struct Curves<'p> {
    role: &'p str,
    series: Vec<&'p [f64]>,
    width: u32,
    alpha: f64,
    dashed: bool,
}

/// A panel: title, unit, its curves, per-joint limits (or one tolerance for all joints).
struct Panel<'p> {
    name: &'p str,
    unit: &'p str,
    curves: Vec<Curves<'p>>,
    limits: Option<Vec<f64>>,
    shared_limit: Option<(f64, &'p str)>,
}

/// Width of the legend column right of every panel (px).
const LEGEND_WIDTH: u32 = 190;
/// Height of the title (px).
const TITLE_HEIGHT: u32 = 40;
/// Height of the panels together (px) unless their legends need more.
const PANELS_HEIGHT: u32 = 1460;
/// The legend's first row and the distance between rows (px).
const LEGEND_TOP: u32 = 14;
const LEGEND_ROW: u32 = 15;

/// A legend row: label, line style, dashed.
type LegendEntry = (String, ShapeStyle, bool);

/// The legend of `panel`: its limits (and shared tolerance), then its curves. In full, one
/// row per joint and limit or curve; `compact`, one row per joint (its colour, and its limit
/// if any), one per curve role (its width, opacity and dash in grey) and one for the limits'
/// dash.
fn legend(
    panel: &Panel<'_>,
    rec: &Recording,
    joint_unit: &dyn Fn(&str, usize) -> String,
    compact: bool,
) -> Vec<LegendEntry> {
    let limit = |j: usize| {
        panel.limits.as_ref().map(|l| {
            format!(
                "±{} {}",
                crate::format::num(l[j]),
                joint_unit(panel.unit, j)
            )
        })
    };
    let shared = panel.shared_limit.map(|(v, what)| {
        (
            format!("{what} ±{} {}", crate::format::short(v), panel.unit),
            RED.mix(0.8).stroke_width(1),
            true,
        )
    });
    let mut rows = Vec::new();
    let joints = rec.joint_names.len();
    if compact {
        for (j, name) in rec.joint_names.iter().enumerate() {
            let label = match limit(j) {
                Some(l) => format!("{name}, limit {l}"),
                None => name.clone(),
            };
            rows.push((label, joint_color(j).stroke_width(2), false));
        }
        if panel.limits.is_some() {
            rows.push(("limits".to_string(), BLACK.mix(0.55).stroke_width(1), true));
        }
        rows.extend(shared);
        for c in &panel.curves {
            rows.push((
                c.role.to_string(),
                BLACK.mix(c.alpha).stroke_width(c.width),
                c.dashed,
            ));
        }
    } else {
        for j in (0..joints).filter(|_| panel.limits.is_some()) {
            rows.push((
                format!(
                    "{} limit {}",
                    rec.joint_names[j],
                    limit(j).unwrap_or_default()
                ),
                joint_color(j).mix(0.55).stroke_width(1),
                true,
            ));
        }
        rows.extend(shared);
        for c in &panel.curves {
            for j in 0..joints {
                rows.push((
                    format!("{} {}", rec.joint_names[j], c.role),
                    joint_color(j).mix(c.alpha).stroke_width(c.width),
                    c.dashed,
                ));
            }
        }
    }
    rows
}

/// Writes the SVG of `rec` to `path`.
pub fn write(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let sim = rec.sim;
    let n = rec.joint_names.len();
    let jerk: Vec<Vec<f64>> = (0..n)
        .map(|j| sim.time.iter().map(|&t| rec.jerk_at(j, t)).collect())
        .collect();
    let lim = &rec.scenario.limits;
    fn pick(series: &[JointSeries], f: fn(&JointSeries) -> &Vec<f64>) -> Vec<&[f64]> {
        series.iter().map(|s| f(s).as_slice()).collect()
    }
    fn rows(v: &[Vec<f64>]) -> Vec<&[f64]> {
        v.iter().map(Vec::as_slice).collect()
    }
    let curves = |role, series, width, alpha, dashed| Curves {
        role,
        series,
        width,
        alpha,
        dashed,
    };
    let (p, q) = (&sim.planned, &sim.simulated);
    let kinematic =
        |name, unit, f: fn(&JointSeries) -> &Vec<f64>, limits: Option<&Vec<f64>>| Panel {
            name,
            unit,
            curves: vec![
                curves("planned", pick(p, f), 1, 0.75, false),
                curves("simulated", pick(q, f), 2, 1.0, false),
            ],
            limits: limits.cloned(),
            shared_limit: None,
        };
    let panels = [
        kinematic("position", "rad", |s| &s.position, None),
        kinematic("velocity", "rad/s", |s| &s.velocity, lim.velocity.as_ref()),
        kinematic(
            "acceleration",
            "rad/s^2",
            |s| &s.acceleration,
            lim.acceleration.as_ref(),
        ),
        Panel {
            name: "jerk",
            unit: "rad/s^3",
            curves: vec![curves("planned", rows(&jerk), 1, 0.75, false)],
            limits: lim.jerk.clone(),
            shared_limit: None,
        },
        Panel {
            name: "torque",
            unit: "N m",
            curves: vec![
                curves("feedforward", rows(&sim.feedforward), 1, 0.75, false),
                curves("commanded", rows(&sim.commanded), 1, 0.6, true),
                curves("applied", rows(&sim.applied), 2, 1.0, false),
            ],
            limits: lim.torque.clone(),
            shared_limit: None,
        },
        Panel {
            name: "tracking error",
            unit: "rad",
            curves: vec![curves("error", rows(&sim.error), 2, 1.0, false)],
            limits: None,
            shared_limit: Some((rec.scenario.checks.max_tracking_error, "tolerance")),
        },
    ];
    // A sliding joint's quantities are in m, m/s, ... and N: its limit labels say so, and the
    // axis titles name both units.
    let arm = &rec.scenario.arm;
    let slide = crate::format::prismatic_unit;
    let joint_unit = |unit: &str, j: usize| {
        if arm.is_prismatic(j) {
            slide(unit)
        } else {
            unit.to_string()
        }
    };
    let sliding = (0..arm.num_joints()).any(|j| arm.is_prismatic(j));
    let axis_unit = |unit: &str| {
        if sliding && slide(unit) != unit {
            format!("{unit}; prismatic {}", slide(unit))
        } else {
            unit.to_string()
        }
    };
    // Every curve named per joint while that fits beside the panel; for many joints (a
    // 6-axis arm's torque panel has 24 curves) one entry per joint (its colour and limit)
    // and one per role (its line style) instead; panels grow when even that does not fit.
    let entries = |n: usize| LEGEND_TOP + LEGEND_ROW * n as u32;
    let fits = PANELS_HEIGHT / panels.len() as u32;
    let full: Vec<Vec<LegendEntry>> = panels
        .iter()
        .map(|panel| legend(panel, rec, &joint_unit, false))
        .collect();
    let legends: Vec<Vec<LegendEntry>> = if full.iter().all(|l| entries(l.len()) <= fits) {
        full
    } else {
        panels
            .iter()
            .map(|panel| legend(panel, rec, &joint_unit, true))
            .collect()
    };
    let needed = legends.iter().map(|l| entries(l.len())).max().unwrap_or(0);
    let height = TITLE_HEIGHT + PANELS_HEIGHT.max(needed * panels.len() as u32);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, rest) = root.split_vertically(TITLE_HEIGHT);
        title.titled(
            &format!(
                "{}: {} T = {} s, {}",
                rec.scenario.name,
                rec.status,
                crate::format::num(rec.total_time),
                if rec.passed { "pass" } else { "FAIL" }
            ),
            ("sans-serif", 20),
        )?;
        let areas = rest.split_evenly((panels.len(), 1));
        let t_end = sim.time.last().copied().unwrap_or(1.0);
        for (p, (area, panel)) in areas.iter().zip(panels.iter()).enumerate() {
            let (plot_area, legend_area) =
                area.split_horizontally(area.dim_in_pixel().0 - LEGEND_WIDTH);
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for c in &panel.curves {
                for s in &c.series {
                    for &v in s.iter().filter(|v| v.is_finite()) {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
            }
            let bound = panel
                .limits
                .iter()
                .flatten()
                .copied()
                .chain(panel.shared_limit.map(|(v, _)| v))
                .fold(0.0, f64::max);
            lo = lo.min(-bound);
            hi = hi.max(bound);
            if !(lo.is_finite() && hi.is_finite()) {
                (lo, hi) = (-1.0, 1.0);
            }
            let pad = 0.05 * (hi - lo).max(1e-12);
            let mut chart = ChartBuilder::on(&plot_area)
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(format!("{} [{}]", panel.name, axis_unit(panel.unit)))
                .light_line_style(WHITE)
                .draw()?;
            // Knots: real ones solid, virtual ones dotted; none for a trajectory of many points
            // (a sampled file's thousands of lines would fill the panel).
            let knots = if rec.knot_times.len() <= MAX_KNOT_LINES {
                &rec.knot_times[..]
            } else {
                &[]
            };
            for (k, &t) in knots.iter().enumerate() {
                let line = [(t, lo - pad), (t, hi + pad)];
                if rec.is_virtual(k) {
                    chart.draw_series(DashedLineSeries::new(line, 2, 3, BLACK.mix(0.45).into()))?;
                } else {
                    chart.draw_series(LineSeries::new(line, BLACK.mix(0.3)))?;
                }
            }
            // Limits dashed in the joint's colour.
            if let Some(l) = &panel.limits {
                for (j, &v) in l.iter().enumerate() {
                    let color = joint_color(j).mix(0.55);
                    for y in [v, -v] {
                        chart.draw_series(DashedLineSeries::new(
                            [(0.0, y), (t_end, y)],
                            6,
                            4,
                            color.stroke_width(1),
                        ))?;
                    }
                }
            }
            if let Some((v, _)) = panel.shared_limit {
                for y in [v, -v] {
                    chart.draw_series(DashedLineSeries::new(
                        [(0.0, y), (t_end, y)],
                        6,
                        4,
                        RED.mix(0.8).stroke_width(1),
                    ))?;
                }
            }
            let step = (sim.time.len() / 2000).max(1);
            for c in &panel.curves {
                for (j, s) in c.series.iter().enumerate() {
                    let style = joint_color(j).mix(c.alpha).stroke_width(c.width);
                    let pts: Vec<(f64, f64)> = sim
                        .time
                        .iter()
                        .zip(s.iter())
                        .step_by(step)
                        .filter(|(_, v)| v.is_finite())
                        .map(|(&t, &v)| (t, v))
                        .collect();
                    if c.dashed {
                        chart.draw_series(DashedLineSeries::new(pts, 5, 3, style))?;
                    } else {
                        chart.draw_series(LineSeries::new(pts, style))?;
                    }
                }
            }
            // The legend beside the plot, never over the data.
            draw_legend(&legend_area, &legends[p], LEGEND_TOP)?;
        }
        root.present()?;
    }
    std::fs::write(path, svg)?;
    Ok(())
}

/// Draws `entries` in a column in `area`, the first row at `top` (px): each a short line in
/// its style (two dashes when dashed) and its label.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[LegendEntry],
    top: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    for (i, (label, style, dashed)) in entries.iter().enumerate() {
        let y = (top + LEGEND_ROW * i as u32) as i32;
        if *dashed {
            area.draw(&PathElement::new([(4, y), (10, y)], *style))?;
            area.draw(&PathElement::new([(14, y), (22, y)], *style))?;
        } else {
            area.draw(&PathElement::new([(4, y), (22, y)], *style))?;
        }
        area.draw(&Text::new(
            label.clone(),
            (28, y - 6),
            ("sans-serif", 11).into_font(),
        ))?;
    }
    Ok(())
}

/// The SVG of a Monte Carlo study: per joint, the empirical CDF of its max tracking error over
/// the samples (a step per sample, in the joint's colour), the tracking tolerance dashed red,
/// a `tracking_quantile` bound dashed black at its quantile; samples whose run diverged are
/// counted in the legend (they have no error to place).
pub fn study_svg(
    name: &str,
    study: &crate::montecarlo::Study,
    context: &crate::montecarlo::report::Context,
) -> Result<String, Box<dyn std::error::Error>> {
    use crate::montecarlo::stats;
    let s = &study.summary;
    let joints = &context.joints;
    let per_joint: Vec<Vec<f64>> = (0..joints.len())
        .map(|j| {
            stats::sorted(study.samples.iter().map(|x| x.max_tracking_error[j]))
                .into_iter()
                .filter(|v| v.is_finite())
                .collect()
        })
        .collect();
    let tolerance = context.max_tracking_error;
    let bound = study.settings.tracking_quantile;
    let hi = per_joint
        .iter()
        .flatten()
        .copied()
        .chain([tolerance])
        .chain(bound.map(|b| b.max))
        .fold(0.0, f64::max)
        * 1.08;
    let hi = if hi > 0.0 && hi.is_finite() { hi } else { 1.0 };
    let unit = if context.units.iter().all(|u| u == "m") {
        "m"
    } else if context.units.iter().any(|u| u == "m") {
        "rad; prismatic m"
    } else {
        "rad"
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 620)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, rest) = root.split_vertically(TITLE_HEIGHT + 16);
        title.titled(
            &format!(
                "{name}: {} Monte Carlo samples, {} failed ({} %, 95 % upper bound {} %)",
                s.samples,
                s.failures,
                crate::format::num(100.0 * s.failure_rate),
                crate::format::short(100.0 * s.failure_rate_upper)
            ),
            ("sans-serif", 18),
        )?;
        let (plot_area, legend_area) =
            rest.split_horizontally(rest.dim_in_pixel().0 - LEGEND_WIDTH - 40);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..hi, 0.0..1.02)?;
        chart
            .configure_mesh()
            .x_desc(format!("max |tracking error| over the plan [{unit}]"))
            .y_desc("fraction of samples at or below")
            .light_line_style(WHITE)
            .draw()?;
        let mut legend: Vec<LegendEntry> = Vec::new();
        for (j, v) in per_joint.iter().enumerate() {
            let n = study.samples.len().max(1) as f64;
            let mut pts = vec![(0.0, 0.0)];
            for (i, &x) in v.iter().enumerate() {
                pts.push((x, i as f64 / n));
                pts.push((x, (i + 1) as f64 / n));
            }
            if !v.is_empty() {
                pts.push((hi, (v.len() as f64 / n).min(1.0)));
            }
            let style = joint_color(j).stroke_width(2);
            chart.draw_series(LineSeries::new(pts, style))?;
            let diverged = study.samples.len() - v.len();
            legend.push((
                format!(
                    "{}{}",
                    joints[j],
                    if diverged > 0 {
                        format!(" ({diverged} diverged)")
                    } else {
                        String::new()
                    }
                ),
                style,
                false,
            ));
        }
        let red = RED.mix(0.8).stroke_width(1);
        chart.draw_series(DashedLineSeries::new(
            [(tolerance, 0.0), (tolerance, 1.02)],
            6,
            4,
            red,
        ))?;
        legend.push((
            format!(
                "tolerance {} {}",
                crate::format::short(tolerance),
                if unit == "m" { "m" } else { "rad" }
            ),
            red,
            true,
        ));
        if let Some(b) = bound {
            let black = BLACK.mix(0.8).stroke_width(1);
            chart.draw_series(DashedLineSeries::new(
                [(b.max, 0.0), (b.max, 1.02)],
                3,
                3,
                black,
            ))?;
            chart.draw_series(DashedLineSeries::new([(0.0, b.q), (hi, b.q)], 3, 3, black))?;
            legend.push((
                format!(
                    "q {} must be <= {}",
                    crate::format::num(b.q),
                    crate::format::short(b.max)
                ),
                black,
                true,
            ));
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP + 30)?;
        root.present()?;
    }
    Ok(svg)
}
