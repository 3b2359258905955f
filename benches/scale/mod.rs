//! Generated planning problems at the scale of real paths: a smooth random path of N via
//! points for a 2R arm under gravity (P2's arm) or a horizontal 3R arm (P3's), with velocity,
//! acceleration, jerk and torque limits, deterministic from a seed.
//!
//! The path is a sum of three random sinusoids per joint sampled at N points (so the points
//! get denser, not the motion wilder, as N grows). Velocity, acceleration and jerk limits are
//! 0.6 of a slow reference timing's maxima; the torque limit is 0.85 of the torque the plan
//! under those limits alone needs (at least 1.2 times gravity's hold at any via point), so
//! every kind can bind on the optimum; the benchmarks print which kinds do.

use std::path::Path;

use armcheck::plan::{self, Splines};
use armcheck::scenario::{self, Scenario};
use armcheck::trajectory::Trajectory;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The arm's `links = [...]` TOML and its gravity.
fn arm(joints: usize) -> (&'static str, f64) {
    match joints {
        2 => (
            "{ length = 4.0, mass = 2.0, com = 4.0, inertia = 0.0 },\n  { length = 1.5, mass = 1.0, com = 1.5, inertia = 0.0 },",
            9.81,
        ),
        3 => (
            "{ length = 2.080, mass = 25.0, com = 1.040, inertia = 9.013 },\n  { length = 2.080, mass = 25.0, com = 1.040, inertia = 9.013 },\n  { length = 0.430, mass = 5.0, com = 0.215, inertia = 0.077 },",
            0.0,
        ),
        _ => panic!("a 2R or a 3R arm"),
    }
}

/// The scenario file (TOML) of the path of `points` via points for the `joints`-joint arm
/// from `seed`.
pub fn path_scenario(joints: usize, points: usize, seed: u64) -> String {
    let body = |limits: &str| scenario_text(joints, points, seed, limits);
    // A slow reference timing: 0.5 s per point, the ends 1 s.
    let loose = body("");
    let sc = scenario::parse(&loose, Path::new("generated.toml")).expect("generated scenario");
    let mut h = vec![0.5; points + 1];
    h[0] = 1.0;
    h[points] = 1.0;
    let traj = Splines::new(&sc.points, &h).expect("reference timing");
    let v = plan::verify(&sc.problem(), &Trajectory::try_from(&traj).expect("finite"));
    let of = |peaks: &[plan::Peak], f: f64| {
        toml_list(&peaks.iter().map(|p| f * p.value).collect::<Vec<_>>())
    };
    let kinematic = format!(
        "velocity = {}\nacceleration = {}\njerk = {}\n",
        of(&v.max.velocity, KINEMATIC_FRACTION),
        of(&v.max.acceleration, KINEMATIC_FRACTION),
        of(&v.max.jerk, KINEMATIC_FRACTION),
    );
    // The torque limit: below what the kinematically limited optimum needs, above gravity's
    // hold at every point with a margin.
    let sc = scenario::parse(&body(&kinematic), Path::new("generated.toml"))
        .expect("generated scenario");
    let fast = plan::plan(&sc).expect("plans");
    let gravity_hold = gravity_torque(&sc);
    let torque: Vec<f64> = fast
        .verification
        .max
        .torque
        .iter()
        .zip(&gravity_hold)
        .map(|(p, g)| (TORQUE_FRACTION * p.value).max(GRAVITY_MARGIN * g))
        .collect();
    body(&format!("{kinematic}torque = {}\n", toml_list(&torque)))
}

/// The scenario text of the path with `limits` (the `[limits]` table's lines), not loaded:
/// `path_scenario` with no limits, for paths beyond the loader's bound
/// (`tests/reference/route.py` sets their limits by the same rules).
pub fn scenario_text(joints: usize, points: usize, seed: u64, limits: &str) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((joints as u64) << 32));
    let waves: Vec<[(f64, f64, f64); 3]> = (0..joints)
        .map(|_| {
            [1.0, 2.0, 3.0].map(|f| {
                (
                    rng.random_range(0.2..0.6) / f,
                    f,
                    rng.random_range(0.0..std::f64::consts::TAU),
                )
            })
        })
        .collect();
    let base: Vec<f64> = (0..joints).map(|j| [0.3, 1.2, -0.5][j]).collect();
    let path: Vec<Vec<f64>> = (0..points)
        .map(|i| {
            let u = i as f64 / (points - 1) as f64;
            (0..joints)
                .map(|j| {
                    base[j]
                        + waves[j]
                            .iter()
                            .map(|&(a, f, p)| {
                                a * ((std::f64::consts::TAU * f * u + p).sin() - p.sin())
                            })
                            .sum::<f64>()
                })
                .collect()
        })
        .collect();
    let (links, gravity) = arm(joints);
    let name = format!("path-{joints}r-{points}");
    let pts: Vec<String> = path
        .iter()
        .map(|p| format!("  {},", toml_list(p)))
        .collect();
    format!(
        "name = \"{name}\"\ndescription = \"generated: smooth random path, seed {seed}\"\n\n[arm]\ngravity = {gravity:?}\nlinks = [\n  {links}\n]\n\n[path]\npoints = [\n{}\n]\n\n[limits]\n{limits}\n[plan]\nmin_interval = 0.01\n\n[sim]\nenabled = false\n",
        pts.join("\n")
    )
}

/// Velocity, acceleration and jerk limits as a fraction of the slow reference timing's maxima.
const KINEMATIC_FRACTION: f64 = 0.6;
/// The torque limit as a fraction of what the plan under the kinematic limits alone needs.
const TORQUE_FRACTION: f64 = 0.85;
/// The torque limit is at least this multiple of the largest gravity torque at a via point.
const GRAVITY_MARGIN: f64 = 1.2;

/// The largest gravity torque per joint over the via points (held at rest).
fn gravity_torque(sc: &Scenario) -> Vec<f64> {
    let mut out = vec![0.0f64; sc.num_joints()];
    for p in &sc.points {
        for (o, g) in out.iter_mut().zip(sc.arm.gravity_torque(p).iter()) {
            *o = o.max(g.abs());
        }
    }
    out
}

/// `xs` as a TOML array, every number exactly (Rust's shortest round-trip form).
fn toml_list(xs: &[f64]) -> String {
    let items: Vec<String> = xs.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The kinds of limit that bind on `plan` (some joint within 1e-6 of its limit).
pub fn active_kinds(sc: &Scenario, plan: &plan::Plan) -> Vec<&'static str> {
    let problem = sc.problem();
    let traj = Splines::new(&sc.points, &plan.intervals).expect("planned intervals");
    let v = plan::verify(&problem, &Trajectory::try_from(&traj).expect("finite"));
    let mut out = Vec::new();
    for (q, limit) in sc.limits.iter() {
        let Some(limit) = limit else { continue };
        if v.max[q]
            .iter()
            .zip(limit)
            .any(|(p, l)| p.value >= l * (1.0 - 1e-6))
        {
            out.push(q.name());
        }
    }
    out
}
