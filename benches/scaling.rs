//! Planning time against the number of via points: `cargo bench --bench scaling`.
//!
//! Plans generated smooth random paths (see `scale/mod.rs`: a 2R arm under gravity and a
//! horizontal 3R arm, velocity, acceleration, jerk and torque limits) of 10 up to the largest
//! supported number of points, once each (the plan's own time limit bounds every run), prints
//! time, iterations and status, fits the slope of log(time) against log(points) over the
//! converged plans, and draws `docs/planning-scaling.svg` (log-log). With `-- --seeds N
//! [POINTS]` it plans instead the paths of seeds 1 to N (default 20) at POINTS points (default
//! 100), 2R and 3R, and says whether every plan converged (issue 23, item 4).

#[path = "scale/mod.rs"]
mod scale;

use std::path::Path;
use std::time::Instant;

use armcheck::bounds::MAX_POINTS;
use armcheck::{plan, scenario};
use plotters::prelude::*;

const POINTS: [usize; 8] = [10, 20, 30, 50, 70, 100, 150, 200];

struct Run {
    points: usize,
    seconds: f64,
    /// Converged within the time limit, with every start explored: a time that measures the
    /// planner (fitted and drawn as the line).
    converged: bool,
    /// Converged, but the time limit ended the search over starts: the time is the limit's.
    time_limited: bool,
}

/// (points, seconds) of the runs that `keep` selects.
fn points_where(runs: &[Run], keep: impl Fn(&Run) -> bool) -> Vec<(f64, f64)> {
    runs.iter()
        .filter(|r| keep(r))
        .map(|r| (r.points as f64, r.seconds))
        .collect()
}

/// Least-squares slope of log(seconds) against log(points).
fn slope(runs: &[Run]) -> Option<f64> {
    let xy: Vec<(f64, f64)> = points_where(runs, |r| r.converged)
        .into_iter()
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if xy.len() < 2 {
        return None;
    }
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    Some(sxy / sxx)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(at) = args.iter().position(|a| a == "--seeds") {
        let count = args.get(at + 1).and_then(|a| a.parse().ok()).unwrap_or(20);
        let points = args.get(at + 2).and_then(|a| a.parse().ok()).unwrap_or(100);
        seeds(count, points);
        return;
    }
    let filter: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let mut series = Vec::new();
    for joints in [2, 3] {
        println!(
            "{joints}R arm, smooth random path (seed 1), all four limit kinds, one plan each:"
        );
        let mut runs = Vec::new();
        for &n in POINTS.iter().filter(|&&n| n <= MAX_POINTS) {
            if !filter.is_empty() && !filter.contains(&n) {
                continue;
            }
            let (sc, p, seconds, time_limited) = plan_path(joints, n, 1);
            let converged = p.status == plan::PlanStatus::Converged && !time_limited;
            println!(
                "  {n:>5} points: {:>10.1} ms, T = {:>12.6} s, {:>4} iterations, {}{} (binding: {})",
                seconds * 1e3,
                p.total_time(),
                p.iterations,
                p.status.name(),
                if time_limited {
                    ", at the time limit"
                } else {
                    ""
                },
                scale::active_kinds(&sc, &p).join(", ")
            );
            runs.push(Run {
                points: n,
                seconds,
                converged,
                time_limited,
            });
        }
        match slope(&runs) {
            Some(s) => println!("  fitted slope over the converged plans: time ~ points^{s:.2}"),
            None => println!("  too few converged plans to fit a slope"),
        }
        series.push((joints, runs));
    }
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/planning-scaling.svg");
    draw(&out, &series).expect("draw the plot");
    println!("wrote {}", out.display());
}

/// The generated path of `joints` joints, `points` points and `seed`, planned once: its
/// scenario, the plan, the wall time in seconds, and whether the plan's time limit ended it.
fn plan_path(
    joints: usize,
    points: usize,
    seed: u64,
) -> (scenario::Scenario, plan::Plan, f64, bool) {
    let text = scale::path_scenario(joints, points, seed);
    let name = format!("path-{joints}r-{points}-seed-{seed}.toml");
    let sc = scenario::parse(&text, Path::new(&name)).expect("generated scenario");
    let clock = Instant::now();
    let p = plan::plan(&sc).expect("plans");
    let seconds = clock.elapsed().as_secs_f64();
    let time_limited = seconds >= 0.99 * sc.plan.time_limit;
    (sc, p, seconds, time_limited)
}

/// `--seeds N [POINTS]`: the generated paths of seeds 1..=N at POINTS points (default 20 and
/// 100), 2R and 3R, one plan each: whether every plan converges (issue 23, item 4), and the
/// median and slowest time. Draws nothing.
fn seeds(count: u64, points: usize) {
    for joints in [2, 3] {
        println!("{joints}R arm, {points} points, seeds 1 to {count}, one plan each:");
        let mut times = Vec::new();
        let (mut converged, mut rescued) = (0, 0);
        for seed in 1..=count {
            let (_, p, seconds, time_limited) = plan_path(joints, points, seed);
            let rescues: usize = p.starts.iter().map(|s| s.interior_rescues).sum();
            let ok = p.status == plan::PlanStatus::Converged && !time_limited;
            converged += usize::from(ok);
            rescued += usize::from(rescues > 0);
            times.push(seconds);
            println!(
                "  seed {seed:>3}: {:>10.1} ms, T = {:>12.6} s, {:>4} iterations, {} interior-point rescues, {}",
                seconds * 1e3,
                p.total_time(),
                p.iterations,
                rescues,
                p.status.name()
            );
        }
        times.sort_by(f64::total_cmp);
        let median = match times.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => times[n / 2],
            n => 0.5 * (times[n / 2 - 1] + times[n / 2]),
        };
        let slowest = times.last().copied().unwrap_or(f64::NAN);
        println!(
            "  {converged} of {count} converged ({rescued} through the interior-point rescue); median {:.2} s, slowest {slowest:.2} s",
            median
        );
    }
}

fn draw(out: &Path, series: &[(usize, Vec<Run>)]) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(out, (800, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "planning time against via points (log-log)",
            ("sans-serif", 20),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d((8f64..1200f64).log_scale(), (1e-3f64..100f64).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("via points")
        .y_desc("plan time (s), one thread: 4 starts to 30 points, 1 beyond")
        .draw()?;
    // The targets of 2R (issue 23): 100 ms at 100 points, 2 s at 1000.
    chart
        .draw_series(
            [(100.0, 0.1), (1000.0, 2.0)].map(|p| Cross::new(p, 6, BLACK.stroke_width(2))),
        )?
        .label("2R targets: 100 ms at 100 points, 2 s at 1000")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK));
    for (k, (joints, runs)) in series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let done = points_where(runs, |r| r.converged);
        let label = match slope(runs) {
            Some(s) => format!("{joints}R, converged (slope {s:.2})"),
            None => format!("{joints}R, converged"),
        };
        chart
            .draw_series(LineSeries::new(done.clone(), color.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(done.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
        let limited = points_where(runs, |r| r.time_limited);
        if !limited.is_empty() {
            chart
                .draw_series(
                    limited
                        .iter()
                        .map(|&p| Circle::new(p, 6 - 2 * k as i32, color.stroke_width(2))),
                )?
                .label(format!("{joints}R, stopped by the time limit (20 s)"))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.stroke_width(2)));
        }
        let failed = points_where(runs, |r| !r.converged && !r.time_limited);
        if !failed.is_empty() {
            chart
                .draw_series(
                    // Larger for 2R, so coinciding 2R and 3R markers both show.
                    failed
                        .iter()
                        .map(|&p| TriangleMarker::new(p, 8 - 3 * k as i32, color.filled())),
                )?
                .label(format!(
                    "{joints}R, stopped unconverged (time or iteration limit)"
                ))
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, color.filled()));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
