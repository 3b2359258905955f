//! The independent re-check of a plan: exact kinematic maxima, dense torque maxima, violations.
//!
//! Velocity, acceleration and jerk maxima are exact (closed form per segment). Torque has no
//! closed form: every segment is sampled at [`DENSE_SAMPLES_PER_SEGMENT`] evenly spaced points
//! and every local maximum of |τ_j| among them is refined by golden-section search to
//! [`MAXIMISER_TOL`] of the segment. This module does not optimise; it measures.

use crate::model::Arm;
use crate::plan::trajectory::{JointValues, Trajectory};
use crate::scenario::Scenario;
use crate::tolerance::{DENSE_SAMPLES_PER_SEGMENT, LIMIT_REL_TOL, MAXIMISER_TOL};

/// A limited quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Joint velocity.
    Velocity,
    /// Joint acceleration.
    Acceleration,
    /// Joint jerk.
    Jerk,
    /// Joint torque.
    Torque,
    /// A knot interval (against `min_interval`).
    Interval,
}

impl Quantity {
    /// Name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Velocity => "velocity",
            Quantity::Acceleration => "acceleration",
            Quantity::Jerk => "jerk",
            Quantity::Torque => "torque",
            Quantity::Interval => "interval",
        }
    }

    /// SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Velocity => "rad/s",
            Quantity::Acceleration => "rad/s^2",
            Quantity::Jerk => "rad/s^3",
            Quantity::Torque => "N m",
            Quantity::Interval => "s",
        }
    }
}

/// The largest |value| of one quantity of one joint over the whole plan, and where.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Peak {
    /// The maximum of |value| (SI).
    pub value: f64,
    /// Segment (0-based) where it occurs.
    pub segment: usize,
    /// Time (s) where it occurs (for jerk, the segment's start).
    pub time: f64,
}

/// A quantity over its limit.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Violation {
    /// Joint (1-based); 0 for an interval.
    pub joint: usize,
    /// What.
    pub quantity: Quantity,
    /// Its value (SI).
    pub value: f64,
    /// The limit (SI).
    pub limit: f64,
    /// Segment (0-based).
    pub segment: usize,
    /// Start and end time of the segment (s).
    pub segment_time: [f64; 2],
    /// Time of the worst point (s).
    pub time: f64,
    /// A sentence for people.
    pub message: String,
}

/// Per-joint maxima and the violations of a plan.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Verification {
    /// max |velocity| per joint.
    pub velocity: Vec<Peak>,
    /// max |acceleration| per joint.
    pub acceleration: Vec<Peak>,
    /// max |jerk| per joint.
    pub jerk: Vec<Peak>,
    /// max |torque| per joint (dense, refined).
    pub torque: Vec<Peak>,
    /// Everything over its limit by more than [`LIMIT_REL_TOL`].
    pub violations: Vec<Violation>,
}

/// A local maximum of |τ_j| on one segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorquePeak {
    /// Joint (0-based).
    pub joint: usize,
    /// Segment (0-based).
    pub segment: usize,
    /// Fraction of the segment.
    pub s: f64,
    /// |τ_j| there (N m).
    pub value: f64,
}

/// Joint torques (N m) on segment `i` at fraction `s`.
pub fn torque_at(arm: &Arm, traj: &Trajectory<f64>, i: usize, s: f64) -> JointValues<f64> {
    let st = traj.state(i, s);
    let mut tau: JointValues<f64> = smallvec::smallvec![0.0; arm.num_joints()];
    arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
    tau
}

/// Every local maximum of |τ_j| on segment `i`, for every joint, found on `samples` evenly spaced
/// points and refined by golden-section search.
pub fn torque_peaks(
    arm: &Arm,
    traj: &Trajectory<f64>,
    i: usize,
    samples: usize,
) -> Vec<TorquePeak> {
    let nj = arm.num_joints();
    let grid: Vec<JointValues<f64>> = (0..=samples)
        .map(|k| torque_at(arm, traj, i, k as f64 / samples as f64))
        .collect();
    let mut peaks = Vec::new();
    for j in 0..nj {
        let v = |k: usize| grid[k][j].abs();
        for k in 0..=samples {
            let left = if k == 0 { f64::NEG_INFINITY } else { v(k - 1) };
            let right = if k == samples {
                f64::NEG_INFINITY
            } else {
                v(k + 1)
            };
            if v(k) >= left && v(k) > right {
                let lo = (k.saturating_sub(1)) as f64 / samples as f64;
                let hi = ((k + 1).min(samples)) as f64 / samples as f64;
                let f = |s: f64| torque_at(arm, traj, i, s)[j].abs();
                let (s, value) = golden_max(f, lo, hi, k as f64 / samples as f64, v(k));
                peaks.push(TorquePeak {
                    joint: j,
                    segment: i,
                    s,
                    value,
                });
            }
        }
    }
    peaks
}

/// Maximises `f` on [lo, hi] by golden-section search; keeps the incumbent `(x0, f0)` if the
/// search finds nothing better (a maximum at an end of the bracket).
fn golden_max(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, x0: f64, f0: f64) -> (f64, f64) {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;
    let mut best = (x0, f0);
    let mut x1 = hi - INV_PHI * (hi - lo);
    let mut x2 = lo + INV_PHI * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > MAXIMISER_TOL {
        if f1 > f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - INV_PHI * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + INV_PHI * (hi - lo);
            f2 = f(x2);
        }
    }
    for (x, fx) in [(x1, f1), (x2, f2)] {
        if fx > best.1 {
            best = (x, fx);
        }
    }
    best
}

/// Re-checks the plan `traj` of `scenario`: maxima of every quantity and every violation.
pub fn verify(scenario: &Scenario, traj: &Trajectory<f64>) -> Verification {
    let nj = scenario.num_joints();
    let ns = traj.num_segments();
    let knots = traj.knot_times();
    let zero = Peak {
        value: 0.0,
        segment: 0,
        time: 0.0,
    };
    let mut velocity = vec![zero; nj];
    let mut acceleration = vec![zero; nj];
    let mut jerk = vec![zero; nj];
    let mut torque = vec![zero; nj];
    let mut violations = Vec::new();
    let update = |peak: &mut Peak, value: f64, segment: usize, time: f64| {
        if value > peak.value {
            *peak = Peak {
                value,
                segment,
                time,
            };
        }
    };
    for i in 0..ns {
        for j in 0..nj {
            let p = traj.joint(j).segment_peaks(i);
            let h = traj.intervals()[i];
            update(
                &mut velocity[j],
                p.velocity,
                i,
                knots[i] + p.velocity_at * h,
            );
            update(
                &mut acceleration[j],
                p.acceleration,
                i,
                knots[i] + p.acceleration_at * h,
            );
            update(&mut jerk[j], p.jerk, i, knots[i]);
        }
        for peak in torque_peaks(&scenario.arm, traj, i, DENSE_SAMPLES_PER_SEGMENT) {
            update(
                &mut torque[peak.joint],
                peak.value,
                i,
                traj.time_of(i, peak.s),
            );
        }
    }
    let limits = &scenario.limits;
    let checks = [
        (Quantity::Velocity, &velocity, &limits.velocity),
        (Quantity::Acceleration, &acceleration, &limits.acceleration),
        (Quantity::Jerk, &jerk, &limits.jerk),
        (Quantity::Torque, &torque, &limits.torque),
    ];
    for (quantity, peaks, limit) in checks {
        let Some(limit) = limit else { continue };
        for j in 0..nj {
            let p = peaks[j];
            if exceeds(p.value, limit[j]) {
                violations.push(violation(j + 1, quantity, p, limit[j], &knots));
            }
        }
    }
    let h_min = scenario.plan.min_interval;
    for (i, &h) in traj.intervals().iter().enumerate() {
        if h < h_min * (1.0 - LIMIT_REL_TOL) {
            let p = Peak {
                value: h,
                segment: i,
                time: knots[i],
            };
            let mut v = violation(0, Quantity::Interval, p, h_min, &knots);
            v.message = format!(
                "interval {}: {:.6} s is below min_interval {} s (t = {:.4}-{:.4} s)",
                i + 1,
                h,
                h_min,
                knots[i],
                knots[i + 1]
            );
            violations.push(v);
        }
    }
    Verification {
        velocity,
        acceleration,
        jerk,
        torque,
        violations,
    }
}

/// Whether `value` exceeds `limit` beyond [`LIMIT_REL_TOL`].
pub fn exceeds(value: f64, limit: f64) -> bool {
    value > limit * (1.0 + LIMIT_REL_TOL)
}

fn violation(joint: usize, quantity: Quantity, p: Peak, limit: f64, knots: &[f64]) -> Violation {
    let seg = [knots[p.segment], knots[p.segment + 1]];
    let unit = quantity.unit();
    let over = 100.0 * (p.value / limit - 1.0);
    Violation {
        joint,
        quantity,
        value: p.value,
        limit,
        segment: p.segment,
        segment_time: seg,
        time: p.time,
        message: format!(
            "joint {joint}: {} {} {unit} exceeds limit {} {unit} by {over:.3} % on segment {} (t = {:.4}-{:.4} s, worst at t = {:.4} s)",
            quantity.name(),
            significant(p.value),
            significant(limit),
            p.segment + 1,
            seg[0],
            seg[1],
            p.time
        ),
    }
}

/// `x` with 7 significant digits, trailing zeros trimmed (for messages and tables).
pub fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let decimals = (6 - x.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}
