//! Validating trajectories from files at scale: a 6-joint UR5e trajectory of 100 000 points
//! (CSV with velocities and accelerations, 1 ms apart) and one of 10 000 points (YAML), each
//! read and checked (exact kinematic maxima, torque) by `run::trajectory`, the closed loop
//! aside. Beside each, reading the file's bytes alone, in the same process. Run with
//! `cargo bench --bench trajectory`; prints medians over repeated runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use armcheck::{run, scenario};

const RUNS: usize = 3;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A smooth motion of the UR5e's six joints at time `t` of `total`: at rest at both ends
/// (a quintic blend), with a slow sine on top that vanishes there with two derivatives. Positions (rad), velocities, accelerations.
fn motion(t: f64, total: f64) -> [[f64; 6]; 3] {
    let mut out = [[0.0; 6]; 3];
    let u = t / total;
    // 10u^3 - 15u^4 + 6u^5 and its derivatives.
    let blend = [
        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u),
        30.0 * u * u * (1.0 - u) * (1.0 - u) / total,
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (total * total),
    ];
    for j in 0..6 {
        let amplitude = 1.0 + 0.2 * j as f64;
        let w = std::f64::consts::TAU * (0.05 + 0.01 * j as f64);
        // 0.1 g^3 with g = u (1 - u): at rest, and not accelerating, at both ends.
        let g = u * (1.0 - u);
        let wobble = 0.1 * g * g * g;
        let d_wobble = 0.3 * g * g * (1.0 - 2.0 * u) / total;
        let dd_wobble =
            0.1 * (6.0 * g * (1.0 - 2.0 * u) * (1.0 - 2.0 * u) - 6.0 * g * g) / (total * total);
        let (s, c) = (w * t).sin_cos();
        out[0][j] = -1.0 + amplitude * blend[0] + wobble * s;
        out[1][j] = amplitude * blend[1] + d_wobble * s + wobble * w * c;
        out[2][j] =
            amplitude * blend[2] + dd_wobble * s + 2.0 * d_wobble * w * c - wobble * w * w * s;
    }
    out
}

fn write_csv(path: &Path, points: usize, dt: f64) {
    let total = (points - 1) as f64 * dt;
    let mut text = String::from("time");
    for field in ["", ".velocity", ".acceleration"] {
        for j in 1..=6 {
            let _ = write!(text, ",joint{j}{field}");
        }
    }
    text.push('\n');
    for k in 0..points {
        let t = k as f64 * dt;
        let m = motion(t, total);
        let _ = write!(text, "{t}");
        for field in m {
            for x in field {
                let _ = write!(text, ",{x}");
            }
        }
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn write_yaml(path: &Path, points: usize, dt: f64) {
    let total = (points - 1) as f64 * dt;
    let mut text = String::from(
        "header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: ''\njoint_names:\n",
    );
    for j in 1..=6 {
        let _ = writeln!(text, "- joint{j}");
    }
    text.push_str("points:\n");
    for k in 0..points {
        let ns = (k as f64 * dt * 1e9).round() as u64;
        let t = ns as f64 * 1e-9;
        let m = motion(t, total);
        for (i, field) in ["positions", "velocities", "accelerations"]
            .iter()
            .enumerate()
        {
            let _ = writeln!(text, "{}{field}:", if i == 0 { "- " } else { "  " });
            for x in m[i] {
                let _ = writeln!(text, "  - {x}");
            }
        }
        let _ = writeln!(
            text,
            "  effort: []\n  time_from_start:\n    sec: {}\n    nanosec: {}",
            ns / 1_000_000_000,
            ns % 1_000_000_000
        );
    }
    text.push_str("---\n");
    std::fs::write(path, text).unwrap();
}

fn scenario_for(dir: &Path, file: &Path) -> PathBuf {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/arms/ur5e.urdf");
    let path = dir.join(format!(
        "{}.toml",
        file.file_stem().unwrap().to_string_lossy()
    ));
    std::fs::write(
        &path,
        format!(
            "[arm]\nurdf = \"{}\"\n[trajectory]\nfile = \"{}\"\n[limits]\nacceleration = 16.0\njerk = 150.0\n",
            urdf.display(),
            file.display()
        ),
    )
    .unwrap();
    path
}

fn main() {
    let dir =
        std::env::temp_dir().join(format!("armcheck-bench-trajectory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    println!(
        "trajectory files read and checked (exact kinematic maxima, torque), median of {RUNS} runs:"
    );
    for (points, kind) in [(100_000, "csv"), (10_000, "yaml")] {
        let file = dir.join(format!("ur5e-{points}.{kind}"));
        if kind == "csv" {
            write_csv(&file, points, 1e-3);
        } else {
            write_yaml(&file, points, 1e-3);
        }
        let bytes = std::fs::metadata(&file).unwrap().len();
        let sc = scenario::load(&scenario_for(&dir, &file)).expect("the bench scenario loads");
        let mut read = Vec::new();
        let mut checked = Vec::new();
        let mut samples = 0;
        let mut certified = String::new();
        let mut broken = String::new();
        for _ in 0..RUNS {
            let clock = Instant::now();
            std::hint::black_box(std::fs::read(&file).unwrap());
            read.push(clock.elapsed().as_secs_f64());
            let clock = Instant::now();
            let plan = run::trajectory(&sc).expect("the bench trajectory reads");
            checked.push(clock.elapsed().as_secs_f64());
            samples = plan.verification.torque_samples;
            certified =
                plan.verification
                    .torque_bound
                    .as_ref()
                    .map_or("no torque bound".into(), |b| {
                        format!(
                            "torque certified in {:.1} ms, {} items{}",
                            b.wall_time_s * 1e3,
                            b.spans,
                            if b.closed { "" } else { ", not closed" }
                        )
                    });
            broken = plan
                .verification
                .violations
                .first()
                .map_or("holds its limits".into(), |v| v.message.clone());
        }
        let (read, checked) = (median(read), median(checked));
        println!(
            "  {points:>7} points, {kind:<4} {:6.1} MiB: read and checked in {:7.1} ms ({:.2} us a point; {samples} torque samples; {certified}; {}), the bytes alone {:5.1} ms ({:.0}x less)",
            bytes as f64 / (1 << 20) as f64,
            checked * 1e3,
            checked / points as f64 * 1e6,
            broken,
            read * 1e3,
            checked / read
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
