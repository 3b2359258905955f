//! Enclosures of a trajectory's motion and torque over a span of a segment, by interval
//! arithmetic through the one generic inverse dynamics, and proven bounds on each joint's
//! largest |torque| over a segment by branch and bound on them.
//!
//! A joint's position on segment `i` is a polynomial `p` in the segment's fraction `s`; its
//! velocity and acceleration are `p'(s) / h` and `p''(s) / h²`. Over a span `S = [s0, s1]`
//! each is enclosed by the tighter of two forms, both rigorous: where the derivative's
//! enclosure excludes 0 the polynomial is monotone and its range is the hull of its values at
//! the ends; otherwise the intersection of Horner's form and the mean-value form
//! `p(m) + p'(S) (S - m)` (quadratic in the span's width, so narrow spans are tight). The
//! enclosures of every joint's (q, q̇, q̈) then go through [`Arm::inverse_dynamics`] on
//! [`Interval`]s, which encloses every joint's torque (N m, N for a slide) over the span; on
//! `Dual<Interval>` seeded with the motion's derivatives in `s` it also encloses each torque's
//! derivative over the span, and the torque's mean-value form `τ(m) + τ'(S) (S - m)` narrows
//! the enclosure quadratically in the span's width.
//!
//! [`certify`] bounds every joint's largest |τ_j| over a trajectory from above (the enclosures
//! of the spans a bisection keeps) and from below (the torque at their midpoints): spans whose
//! upper bound is within the tolerance of the best point value are closed, the others halved,
//! until none is left (the bound is proven within the tolerance of the true maximum) or the
//! budget is spent (the bound is still proven, with its remaining gap).

use crate::model::Arm;
use crate::scalar::{Dual, Interval};
use crate::trajectory::Polynomial;
use crate::trajectory::Trajectory;

/// Horner's form of `p` over `s`.
fn horner(p: &Polynomial, s: Interval) -> Interval {
    let d = p.degree();
    p.0[..d]
        .iter()
        .rev()
        .fold(Interval::point(p.0[d]), |acc, &c| {
            acc * s + Interval::point(c)
        })
}

/// The intersection of two enclosures of one value (both hold it, so they meet; a NaN-born
/// whole line yields to the other).
fn meet(a: Interval, b: Interval) -> Interval {
    let (lo, hi) = (a.lo.max(b.lo), a.hi.min(b.hi));
    if lo <= hi { Interval::new(lo, hi) } else { a }
}

/// An enclosure of `p` over `s` (see the module documentation).
pub fn polynomial_range(p: &Polynomial, s: Interval) -> Interval {
    if s.lo == s.hi {
        return horner(p, s);
    }
    let d = p.derivative();
    let slope = horner(&d, s);
    let ends = || horner(p, Interval::point(s.lo)).hull(horner(p, Interval::point(s.hi)));
    if !slope.contains(0.0) {
        return ends();
    }
    let m = s.mid();
    let mean_value = horner(p, Interval::point(m)) + slope * (s - Interval::point(m));
    meet(horner(p, s), mean_value)
}

/// The position, velocity and acceleration polynomials' enclosures of joint `j` on segment
/// `i` over fractions `s` (rad, rad/s, rad/s², or m, m/s, m/s²).
pub fn motion(traj: &Trajectory, j: usize, i: usize, s: Interval) -> [Interval; 3] {
    let p = traj.polynomial(j, i);
    let v = p.derivative();
    let a = v.derivative();
    let h = Interval::point(traj.intervals()[i]);
    [
        polynomial_range(p, s),
        polynomial_range(&v, s) / h,
        polynomial_range(&a, s) / (h * h),
    ]
}

/// Every joint's torque enclosure on segment `i` over fractions `s`: the natural enclosure
/// (the inverse dynamics on the motion's enclosures) met with the mean-value form.
pub fn torque(arm: &Arm, traj: &Trajectory, i: usize, s: Interval) -> Vec<Interval> {
    torque_mean_value(arm, traj, i, s)
}

/// The natural enclosure alone: the inverse dynamics on the motion's enclosures (cheaper, and
/// as tight as the mean-value form where the span is short against the motion).
pub fn torque_natural(arm: &Arm, traj: &Trajectory, i: usize, s: Interval) -> Vec<Interval> {
    let n = traj.num_joints();
    let (mut q, mut qd, mut qdd) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for j in 0..n {
        let [a, b, c] = motion(traj, j, i, s);
        q.push(a);
        qd.push(b);
        qdd.push(c);
    }
    let mut tau = vec![Interval::point(0.0); n];
    arm.inverse_dynamics(&q, &qd, &qdd, &mut tau);
    tau
}

fn torque_mean_value(arm: &Arm, traj: &Trajectory, i: usize, s: Interval) -> Vec<Interval> {
    let n = traj.num_joints();
    let h = Interval::point(traj.intervals()[i]);
    let h2 = h * h;
    // Per joint, (q, q̇, q̈) and their derivatives in s over the span.
    let mut q = Vec::with_capacity(n);
    let mut qd = Vec::with_capacity(n);
    let mut qdd = Vec::with_capacity(n);
    let mut centre = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    let m = Interval::point(s.mid());
    for j in 0..n {
        let p0 = *traj.polynomial(j, i);
        let p1 = p0.derivative();
        let p2 = p1.derivative();
        let p3 = p2.derivative();
        let [r0, r1, r2, r3] = [&p0, &p1, &p2, &p3].map(|p| polynomial_range(p, s));
        q.push(Dual::new(r0, r1));
        qd.push(Dual::new(r1 / h, r2 / h));
        qdd.push(Dual::new(r2 / h2, r3 / h2));
        centre[0].push(horner(&p0, m));
        centre[1].push(horner(&p1, m) / h);
        centre[2].push(horner(&p2, m) / h2);
    }
    let mut tau = vec![Dual::new(Interval::point(0.0), Interval::point(0.0)); n];
    arm.inverse_dynamics(&q, &qd, &qdd, &mut tau);
    if s.lo == s.hi {
        return tau.iter().map(|t| t.v).collect();
    }
    let mut at_centre = vec![Interval::point(0.0); n];
    arm.inverse_dynamics(&centre[0], &centre[1], &centre[2], &mut at_centre);
    let offset = s - m;
    tau.iter()
        .zip(&at_centre)
        .map(|(t, c)| meet(t.v, *c + t.d * offset))
        .collect()
}

/// A trajectory's largest |torque| per joint, bounded over every segment (N m, N for a slide).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TorqueBound {
    /// Per joint, a proven upper bound on max |τ_j| over the trajectory.
    pub upper: Vec<f64>,
    /// Per joint, the largest |τ_j| found at a point: a lower bound on the maximum.
    pub lower: Vec<f64>,
    /// Per joint, where `lower` is: segment (0-based) and fraction.
    #[serde(skip)]
    pub at: Vec<(usize, f64)>,
    /// Spans whose enclosure was evaluated.
    pub spans: usize,
    /// Whether every joint's bound closed within the tolerance of its lower bound; else the
    /// budget was spent and `upper - lower` is the gap left (`upper` still holds).
    pub closed: bool,
    /// Wall time (s): not deterministic.
    pub wall_time_s: f64,
}

/// Relative tolerance a proven torque bound closes to (of the largest torque found).
pub const BOUND_REL_TOL: f64 = 1e-6;

/// Absolute tolerance (N m, N) for a joint whose torque is near zero.
pub const BOUND_ABS_TOL: f64 = 1e-9;

/// Items (runs of segments, spans) a certification evaluates closing each to the tolerance
/// of the best point value; past them an item also closes once it is within the torque limit
/// (the proof that certification needs, without tightening the bound further).
pub const TIGHT_BUDGET: usize = 2_000;

/// Items past which every item closes as it is (its bound holds, perhaps above the limit:
/// then the torque is not certified), beyond half an item per segment: at most about 7 s for
/// 16 joints, 11 s for a 6-joint file at the 10^6-point bound, whatever the trajectory.
pub const SPAN_BUDGET: usize = 50_000;

/// Bounds every joint's max |τ| over the whole of `traj`, starting from `lower` (per joint, a
/// largest |τ| already found, e.g. by dense sampling, and where).
///
/// The bisection is over time: first over runs of whole segments (a run's box is the hull of
/// its segments' motion enclosures, one inverse dynamics for all of them, so a long sampled
/// file's thousands of quiet segments close in a few evaluations), then within a segment
/// over spans of its fraction. An item is closed once its enclosure is within the tolerance
/// of the joint's best point value over the trajectory, halved otherwise, until none is open
/// or the budget is spent: past [`TIGHT_BUDGET`] items an item also closes once it is within
/// `limits` (per joint, the torque limits, if any), past [`SPAN_BUDGET`] as it is. Every
/// item's midpoint is evaluated (f64), which raises the lower bound where the samples missed a
/// peak.
pub fn certify(
    arm: &Arm,
    traj: &Trajectory,
    lower: &[(f64, usize, f64)],
    limits: Option<&[f64]>,
) -> TorqueBound {
    let clock = std::time::Instant::now();
    let n = traj.num_joints();
    let ns = traj.num_segments();
    let mut best: Vec<f64> = (0..n)
        .map(|j| {
            lower
                .get(j)
                .map_or(0.0, |l| if l.0.is_nan() { 0.0 } else { l.0 })
        })
        .collect();
    let mut at: Vec<(usize, f64)> = (0..n)
        .map(|j| lower.get(j).map_or((0, 0.0), |l| (l.1, l.2)))
        .collect();
    // Per segment and joint, the motion's enclosure over the whole segment, by Horner's form
    // alone (one pass per polynomial: these only make the runs' boxes, which are loose anyway).
    let whole = Interval::new(0.0, 1.0);
    let boxes: Vec<[Interval; 3]> = (0..ns)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| {
            let p = traj.polynomial(j, i);
            let (v, a) = (p.derivative(), p.derivative().derivative());
            let h = Interval::point(traj.intervals()[i]);
            [
                horner(p, whole),
                horner(&v, whole) / h,
                horner(&a, whole) / (h * h),
            ]
        })
        .collect();
    let mut hulls = std::collections::HashMap::new();
    let mut upper = vec![0.0_f64; n];
    let mut tau_point = vec![0.0; n];
    let budget = SPAN_BUDGET + ns / 2;
    // Each open item carries the joints it is still open for: a joint whose bound fits on an
    // item is closed there, and the item's halves go on for the others only.
    let all: u32 = if n >= 32 { u32::MAX } else { (1u32 << n) - 1 };
    let mut open = vec![(Item::Run(0, ns), all)];
    let mut spans = 0;
    let mut closed = true;
    let joints_of = |mask: u32| (0..n).filter(move |&j| mask & (1 << j) != 0);
    while let Some((item, mask)) = open.pop() {
        spans += 1;
        let (i, mid) = match item {
            Item::Run(a, b) => ((a + b) / 2, 0.5),
            Item::Span(i, span, _) => (i, span.mid()),
        };
        let st = traj.state(i, mid);
        arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau_point);
        for j in 0..n {
            let v = tau_point[j].abs();
            if v > best[j] || v.is_nan() {
                best[j] = if v.is_nan() { f64::INFINITY } else { v };
                at[j] = (i, mid);
            }
        }
        let relaxed = spans > TIGHT_BUDGET;
        let tight = |j: usize, mag: f64| mag <= best[j] * (1.0 + BOUND_REL_TOL) + BOUND_ABS_TOL;
        let fit =
            |j: usize, mag: f64| tight(j, mag) || (relaxed && limits.is_some_and(|l| mag <= l[j]));
        let fits = |tau: &[Interval]| joints_of(mask).all(|j| fit(j, tau[j].magnitude()));
        let (tau, halves) = match item {
            Item::Run(a, b) if b - a > 1 => {
                let hull = run_hull(&mut hulls, &boxes, n, a, b);
                let q: Vec<Interval> = hull.iter().map(|x| x[0]).collect();
                let qd: Vec<Interval> = hull.iter().map(|x| x[1]).collect();
                let qdd: Vec<Interval> = hull.iter().map(|x| x[2]).collect();
                let mut tau = vec![Interval::point(0.0); n];
                arm.inverse_dynamics(&q, &qd, &qdd, &mut tau);
                let m = (a + b) / 2;
                (tau, [Item::Run(m, b), Item::Run(a, m)])
            }
            // One segment: a run of one is its whole span.
            Item::Run(..) | Item::Span(..) => {
                let (span, parent_needed_mean_value) = match item {
                    Item::Span(_, span, m) => (span, m),
                    Item::Run(..) => (Interval::new(0.0, 1.0), false),
                };
                // The natural enclosure first, unless the parent's did not fit (a half's
                // rarely does then: the mean-value form wins as spans shrink).
                let natural = (!parent_needed_mean_value)
                    .then(|| torque_natural(arm, traj, i, span))
                    .filter(|tau| fits(tau));
                let mean_value = natural.is_none();
                let tau = natural.unwrap_or_else(|| torque_mean_value(arm, traj, i, span));
                (
                    tau,
                    [
                        Item::Span(i, Interval::new(mid, span.hi), mean_value),
                        Item::Span(i, Interval::new(span.lo, mid), mean_value),
                    ],
                )
            }
        };
        let magnitude = |j: usize| {
            let mag = tau[j].magnitude();
            if mag.is_nan() { f64::INFINITY } else { mag }
        };
        let mut still = 0u32;
        for j in joints_of(mask) {
            let mag = magnitude(j);
            if fit(j, mag) {
                upper[j] = upper[j].max(mag);
                closed &= tight(j, mag);
            } else {
                still |= 1 << j;
            }
        }
        if still == 0 {
            continue;
        }
        let can_halve = match item {
            Item::Span(_, span, _) => span.lo < mid && mid < span.hi,
            Item::Run(..) => true,
        };
        if spans + open.len() >= budget || !can_halve {
            for j in joints_of(still) {
                upper[j] = upper[j].max(magnitude(j));
            }
            closed = false;
            continue;
        }
        open.extend(halves.map(|h| (h, still)));
    }
    for j in 0..n {
        upper[j] = upper[j].max(best[j]);
    }
    TorqueBound {
        upper,
        lower: best,
        at,
        spans,
        closed,
        wall_time_s: clock.elapsed().as_secs_f64(),
    }
}

/// Per joint, the hull of the motion boxes of segments `[a, b)`: from its halves (the runs
/// [`certify`] makes are the nodes of one halving tree, so each is built once from its two
/// children, `memo` keeping them).
fn run_hull(
    memo: &mut std::collections::HashMap<(usize, usize), Vec<[Interval; 3]>>,
    boxes: &[[Interval; 3]],
    n: usize,
    a: usize,
    b: usize,
) -> Vec<[Interval; 3]> {
    if b - a == 1 {
        return boxes[a * n..(a + 1) * n].to_vec();
    }
    if let Some(h) = memo.get(&(a, b)) {
        return h.clone();
    }
    let m = (a + b) / 2;
    let (left, right) = (
        run_hull(memo, boxes, n, a, m),
        run_hull(memo, boxes, n, m, b),
    );
    let h: Vec<[Interval; 3]> = left
        .iter()
        .zip(&right)
        .map(|(l, r)| [l[0].hull(r[0]), l[1].hull(r[1]), l[2].hull(r[2])])
        .collect();
    memo.insert((a, b), h.clone());
    h
}

/// What [`certify`] bisects: a run of whole segments `[a, b)`, or a span of one segment's
/// fraction (and whether its parent needed the mean-value form).
#[derive(Clone, Copy)]
enum Item {
    Run(usize, usize),
    Span(usize, Interval, bool),
}
