//! The independent re-check of a plan: exact kinematic maxima, dense torque maxima, violations.
//!
//! Velocity, acceleration and jerk maxima are exact (closed form per segment). Torque has no
//! closed form: every segment is sampled at [`DENSE_SAMPLES_PER_SEGMENT`] evenly spaced points
//! and every local maximum of |τ_j| among them is refined by golden-section search to
//! [`MAXIMISER_TOL`] of the segment. This module does not optimise; it measures.

use crate::format;
use crate::limits::{PerQuantity, Quantity};
use crate::model::Arm;
use crate::plan::problem::Problem;
use crate::plan::trajectory::{JointValues, Trajectory};
use crate::tolerance::{DENSE_SAMPLES_PER_SEGMENT, LIMIT_REL_TOL, MAXIMISER_TOL};

/// The largest |value| of one quantity of one joint over the whole plan, and where. A value
/// that could not be computed (not finite) is NaN here and `null` in JSON, never 0.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Peak {
    /// The maximum of |value| (SI).
    pub value: f64,
    /// Segment (0-based) where it occurs.
    pub segment: usize,
    /// Time (s) where it occurs (for jerk, the segment's start).
    pub time: f64,
}

/// What a violation is of (in JSON: the quantity's name, or `interval`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounded {
    /// A joint quantity against its limit.
    Limit(Quantity),
    /// A knot interval against `min_interval`.
    Interval,
    /// A joint position against its lower or upper limit.
    Position,
}

impl Bounded {
    /// Name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Bounded::Limit(q) => q.name(),
            Bounded::Interval => "interval",
            Bounded::Position => "position",
        }
    }

    /// SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Bounded::Limit(q) => q.unit(),
            Bounded::Interval => "s",
            Bounded::Position => "rad",
        }
    }
}

impl serde::Serialize for Bounded {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// A quantity over its limit (or not finite).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Violation {
    /// Joint (1-based); 0 for an interval.
    pub joint: usize,
    /// What.
    pub quantity: Bounded,
    /// Its value (SI); NaN (`null`) when it is not finite.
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
    /// Per quantity, max |value| per joint (torque: dense, refined).
    pub max: PerQuantity<Vec<Peak>>,
    /// The shortest interval (s) and its index (0-based).
    pub shortest_interval: (f64, usize),
    /// Per joint, its smallest and largest position over the plan (exact), where the joint
    /// has position limits; empty when none has.
    pub position: Vec<Option<[Peak; 2]>>,
    /// Everything over its limit by more than [`LIMIT_REL_TOL`], or not finite.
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
        // A torque that is not finite somewhere is the segment's maximum: NaN, never skipped.
        if let Some(k) = (0..=samples).find(|&k| !v(k).is_finite()) {
            peaks.push(TorquePeak {
                joint: j,
                segment: i,
                s: k as f64 / samples as f64,
                value: f64::NAN,
            });
            continue;
        }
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

/// Re-checks the plan `traj` of `problem`: maxima of every quantity and every violation. A
/// maximum that is not finite anywhere stays NaN (a violation), whatever the other samples say.
pub fn verify(problem: &Problem, traj: &Trajectory<f64>) -> Verification {
    let nj = problem.num_joints();
    let ns = traj.num_segments();
    let knots = traj.knot_times();
    let zero = Peak {
        value: 0.0,
        segment: 0,
        time: 0.0,
    };
    let mut max = PerQuantity::from_fn(|_| vec![zero; nj]);
    let update = |peak: &mut Peak, value: f64, segment: usize, time: f64| {
        if peak.value.is_nan() {
            return;
        }
        if value.is_nan() || value > peak.value {
            *peak = Peak {
                value: if value.is_nan() { f64::NAN } else { value },
                segment,
                time,
            };
        }
    };
    for i in 0..ns {
        let h = traj.intervals()[i];
        for j in 0..nj {
            let p = traj.joint(j).segment_peaks(i);
            update(
                &mut max.velocity[j],
                p.velocity,
                i,
                knots[i] + p.velocity_at * h,
            );
            update(
                &mut max.acceleration[j],
                p.acceleration,
                i,
                knots[i] + p.acceleration_at * h,
            );
            update(&mut max.jerk[j], p.jerk, i, knots[i]);
        }
        for peak in torque_peaks(&problem.arm, traj, i, DENSE_SAMPLES_PER_SEGMENT) {
            update(
                &mut max.torque[peak.joint],
                peak.value,
                i,
                traj.time_of(i, peak.s),
            );
        }
    }
    let mut violations = Vec::new();
    for (quantity, limit) in problem.limits.iter() {
        let Some(limit) = limit else { continue };
        for j in 0..nj {
            let p = max[quantity][j];
            if exceeds(p.value, limit[j]) {
                violations.push(violation(
                    j + 1,
                    Bounded::Limit(quantity),
                    problem.arm.is_prismatic(j),
                    p,
                    limit[j],
                    &knots,
                ));
            }
        }
    }
    // Positions: exact per segment (the ends and the roots of the velocity).
    let mut position = Vec::new();
    for (j, limits) in problem.position.iter().enumerate() {
        let Some([lo, hi]) = *limits else {
            position.push(None);
            continue;
        };
        let mut range = [
            Peak {
                value: f64::INFINITY,
                segment: 0,
                time: 0.0,
            },
            Peak {
                value: f64::NEG_INFINITY,
                segment: 0,
                time: 0.0,
            },
        ];
        for i in 0..ns {
            let [(qmin, smin), (qmax, smax)] = traj.joint(j).position_range(i);
            for (k, q, s) in [(0, qmin, smin), (1, qmax, smax)] {
                let better = if k == 0 {
                    q < range[0].value
                } else {
                    q > range[1].value
                };
                if q.is_nan() || (better && !range[k].value.is_nan()) {
                    range[k] = Peak {
                        value: q,
                        segment: i,
                        time: traj.time_of(i, s),
                    };
                }
            }
        }
        let tol = LIMIT_REL_TOL * (hi - lo);
        for (k, bound, over) in [(1, hi, range[1].value - hi), (0, lo, lo - range[0].value)] {
            // A NaN excess (a position that is not finite) is a violation too.
            if over.is_nan() || over > tol {
                let p = range[k];
                let prismatic = problem.arm.is_prismatic(j);
                let mut v = violation(j + 1, Bounded::Position, prismatic, p, bound, &knots);
                let side = if k == 1 {
                    "above its upper"
                } else {
                    "below its lower"
                };
                let unit = if prismatic { "m" } else { "rad" };
                v.message = if p.value.is_finite() {
                    format!(
                        "joint {}: position {} {unit} is {side} limit {} {unit} by {} {unit} on segment {} (t = {}-{} s, worst at t = {} s)",
                        j + 1,
                        format::num(p.value),
                        format::num(bound),
                        format::digits(over, 5),
                        p.segment + 1,
                        format::time(v.segment_time[0]),
                        format::time(v.segment_time[1]),
                        format::time(p.time)
                    )
                } else {
                    format!(
                        "joint {}: position is not finite on segment {}: it cannot be checked against its limits",
                        j + 1,
                        p.segment + 1
                    )
                };
                violations.push(v);
            }
        }
        position.push(Some(range));
    }
    let h_min = problem.min_interval;
    let mut shortest = (f64::INFINITY, 0);
    for (i, &h) in traj.intervals().iter().enumerate() {
        if h < shortest.0 {
            shortest = (h, i);
        }
        if h < h_min * (1.0 - LIMIT_REL_TOL) {
            let p = Peak {
                value: h,
                segment: i,
                time: knots[i],
            };
            let mut v = violation(0, Bounded::Interval, false, p, h_min, &knots);
            v.message = format!(
                "interval {}: {} s is below min_interval {} s (t = {}-{} s)",
                i + 1,
                format::num(h),
                format::num(h_min),
                format::time(knots[i]),
                format::time(knots[i + 1])
            );
            violations.push(v);
        }
    }
    if position.iter().all(Option::is_none) {
        position.clear();
    }
    Verification {
        max,
        shortest_interval: shortest,
        position,
        violations,
    }
}

/// Whether `value` exceeds `limit` beyond [`LIMIT_REL_TOL`]; a value that is not finite always
/// does (it cannot be shown to hold).
pub fn exceeds(value: f64, limit: f64) -> bool {
    !(value.is_finite() && value <= limit * (1.0 + LIMIT_REL_TOL))
}

fn violation(
    joint: usize,
    quantity: Bounded,
    prismatic: bool,
    p: Peak,
    limit: f64,
    knots: &[f64],
) -> Violation {
    let seg = [knots[p.segment], knots[p.segment + 1]];
    let unit = match quantity {
        Bounded::Limit(q) => q.unit_for(prismatic),
        Bounded::Position if prismatic => "m",
        _ => quantity.unit(),
    };
    let message = if p.value.is_finite() {
        let over = 100.0 * (p.value / limit - 1.0);
        format!(
            "joint {joint}: {} {} {unit} exceeds limit {} {unit} by {} % on segment {} (t = {}-{} s, worst at t = {} s)",
            quantity.name(),
            format::num(p.value),
            format::num(limit),
            format::digits(over, 5),
            p.segment + 1,
            format::time(seg[0]),
            format::time(seg[1]),
            format::time(p.time)
        )
    } else {
        format!(
            "joint {joint}: {} is not finite on segment {} (t = {}-{} s): it cannot be checked against its limit {} {unit}",
            quantity.name(),
            p.segment + 1,
            format::time(seg[0]),
            format::time(seg[1]),
            format::num(limit)
        )
    };
    Violation {
        joint,
        quantity,
        value: p.value,
        limit,
        segment: p.segment,
        segment_time: seg,
        time: p.time,
        message,
    }
}
