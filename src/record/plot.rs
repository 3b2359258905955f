//! A static SVG of a run, like the source thesis's figures: position, velocity, acceleration,
//! jerk, torque (feedforward, commanded, applied) and tracking error over time, planned (thin)
//! against simulated (thick), one colour per joint, limits dashed in the joint's colour and
//! labelled, the tracking tolerance dashed red, knots as vertical lines (virtual ones dotted),
//! legends in a column beside each panel.

use std::path::Path;

use plotters::prelude::*;

use crate::record::Recording;
use crate::simulate::simulation::JointSeries;

const JOINT_COLORS: [RGBColor; 6] = {
    let c = crate::record::JOINT_RGB;
    [
        RGBColor(c[0][0], c[0][1], c[0][2]),
        RGBColor(c[1][0], c[1][1], c[1][2]),
        RGBColor(c[2][0], c[2][1], c[2][2]),
        RGBColor(c[3][0], c[3][1], c[3][2]),
        RGBColor(c[4][0], c[4][1], c[4][2]),
        RGBColor(c[5][0], c[5][1], c[5][2]),
    ]
};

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
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 1500)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, rest) = root.split_vertically(40);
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
        for (area, panel) in areas.iter().zip(panels.iter()) {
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
            // Knots: real ones solid, virtual ones dotted.
            for (k, &t) in rec.knot_times.iter().enumerate() {
                let line = [(t, lo - pad), (t, hi + pad)];
                if rec.is_virtual(k) {
                    chart.draw_series(DashedLineSeries::new(line, 2, 3, BLACK.mix(0.45).into()))?;
                } else {
                    chart.draw_series(LineSeries::new(line, BLACK.mix(0.3)))?;
                }
            }
            // Limits dashed in the joint's colour, labelled at the right end.
            let mut legend: Vec<(String, ShapeStyle, bool)> = Vec::new();
            if let Some(l) = &panel.limits {
                for (j, &v) in l.iter().enumerate() {
                    let color = JOINT_COLORS[j % JOINT_COLORS.len()].mix(0.55);
                    for y in [v, -v] {
                        chart.draw_series(DashedLineSeries::new(
                            [(0.0, y), (t_end, y)],
                            6,
                            4,
                            color.stroke_width(1),
                        ))?;
                    }
                    legend.push((
                        format!(
                            "{} limit ±{} {}",
                            rec.joint_names[j],
                            crate::format::num(v),
                            joint_unit(panel.unit, j)
                        ),
                        color.stroke_width(1),
                        true,
                    ));
                }
            }
            if let Some((v, what)) = panel.shared_limit {
                for y in [v, -v] {
                    chart.draw_series(DashedLineSeries::new(
                        [(0.0, y), (t_end, y)],
                        6,
                        4,
                        RED.mix(0.8).stroke_width(1),
                    ))?;
                }
                legend.push((
                    format!("{what} ±{} {}", crate::format::short(v), panel.unit),
                    RED.mix(0.8).stroke_width(1),
                    true,
                ));
            }
            let step = (sim.time.len() / 2000).max(1);
            for c in &panel.curves {
                for (j, s) in c.series.iter().enumerate() {
                    let style = JOINT_COLORS[j % JOINT_COLORS.len()]
                        .mix(c.alpha)
                        .stroke_width(c.width);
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
                    legend.push((
                        format!("{} {}", rec.joint_names[j], c.role),
                        style,
                        c.dashed,
                    ));
                }
            }
            // The legend beside the plot, never over the data.
            for (i, (label, style, dashed)) in legend.iter().enumerate() {
                let y = 14 + 15 * i as i32;
                if *dashed {
                    legend_area.draw(&PathElement::new([(4, y), (10, y)], *style))?;
                    legend_area.draw(&PathElement::new([(14, y), (22, y)], *style))?;
                } else {
                    legend_area.draw(&PathElement::new([(4, y), (22, y)], *style))?;
                }
                legend_area.draw(&Text::new(
                    label.clone(),
                    (28, y - 6),
                    ("sans-serif", 11).into_font(),
                ))?;
            }
        }
        root.present()?;
    }
    std::fs::write(path, svg)?;
    Ok(())
}
