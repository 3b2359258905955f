//! The independent re-check of a trajectory, planned or given: exact kinematic maxima, dense
//! torque maxima, violations.
//!
//! It works on the piecewise-polynomial [`Trajectory`] alone, whatever made it. Position,
//! velocity, acceleration and jerk maxima are exact: each segment is a polynomial of degree at
//! most 5, and the extrema of its derivatives are at the segment's ends or at roots found by
//! [`Polynomial::max_abs`](crate::trajectory::Polynomial::max_abs). Where the interpolation
//! makes a derivative jump at a knot ([`Trajectory::jumps`]), the next one is unbounded there:
//! its maximum is infinite and breaks any finite limit, with the jump's size in the message.
//!
//! Torque has no closed form: each segment is sampled at evenly spaced points, as many as its
//! motion needs ([`torque_samples`]: up to [`DENSE_SAMPLES_PER_SEGMENT`] on a planned segment,
//! a few on a 1 ms one), and each local maximum of |τ_j| that could matter (within
//! [`REFINE_FRACTION`] of the joint's sampled maximum or of its limit) is refined by
//! golden-section search to [`MAXIMISER_TOL`] of the segment. This module does not optimise;
//! it measures.

use crate::format;
use crate::limits::{PerQuantity, Quantity};
use crate::model::Arm;
use crate::problem::Problem;
use crate::tolerance::{
    CONTINUITY_REL_TOL, DENSE_SAMPLES_PER_SEGMENT, LIMIT_REL_TOL, MAXIMISER_TOL,
    MIN_TORQUE_SAMPLES, REFINE_FRACTION, TORQUE_SAMPLE_ANGLE,
};
use crate::trajectory::{ArmState, JointValues, Jump, Trajectory};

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

impl Peak {
    /// Where it is on `traj`: its segment (within the trajectory's) and fraction.
    pub fn place(&self, traj: &Trajectory) -> (usize, f64) {
        let i = self.segment.min(traj.num_segments() - 1);
        (i, traj.fraction_of(i, self.time))
    }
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
    /// The joint's name; empty for an interval.
    pub joint_name: String,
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
    /// Velocity and acceleration jumps of the interpolation (each makes the next derivative
    /// unbounded at its knot).
    pub jumps: Vec<Jump>,
    /// Torque samples evaluated (before refinement), over every segment.
    pub torque_samples: usize,
    /// Proven bounds on every joint's max |torque| (interval branch and bound over every
    /// segment, seeded with the sampled maxima), where every torque maximum is finite.
    pub torque_bound: Option<crate::certify::TorqueBound>,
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

/// What the torque finders evaluate: the state of every joint on a segment at a fraction (the
/// planner's spline and the [`Trajectory`] both are one).
pub trait SegmentStates {
    /// The state on segment `i` at fraction `s`.
    fn state_at(&self, i: usize, s: f64) -> ArmState<f64>;
}

impl SegmentStates for Trajectory {
    fn state_at(&self, i: usize, s: f64) -> ArmState<f64> {
        self.state(i, s)
    }
}

/// Joint torques (N m) on segment `i` at fraction `s`.
pub fn torque_at(arm: &Arm, traj: &impl SegmentStates, i: usize, s: f64) -> JointValues<f64> {
    let st = traj.state_at(i, s);
    let mut tau: JointValues<f64> = smallvec::smallvec![0.0; arm.num_joints()];
    arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
    tau
}

/// Every local maximum of |τ_j| on segment `i`, for every joint, found on `samples` evenly spaced
/// points and refined by golden-section search.
pub fn torque_peaks(
    arm: &Arm,
    traj: &impl SegmentStates,
    i: usize,
    samples: usize,
) -> Vec<TorquePeak> {
    let grid: Vec<JointValues<f64>> = (0..=samples)
        .map(|k| torque_at(arm, traj, i, k as f64 / samples as f64))
        .collect();
    let mut peaks = Vec::new();
    for j in 0..arm.num_joints() {
        segment_peaks(arm, traj, i, &grid, j, &mut peaks);
    }
    peaks
}

/// The local maxima of |τ_j| among `grid` (segment `i`'s samples), each refined; a torque that
/// is not finite somewhere is the segment's maximum (NaN), never skipped.
fn segment_peaks(
    arm: &Arm,
    traj: &impl SegmentStates,
    i: usize,
    grid: &[JointValues<f64>],
    j: usize,
    peaks: &mut Vec<TorquePeak>,
) {
    let samples = grid.len() - 1;
    let v = |k: usize| grid[k][j].abs();
    if let Some(peak) = not_finite(grid, i, j) {
        peaks.push(peak);
        return;
    }
    for k in 0..=samples {
        let left = if k == 0 { f64::NEG_INFINITY } else { v(k - 1) };
        let right = if k == samples {
            f64::NEG_INFINITY
        } else {
            v(k + 1)
        };
        if v(k) >= left && v(k) > right {
            peaks.push(refine_peak(arm, traj, i, samples, k, j, v(k)));
        }
    }
}

/// Where joint `j`'s torque among segment `i`'s samples `grid` is first not finite: then it is
/// the segment's maximum (NaN), never skipped.
fn not_finite(grid: &[JointValues<f64>], i: usize, j: usize) -> Option<TorquePeak> {
    let samples = grid.len() - 1;
    let k = (0..=samples).find(|&k| !grid[k][j].is_finite())?;
    Some(TorquePeak {
        joint: j,
        segment: i,
        s: k as f64 / samples as f64,
        value: f64::NAN,
    })
}

/// The local maximum of |τ_j| around sample `k` (value `vk`) of segment `i`'s `samples`
/// intervals, refined by golden-section search between its neighbours. At an end of the
/// segment the sample itself is the maximum unless |τ| still rises into the segment: one probe
/// a quarter of the way to the next sample tells, and only then is it refined.
fn refine_peak(
    arm: &Arm,
    traj: &impl SegmentStates,
    i: usize,
    samples: usize,
    k: usize,
    j: usize,
    vk: f64,
) -> TorquePeak {
    let x0 = k as f64 / samples as f64;
    let interior = k > 0 && k < samples;
    let end_rises = || {
        let probe = if k == 0 {
            0.25 / samples as f64
        } else {
            1.0 - 0.25 / samples as f64
        };
        torque_at(arm, traj, i, probe)[j].abs() > vk
    };
    if !(interior || end_rises()) {
        return TorquePeak {
            joint: j,
            segment: i,
            s: x0,
            value: vk,
        };
    }
    let lo = (k.saturating_sub(1)) as f64 / samples as f64;
    let hi = ((k + 1).min(samples)) as f64 / samples as f64;
    let f = |s: f64| torque_at(arm, traj, i, s)[j].abs();
    let (s, value) = golden_max(f, lo, hi, x0, vk);
    TorquePeak {
        joint: j,
        segment: i,
        s,
        value,
    }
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

/// How many intervals a segment is sampled at for torque, given its `motion`: one per
/// [`TORQUE_SAMPLE_ANGLE`] of motion of its most-moving joint, from [`MIN_TORQUE_SAMPLES`] to
/// [`DENSE_SAMPLES_PER_SEGMENT`]. The motion is the total variation on the segment of the
/// position, of the velocity times the segment's duration and of the acceleration times its
/// square (the fraction's polynomial and its first two derivatives, all in rad): what the
/// torque depends on, made an angle. A planned segment moving a joint a radian gets the dense
/// grid; a 1 ms segment of a sampled file the fewest, its motion nearly a straight line in
/// joint space and its torque nearly affine.
pub fn torque_samples(motion: f64) -> usize {
    let wanted = motion / TORQUE_SAMPLE_ANGLE;
    if !wanted.is_finite() {
        return DENSE_SAMPLES_PER_SEGMENT;
    }
    (wanted.ceil() as usize).clamp(MIN_TORQUE_SAMPLES, DENSE_SAMPLES_PER_SEGMENT)
}

/// One joint's motion on one segment: its polynomial and first three derivatives (in the
/// fraction), each with the roots of the next, which place all their extrema.
struct SegmentMotion {
    p: [crate::trajectory::Polynomial; 4],
    roots: [crate::trajectory::polynomial::Roots; 4],
}

impl SegmentMotion {
    fn new(p: &crate::trajectory::Polynomial) -> Self {
        let d1 = p.derivative();
        let d2 = d1.derivative();
        let d3 = d2.derivative();
        let roots = [
            d1.sign_changes(),
            d2.sign_changes(),
            d3.sign_changes(),
            d3.derivative().sign_changes(),
        ];
        Self {
            p: [*p, d1, d2, d3],
            roots,
        }
    }

    /// max |derivative d| and where (NaN where not finite).
    fn max_abs(&self, d: usize) -> (f64, f64) {
        self.p[d].max_abs_given(self.roots[d])
    }

    /// Total variation of derivative `d` over the segment.
    fn variation(&self, d: usize) -> f64 {
        self.p[d].variation_given(self.roots[d])
    }

    /// The position's [(min, at), (max, at)].
    fn range(&self) -> [(f64, f64); 2] {
        self.p[0].range_given(self.roots[0])
    }
}

/// Re-checks the trajectory `traj` against `problem`'s limits: maxima of every quantity, jumps,
/// positions, intervals and every violation. A maximum that is not finite anywhere stays NaN
/// (a violation), whatever the other samples say; one made unbounded by a jump is infinite.
pub fn verify(problem: &Problem, traj: &Trajectory) -> Verification {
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
        if peak.value.is_nan() || peak.value == f64::INFINITY {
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
    // Kinematics, exact, and each segment's motion (its torque sample count); position
    // ranges where a joint has limits.
    let limited: Vec<bool> = (0..nj)
        .map(|j| problem.position.get(j).is_some_and(Option::is_some))
        .collect();
    let mut ranges: Vec<Vec<[(f64, f64); 2]>> = vec![Vec::new(); nj];
    let mut samples = Vec::with_capacity(ns);
    for i in 0..ns {
        let h = traj.intervals()[i];
        let mut motion = 0.0f64;
        for j in 0..nj {
            let m = SegmentMotion::new(traj.polynomial(j, i));
            for (d, quantity, scale) in [
                (1, Quantity::Velocity, h),
                (2, Quantity::Acceleration, h * h),
                (3, Quantity::Jerk, h * h * h),
            ] {
                let (value, s) = m.max_abs(d);
                update(&mut max[quantity][j], value / scale, i, knots[i] + s * h);
            }
            motion = motion.max(m.variation(0) + m.variation(1) + m.variation(2));
            if limited[j] {
                ranges[j].push(m.range());
            }
        }
        samples.push(torque_samples(motion));
    }
    // A jump in one derivative makes the next ones unbounded at its knot; a velocity jump
    // also the torque of every joint its impulse M(q) dv reaches.
    let unbounded = unbounded(problem, traj);
    for u in &unbounded {
        max[u.quantity][u.joint] = Peak {
            value: f64::INFINITY,
            segment: u.knot.min(ns - 1),
            time: u.time,
        };
    }
    // Torque: sampled per segment; every local maximum that could matter (within
    // REFINE_FRACTION of the joint's largest sample so far, or of its limit) is kept, and once
    // the largest samples are known, those still within it are refined.
    let torque_limit = problem.limits.torque.as_ref();
    let floor = |j: usize, sampled: f64| {
        torque_limit.map_or(sampled, |l| sampled.min(l[j])) * (1.0 - REFINE_FRACTION)
    };
    let mut torque_samples_total = 0;
    let mut sampled_max = vec![0.0f64; nj];
    let mut peaks = Vec::new();
    // Where the state is continuous (no jump at the knot), a segment's first sample is the
    // previous one's last, and a local maximum there is judged on both sides of the knot.
    let mut jump_at = vec![false; ns + 1];
    for x in traj.jumps() {
        jump_at[x.knot] = true;
    }
    // (segment, sample, intervals, joint, value)
    let mut candidates: Vec<(usize, usize, usize, usize, f64)> = Vec::new();
    let mut grid: Vec<JointValues<f64>> = Vec::new();
    let mut previous: Vec<JointValues<f64>> = Vec::new();
    for (i, &n) in samples.iter().enumerate() {
        let shared = i > 0 && !jump_at[i] && !previous.is_empty();
        std::mem::swap(&mut grid, &mut previous);
        grid.clear();
        let first = if shared {
            grid.push(previous[previous.len() - 1].clone());
            1
        } else {
            0
        };
        torque_samples_total += n + 1 - first;
        grid.extend((first..=n).map(|k| torque_at(&problem.arm, traj, i, k as f64 / n as f64)));
        // The knot after this segment: its sample belongs to the next segment when shared.
        let last = if i + 1 < ns && !jump_at[i + 1] {
            n - 1
        } else {
            n
        };
        for j in 0..nj {
            let v = |k: usize| grid[k][j].abs();
            if let Some(peak) = not_finite(&grid, i, j) {
                peaks.push(peak);
                continue;
            }
            for k in 0..=n {
                sampled_max[j] = sampled_max[j].max(v(k));
            }
            let keep = floor(j, sampled_max[j]);
            for k in 0..=last {
                let left = match k {
                    0 if shared => previous[previous.len() - 2][j].abs(),
                    0 => f64::NEG_INFINITY,
                    _ => v(k - 1),
                };
                let right = if k == n { f64::NEG_INFINITY } else { v(k + 1) };
                if v(k) >= left && v(k) > right && v(k) >= keep {
                    if k == 0 && shared {
                        // The maximum may lie on either side of the knot.
                        candidates.push((i - 1, samples[i - 1], samples[i - 1], j, v(k)));
                    }
                    candidates.push((i, k, n, j, v(k)));
                }
            }
        }
    }
    for (i, k, n, j, value) in candidates {
        if value >= floor(j, sampled_max[j]) {
            peaks.push(refine_peak(&problem.arm, traj, i, n, k, j, value));
        }
    }
    for peak in peaks {
        if unbounded
            .iter()
            .any(|u| u.quantity == Quantity::Torque && u.joint == peak.joint)
        {
            continue;
        }
        update(
            &mut max.torque[peak.joint],
            peak.value,
            peak.segment,
            traj.time_of(peak.segment, peak.s),
        );
    }
    // Proven bounds, seeded with the sampled maxima; a point the bisection finds above them
    // (a peak the samples missed) becomes the maximum.
    let torque_bound = max.torque.iter().all(|p| p.value.is_finite()).then(|| {
        let seeds: Vec<(f64, usize, f64)> = max
            .torque
            .iter()
            .map(|p| {
                let (i, s) = p.place(traj);
                (p.value, i, s)
            })
            .collect();
        crate::certify::certify(&problem.arm, traj, &seeds, problem.limits.torque.as_deref())
    });
    // Joints whose maximum only the bisection found: between the dense samples.
    let mut between_samples = vec![false; nj];
    if let Some(b) = &torque_bound {
        for j in 0..nj {
            if b.lower[j] > max.torque[j].value || b.lower[j].is_nan() {
                between_samples[j] = true;
                let (i, s) = b.at[j];
                max.torque[j] = Peak {
                    value: b.lower[j],
                    segment: i,
                    time: traj.time_of(i, s),
                };
            }
        }
    }
    let mut violations = Vec::new();
    for (quantity, limit) in problem.limits.iter() {
        let Some(limit) = limit else { continue };
        for j in 0..nj {
            let p = max[quantity][j];
            if exceeds(p.value, limit[j]) {
                let mut v = violation(
                    j + 1,
                    &problem.arm.joints[j].name,
                    Bounded::Limit(quantity),
                    problem.arm.is_prismatic(j),
                    p,
                    limit[j],
                    knots,
                );
                if quantity == Quantity::Torque && between_samples[j] {
                    v.message
                        .push_str(" (between the dense samples: found by the interval bisection)");
                }
                if let Some(u) = unbounded
                    .iter()
                    .find(|u| u.quantity == quantity && u.joint == j)
                {
                    v.message = u.message(
                        traj,
                        &problem.arm.joints[j].name,
                        limit[j],
                        problem.arm.is_prismatic(j),
                    );
                }
                violations.push(v);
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
        for (i, &[(qmin, smin), (qmax, smax)]) in ranges[j].iter().enumerate() {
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
                let name = &problem.arm.joints[j].name;
                let mut v = violation(j + 1, name, Bounded::Position, prismatic, p, bound, knots);
                let side = if k == 1 {
                    "above its upper"
                } else {
                    "below its lower"
                };
                let unit = if prismatic { "m" } else { "rad" };
                v.message = if p.value.is_finite() {
                    format!(
                        "{name}: position {} {unit} is {side} limit {} {unit} by {} {unit} on segment {} (t = {}-{} s, worst at t = {} s)",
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
                        "{name}: position is not finite on segment {}: it cannot be checked against its limits",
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
            let mut v = violation(0, "", Bounded::Interval, false, p, h_min, knots);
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
        jumps: traj.jumps().to_vec(),
        torque_samples: torque_samples_total,
        torque_bound,
    }
}

/// A quantity of one joint made unbounded by jumps of the interpolation at knots.
struct Unbounded {
    quantity: Quantity,
    joint: usize,
    /// Knots where it is unbounded.
    count: usize,
    /// The knot of the largest jump (or impulse), its time and size (SI).
    knot: usize,
    time: f64,
    size: f64,
    /// Order of the derivative that jumps there (1 velocity, 2 acceleration); 0 for the
    /// torque impulse of a velocity jump.
    order: u8,
}

/// Every quantity a jump makes unbounded: acceleration and jerk where the velocity jumps, jerk
/// where the acceleration does, and torque where a velocity jump's impulse `M(q) dv` reaches
/// the joint (N m s, beyond rounding of the largest component).
fn unbounded(problem: &Problem, traj: &Trajectory) -> Vec<Unbounded> {
    let mut out: Vec<Unbounded> = Vec::new();
    let mut add =
        |quantity: Quantity, joint: usize, knot: usize, time: f64, size: f64, order: u8| match out
            .iter_mut()
            .find(|u| u.quantity == quantity && u.joint == joint)
        {
            Some(u) => {
                if u.knot != knot {
                    u.count += 1;
                }
                if size.abs() > u.size.abs() {
                    (u.knot, u.time, u.size, u.order) = (knot, time, size, order);
                }
            }
            None => out.push(Unbounded {
                quantity,
                joint,
                count: 1,
                knot,
                time,
                size,
                order,
            }),
        };
    let jumps = traj.jumps();
    for x in jumps {
        if x.order == 1 {
            add(Quantity::Acceleration, x.joint, x.knot, x.time, x.size, 1);
        }
        add(Quantity::Jerk, x.joint, x.knot, x.time, x.size, x.order);
    }
    // Torque impulses, knot by knot (the jumps are in knot order).
    let n = traj.num_joints();
    let mut k = 0;
    while k < jumps.len() {
        let knot = jumps[k].knot;
        let mut dv = vec![0.0; n];
        while k < jumps.len() && jumps[k].knot == knot {
            if jumps[k].order == 1 {
                dv[jumps[k].joint] = jumps[k].size;
            }
            k += 1;
        }
        if dv.iter().all(|&v| v == 0.0) {
            continue;
        }
        let q = traj.state(knot.min(traj.num_segments() - 1), 0.0).q;
        let impulse = problem.arm.mass_matrix(&q) * nalgebra::DVector::from_vec(dv);
        let largest = impulse.amax();
        for (j, &p) in impulse.iter().enumerate() {
            if p != 0.0 && p.abs() > CONTINUITY_REL_TOL * largest {
                add(Quantity::Torque, j, knot, traj.knot_times()[knot], p, 0);
            }
        }
    }
    out
}

impl Unbounded {
    /// The violation's sentence.
    fn message(&self, traj: &Trajectory, name: &str, limit: f64, prismatic: bool) -> String {
        let at = |knot: usize| match traj.origin() {
            crate::trajectory::Origin::File { lead_in, .. } => {
                match knot.checked_sub(usize::from(*lead_in)) {
                    Some(point) => format!("point {point}"),
                    None => "the start".to_string(),
                }
            }
            crate::trajectory::Origin::Planned => format!("knot {}", knot),
        };
        let kinds = traj.interpolations();
        let cause = if self.knot == 0 {
            format!(
                "the arm is at rest before t = 0 and the first segment ({}) starts moving at once",
                kinds[0].name()
            )
        } else {
            let left = kinds[self.knot - 1].name();
            let right = kinds.get(self.knot).map_or("", |k| k.name());
            if left == right {
                format!("{left} interpolation")
            } else {
                format!("{left} interpolation meets {right}")
            }
        };
        let (what, unit) = match self.order {
            0 => (
                "the velocity jumps there; the largest impulse M(q) dv the jumps need".to_string(),
                if prismatic { "N s" } else { "N m s" },
            ),
            1 => (
                "the velocity jumps there; the largest jump".to_string(),
                Quantity::Velocity.unit_for(prismatic),
            ),
            _ => (
                "the acceleration jumps there; the largest jump".to_string(),
                Quantity::Acceleration.unit_for(prismatic),
            ),
        };
        let points = if self.count == 1 {
            "1 point".to_string()
        } else {
            format!("{} points", self.count)
        };
        format!(
            "{name}: {} is unbounded at {points} ({what}, {} {unit}, is at {} (t = {} s): {cause}); it breaks the limit {} {}",
            self.quantity.name(),
            format::num(self.size),
            at(self.knot),
            format::time(self.time),
            format::num(limit),
            self.quantity.unit_for(prismatic),
        )
    }
}

/// Whether `value` exceeds `limit` beyond [`LIMIT_REL_TOL`]; a value that is not finite always
/// does (it cannot be shown to hold).
pub fn exceeds(value: f64, limit: f64) -> bool {
    !(value.is_finite() && value <= limit * (1.0 + LIMIT_REL_TOL))
}

fn violation(
    joint: usize,
    name: &str,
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
            "{name}: {} {} {unit} exceeds limit {} {unit} by {} % on segment {} (t = {}-{} s, worst at t = {} s)",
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
            "{name}: {} is not finite on segment {} (t = {}-{} s): it cannot be checked against its limit {} {unit}",
            quantity.name(),
            p.segment + 1,
            format::time(seg[0]),
            format::time(seg[1]),
            format::num(limit)
        )
    };
    Violation {
        joint,
        joint_name: name.to_string(),
        quantity,
        value: p.value,
        limit,
        segment: p.segment,
        segment_time: seg,
        time: p.time,
        message,
    }
}
