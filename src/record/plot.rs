//! A static SVG of a run, like the source thesis's figures: position, velocity, acceleration,
//! jerk and torque over time, planned (thin) against simulated (thick), limits as dashed red
//! lines, knots as vertical lines (virtual ones dotted).

use std::path::Path;

use plotters::prelude::*;

use crate::record::Recording;
use crate::simulate::simulation::JointSeries;

const JOINT_COLORS: [RGBColor; 6] = [
    RGBColor(25, 115, 230),
    RGBColor(230, 120, 20),
    RGBColor(40, 160, 60),
    RGBColor(150, 60, 190),
    RGBColor(140, 90, 40),
    RGBColor(200, 40, 120),
];

/// Writes the SVG of `rec` to `path`.
pub fn write(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let sim = rec.sim;
    let n = rec.joint_names.len();
    let jerk: Vec<Vec<f64>> = (0..n)
        .map(|j| sim.time.iter().map(|&t| rec.jerk_at(j, t)).collect())
        .collect();
    let lim = &rec.scenario.limits;
    // (title, unit, planned, simulated, limits)
    type Panel<'p> = (
        &'p str,
        &'p str,
        Vec<&'p [f64]>,
        Vec<&'p [f64]>,
        Option<&'p Vec<f64>>,
    );
    fn pick(series: &[JointSeries], f: fn(&JointSeries) -> &Vec<f64>) -> Vec<&[f64]> {
        series.iter().map(|s| f(s).as_slice()).collect()
    }
    let (p, q) = (&sim.planned, &sim.simulated);
    let panels: [Panel; 5] = [
        (
            "position",
            "rad",
            pick(p, |s| &s.position),
            pick(q, |s| &s.position),
            None,
        ),
        (
            "velocity",
            "rad/s",
            pick(p, |s| &s.velocity),
            pick(q, |s| &s.velocity),
            lim.velocity.as_ref(),
        ),
        (
            "acceleration",
            "rad/s^2",
            pick(p, |s| &s.acceleration),
            pick(q, |s| &s.acceleration),
            lim.acceleration.as_ref(),
        ),
        (
            "jerk",
            "rad/s^3",
            jerk.iter().map(Vec::as_slice).collect(),
            vec![],
            lim.jerk.as_ref(),
        ),
        (
            "torque",
            "N m",
            sim.feedforward.iter().map(Vec::as_slice).collect(),
            sim.applied.iter().map(Vec::as_slice).collect(),
            lim.torque.as_ref(),
        ),
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 1300)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, rest) = root.split_vertically(40);
        title.titled(
            &format!(
                "{}: {} T = {:.4} s, {}",
                rec.scenario.name,
                rec.status,
                rec.total_time,
                if rec.passed { "pass" } else { "fail" }
            ),
            ("sans-serif", 20),
        )?;
        let areas = rest.split_evenly((panels.len(), 1));
        let t_end = sim.time.last().copied().unwrap_or(1.0);
        for (area, (name, unit, planned, simulated, limits)) in areas.iter().zip(panels.iter()) {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for s in planned.iter().chain(simulated.iter()) {
                for &v in s.iter() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            if let Some(l) = limits {
                let m = l.iter().copied().fold(0.0, f64::max);
                lo = lo.min(-m);
                hi = hi.max(m);
            }
            let pad = 0.05 * (hi - lo).max(1e-9);
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(format!("{name} [{unit}]"))
                .light_line_style(WHITE)
                .draw()?;
            for (k, &t) in rec.knot_times.iter().enumerate() {
                let style = if rec.is_virtual(k) {
                    BLACK.mix(0.25)
                } else {
                    BLACK.mix(0.5)
                };
                chart.draw_series(LineSeries::new([(t, lo - pad), (t, hi + pad)], style))?;
            }
            if let Some(l) = limits {
                for &v in l.iter() {
                    for y in [v, -v] {
                        chart.draw_series(DashedLineSeries::new(
                            [(0.0, y), (t_end, y)],
                            6,
                            4,
                            RED.mix(0.7).stroke_width(1),
                        ))?;
                    }
                }
            }
            let step = (sim.time.len() / 2000).max(1);
            // Planned thin and pale, simulated thick.
            for (series, what, width, alpha) in [
                (planned, "planned", 1, 0.5),
                (simulated, "simulated", 2, 1.0),
            ] {
                for (j, s) in series.iter().enumerate() {
                    let style = JOINT_COLORS[j % JOINT_COLORS.len()]
                        .mix(alpha)
                        .stroke_width(width);
                    let pts = sim
                        .time
                        .iter()
                        .zip(s.iter())
                        .step_by(step)
                        .map(|(&t, &v)| (t, v));
                    chart
                        .draw_series(LineSeries::new(pts, style))?
                        .label(format!("{} {what}", rec.joint_names[j]))
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], style));
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK.mix(0.3))
                .draw()?;
        }
        root.present()?;
    }
    std::fs::write(path, svg)?;
    Ok(())
}
