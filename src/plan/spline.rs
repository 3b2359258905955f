//! The Lin-Chang-Luh cubic spline with two virtual knots, one per joint.
//!
//! A joint passes through `m >= 2` given points. The spline has `n = m + 2` knots at times
//! `t_0 = 0 < t_1 < ... < t_{n-1} = T`, with intervals `h_i = t_{i+1} - t_i`; knots 1 and `n-2`
//! are *virtual*: their times are free like all others and their positions are solved so that
//! velocity and acceleration vanish at both ends. With `M_i` the knot accelerations
//! (`M_0 = M_{n-1} = 0`), segment `i` at the fraction `s = (t - t_i)/h_i` is
//!
//! ```text
//! Q_i(s) = M_i h²(1-s)³/6 + M_{i+1} h² s³/6 + (q_{i+1} - h² M_{i+1}/6) s + (q_i - h² M_i/6)(1-s)
//! ```
//!
//! Velocity continuity at the `n-2` interior knots,
//!
//! ```text
//! h_{k-1} M_{k-1} + 2 (h_{k-1} + h_k) M_k + h_k M_{k+1} = 6 ((q_{k+1}-q_k)/h_k - (q_k-q_{k-1})/h_{k-1}),
//! ```
//!
//! with the virtual positions `q_1 = q_0 + h_0² M_1/6` and `q_{n-2} = q_{n-1} + h_{n-2}² M_{n-2}/6`
//! (zero end velocities) substituted, is a tridiagonal system in `M_1..M_{n-2}`. It is solved by
//! Gaussian elimination with partial pivoting (the substitution destroys diagonal dominance).
//!
//! Everything is generic over [`Real`]: on [`crate::scalar::Dual`] numbers the same code gives
//! exact derivatives with respect to the intervals (the differentiated linear system).
//!
//! Jerk is constant on a segment, |acceleration| peaks at knots and |velocity| at a knot or where
//! the (linear) acceleration crosses zero inside a segment, so [`JointSpline::segment_peaks`] is
//! exact. This module knows nothing of arms or limits.

use crate::scalar::{Dual, Real};

/// Position, velocity, acceleration and jerk of one joint at one instant (rad, rad/s, rad/s²,
/// rad/s³).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState<T> {
    /// Position.
    pub q: T,
    /// Velocity.
    pub v: T,
    /// Acceleration.
    pub a: T,
    /// Jerk.
    pub j: T,
}

/// Exact maxima of |velocity|, |acceleration| and |jerk| over one segment, with where the
/// velocity peak lies (as a fraction of the segment).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentPeaks {
    /// max |v| on the segment.
    pub velocity: f64,
    /// Fraction of the segment at which |v| peaks.
    pub velocity_at: f64,
    /// max |a| on the segment (at one of its knots).
    pub acceleration: f64,
    /// Fraction (0 or 1) of the segment at which |a| peaks.
    pub acceleration_at: f64,
    /// |jerk| on the segment (constant).
    pub jerk: f64,
}

/// The spline of one joint: knot positions (virtual ones solved) and knot accelerations.
#[derive(Clone, Debug)]
pub struct JointSpline<T> {
    h: Vec<T>,
    q: Vec<T>,
    m: Vec<T>,
}

/// Why a spline cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SplineError {
    /// Fewer than two points.
    #[error("a spline needs at least 2 points, got {0}")]
    TooFewPoints(usize),
    /// The number of intervals is not the number of points plus one.
    #[error("{points} points need {} intervals, got {intervals}", points + 1)]
    IntervalCount {
        /// Number of points given.
        points: usize,
        /// Number of intervals given.
        intervals: usize,
    },
    /// An interval is not positive and finite.
    #[error("interval {index} is {value} s; intervals must be positive and finite")]
    BadInterval {
        /// Index of the interval.
        index: usize,
        /// Its value, s.
        value: f64,
    },
    /// The linear system is singular (never for positive intervals; kept for robustness).
    #[error("the spline system is singular")]
    Singular,
    /// The solution overflowed or lost all precision (intervals or angles far out of scale).
    #[error("the spline through these points and intervals is not finite in floating point")]
    NotFinite,
}

impl<T: Real> JointSpline<T> {
    /// Builds the spline through `points` (rad) with the `points.len() + 1` intervals `h` (s).
    pub fn new(points: &[f64], h: &[T]) -> Result<Self, SplineError> {
        let m = points.len();
        if m < 2 {
            return Err(SplineError::TooFewPoints(m));
        }
        if h.len() != m + 1 {
            return Err(SplineError::IntervalCount {
                points: m,
                intervals: h.len(),
            });
        }
        for (index, hi) in h.iter().enumerate() {
            let value = hi.value();
            if !(value > 0.0 && value.is_finite()) {
                return Err(SplineError::BadInterval { index, value });
            }
        }
        let n = m + 2;
        let zero = T::cst(0.0);
        let six = T::cst(6.0);
        // Knot positions; the virtual ones (1 and n-2) are filled in after the solve.
        let mut q = vec![zero; n];
        q[0] = T::cst(points[0]);
        for k in 2..n - 2 {
            q[k] = T::cst(points[k - 1]);
        }
        q[n - 1] = T::cst(points[m - 1]);
        let a_start = h[0] * h[0] / six; // q_1 = q_0 + a_start M_1
        let b_end = h[n - 2] * h[n - 2] / six; // q_{n-2} = q_{n-1} + b_end M_{n-2}

        // Tridiagonal system in x = M_1..M_{n-2}; row r is the continuity equation at knot r+1.
        let size = n - 2;
        let mut sub = vec![zero; size];
        let mut diag = vec![zero; size];
        let mut sup = vec![zero; size];
        let mut rhs = vec![zero; size];
        for r in 0..size {
            let k = r + 1;
            let (hl, hr) = (h[k - 1], h[k]);
            if r > 0 {
                sub[r] += hl;
            }
            diag[r] += T::cst(2.0) * (hl + hr);
            if r + 1 < size {
                sup[r] += hr;
            }
            let weights = [
                (k - 1, six / hl),
                (k, -six / hr - six / hl),
                (k + 1, six / hr),
            ];
            for (j, w) in weights {
                // A virtual position depends on its knot's acceleration: move that term left.
                if j == 1 {
                    rhs[r] += w * q[0];
                    add_at(&mut sub, &mut diag, &mut sup, r, 0, -(w * a_start));
                } else if j == n - 2 {
                    rhs[r] += w * q[n - 1];
                    add_at(&mut sub, &mut diag, &mut sup, r, size - 1, -(w * b_end));
                } else {
                    rhs[r] += w * q[j];
                }
            }
        }
        let x = solve_tridiagonal(sub, diag, sup, rhs).ok_or(SplineError::Singular)?;
        let mut mk = vec![zero; n];
        mk[1..n - 1].copy_from_slice(&x);
        q[1] = q[0] + a_start * mk[1];
        q[n - 2] = q[n - 1] + b_end * mk[n - 2];
        // Jerk (M_{i+1} - M_i) / h and the h² M terms must be representable too.
        let finite = |v: &T| v.value().is_finite();
        let jerk_finite = (0..n - 1).all(|i| ((mk[i + 1] - mk[i]) / h[i]).value().is_finite());
        let curvature_finite = (0..n - 1).all(|i| (h[i] * h[i] * mk[i]).value().is_finite());
        if !(q.iter().all(finite) && mk.iter().all(finite) && jerk_finite && curvature_finite) {
            return Err(SplineError::NotFinite);
        }
        Ok(Self {
            h: h.to_vec(),
            q,
            m: mk,
        })
    }

    /// The spline through `points` (rad) with the intervals `h` (s) and the interior knot
    /// accelerations `m` (`M_1..M_{n-2}`, rad/s²) given, not solved: the virtual knots'
    /// positions follow from them (zero end velocities), and velocity continuity at the interior
    /// knots holds only where `m` solves the spline system (the banded formulation makes those
    /// its equality constraints). Lengths must match (`h`: points + 1, `m`: points).
    pub fn from_accelerations(points: &[f64], h: &[T], m: &[T]) -> Self {
        let n = points.len() + 2;
        debug_assert!(h.len() == n - 1 && m.len() == n - 2);
        let zero = T::cst(0.0);
        let mut mk = Vec::with_capacity(n);
        mk.push(zero);
        mk.extend_from_slice(m);
        mk.push(zero);
        let six = T::cst(6.0);
        let mut q = Vec::with_capacity(n);
        q.push(T::cst(points[0]));
        q.push(T::cst(points[0]) + h[0] * h[0] / six * mk[1]);
        q.extend(points[1..points.len() - 1].iter().map(|&p| T::cst(p)));
        q.push(T::cst(points[points.len() - 1]) + h[n - 2] * h[n - 2] / six * mk[n - 2]);
        q.push(T::cst(points[points.len() - 1]));
        Self {
            h: h.to_vec(),
            q,
            m: mk,
        }
    }

    /// A spline of one segment: interval `h`, end positions `q` and accelerations `m` (for
    /// evaluating one segment of a longer spline with derivatives local to it).
    pub fn segment(h: T, q: [T; 2], m: [T; 2]) -> Self {
        Self {
            h: vec![h],
            q: q.to_vec(),
            m: m.to_vec(),
        }
    }

    /// Number of knots (points + 2).
    pub fn num_knots(&self) -> usize {
        self.q.len()
    }

    /// Number of segments (knots - 1).
    pub fn num_segments(&self) -> usize {
        self.h.len()
    }

    /// Knot positions, virtual ones included (rad).
    pub fn knot_positions(&self) -> &[T] {
        &self.q
    }

    /// Knot accelerations `M_i` (rad/s²).
    pub fn knot_accelerations(&self) -> &[T] {
        &self.m
    }

    /// The intervals (s).
    pub fn intervals(&self) -> &[T] {
        &self.h
    }

    /// State on segment `i` at fraction `s` in [0, 1] of the segment.
    pub fn state(&self, i: usize, s: T) -> JointState<T> {
        segment_state(
            self.h[i],
            self.m[i],
            self.m[i + 1],
            self.q[i],
            self.q[i + 1],
            s,
        )
    }

    /// State on segment `i` at the fixed fraction `s` ([`Self::state`], from the same formulas
    /// regrouped so that the fraction's polynomials are plain numbers, as in
    /// [`Self::velocity_at`]): the timing problem's torque samples. In a derivative type the
    /// generic state costs 14 full products and the regrouped one 4.
    pub fn fixed_state(&self, i: usize, s: f64) -> JointState<T> {
        let r = 1.0 - s;
        let (h, mi, mj, qi, qj) = (
            self.h[i],
            self.m[i],
            self.m[i + 1],
            self.q[i],
            self.q[i + 1],
        );
        // Q = h² (M_i (r³ - r) + M_j (s³ - s)) / 6 + q_i r + q_j s.
        let q = h * h * (mi.scale((r * r * r - r) / 6.0) + mj.scale((s * s * s - s) / 6.0))
            + qi.scale(r)
            + qj.scale(s);
        JointState {
            q,
            v: self.velocity_at(i, s),
            a: mi.scale(r) + mj.scale(s),
            j: (mj - mi) / h,
        }
    }

    /// Velocity on segment `i` at the fixed fraction `s` (the `v` of [`Self::state`], from
    /// the same formula regrouped so that the fraction's polynomials are plain numbers): the
    /// timing problem's velocity rows, most of its rows, need nothing else, and in a
    /// derivative type each product with a constant skips the product rule's cross terms.
    pub fn velocity_at(&self, i: usize, s: f64) -> T {
        let r = 1.0 - s;
        let (h, mi, mj) = (self.h[i], self.m[i], self.m[i + 1]);
        // v = h (M_j (s²/2 - 1/6) - M_i (r²/2 - 1/6)) + (q_j - q_i) / h.
        h * (mj.scale(0.5 * s * s - 1.0 / 6.0) - mi.scale(0.5 * r * r - 1.0 / 6.0))
            + (self.q[i + 1] - self.q[i]) / h
    }

    /// Fraction of segment `i` at which |velocity| may peak inside the segment: where the linear
    /// acceleration crosses zero, if it does strictly inside; otherwise the segment end with the
    /// larger |velocity|. The velocity is stationary there, so its derivative with respect to the
    /// intervals at this fraction held fixed is the derivative of the peak (envelope theorem).
    pub fn velocity_peak_fraction(&self, i: usize) -> f64 {
        let (mi, mj) = (self.m[i].value(), self.m[i + 1].value());
        if (mi > 0.0 && mj < 0.0) || (mi < 0.0 && mj > 0.0) {
            mi / (mi - mj)
        } else {
            let v0 = self.state(i, T::cst(0.0)).v.value().abs();
            let v1 = self.state(i, T::cst(1.0)).v.value().abs();
            if v1 > v0 { 1.0 } else { 0.0 }
        }
    }

    /// Fraction of segment `i` where `sign * velocity` (`sign` ±1) is largest: the stationary
    /// point of the velocity if it lies strictly inside and is a maximum of `sign * v` (the
    /// velocity is quadratic in the fraction, `sign * v'' = sign h (M_i+1 - M_i) < 0`), else
    /// the segment end with the larger `sign * v`. Unlike [`Self::velocity_peak_fraction`] it
    /// never returns a minimum of `sign * v` (the planner's exchange places rows there).
    pub fn velocity_max_fraction(&self, i: usize, sign: f64) -> f64 {
        let (mi, mj) = (self.m[i].value(), self.m[i + 1].value());
        if ((mi > 0.0 && mj < 0.0) || (mi < 0.0 && mj > 0.0)) && sign * (mj - mi) < 0.0 {
            mi / (mi - mj)
        } else {
            let v0 = sign * self.state(i, T::cst(0.0)).v.value();
            let v1 = sign * self.state(i, T::cst(1.0)).v.value();
            if v1 > v0 { 1.0 } else { 0.0 }
        }
    }

    /// Fraction of segment `i` where the position is extreme in direction `sign` (+1: largest,
    /// -1: smallest) among the segment's ends and the roots of its velocity (a quadratic in
    /// the fraction: v(s) = v(0) + h (M_i s + (M_i+1 - M_i) s² / 2)). The velocity is zero at an
    /// interior extremum, so the derivative of the position with respect to the intervals at
    /// this fraction held fixed is the derivative of the extremum (envelope theorem).
    pub fn position_extremum_fraction(&self, i: usize, sign: f64) -> f64 {
        let (mi, mj, h) = (self.m[i].value(), self.m[i + 1].value(), self.h[i].value());
        let v0 = self.state(i, T::cst(0.0)).v.value();
        let (a, b, c) = (0.5 * h * (mj - mi), h * mi, v0);
        let mut candidates = [0.0, 1.0, f64::NAN, f64::NAN];
        if a != 0.0 {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                // The root of larger magnitude without cancellation, the other from the product.
                let qr = -0.5 * (b + b.signum() * disc.sqrt());
                candidates[2] = qr / a;
                if qr != 0.0 {
                    candidates[3] = c / qr;
                }
            }
        } else if b != 0.0 {
            candidates[2] = -c / b;
        }
        let mut best = (f64::NEG_INFINITY, 0.0);
        for s in candidates {
            if !(0.0..=1.0).contains(&s) {
                continue;
            }
            let q = sign * self.state(i, T::cst(s)).q.value();
            if q.is_nan() {
                return s;
            }
            if q > best.0 {
                best = (q, s);
            }
        }
        best.1
    }

    /// Exact smallest and largest position over segment `i`, each with its fraction.
    pub fn position_range(&self, i: usize) -> [(f64, f64); 2] {
        [-1.0, 1.0].map(|sign| {
            let s = self.position_extremum_fraction(i, sign);
            (self.state(i, T::cst(s)).q.value(), s)
        })
    }

    /// Exact maxima of |v|, |a|, |jerk| over segment `i`.
    pub fn segment_peaks(&self, i: usize) -> SegmentPeaks {
        let mut velocity = 0.0;
        let mut velocity_at = 0.0;
        for s in [0.0, 1.0, self.velocity_peak_fraction(i)] {
            let v = self.state(i, T::cst(s)).v.value().abs();
            // Not finite: the peak is unknown, and stays so (NaN, never 0).
            if v.is_nan() || v > velocity {
                velocity = if v.is_nan() { f64::NAN } else { v };
                velocity_at = s;
                if v.is_nan() {
                    break;
                }
            }
        }
        let (a0, a1) = (self.m[i].value().abs(), self.m[i + 1].value().abs());
        SegmentPeaks {
            velocity,
            velocity_at,
            acceleration: a0.max(a1),
            acceleration_at: if a1 > a0 { 1.0 } else { 0.0 },
            jerk: ((self.m[i + 1] - self.m[i]) / self.h[i]).value().abs(),
        }
    }
}

impl JointSpline<f64> {
    /// State on segment `i` at fraction `s` given as a dual number: the derivatives are with
    /// respect to `s` (for locating torque maxima exactly).
    pub fn state_ds(&self, i: usize, s: Dual) -> JointState<Dual> {
        let c = Dual::cst;
        segment_state(
            c(self.h[i]),
            c(self.m[i]),
            c(self.m[i + 1]),
            c(self.q[i]),
            c(self.q[i + 1]),
            s,
        )
    }

    /// State at time `t` (s), clamped to [0, T]; at a knot, the later segment is used.
    pub fn at_time(&self, t: f64) -> JointState<f64> {
        let (i, s) = locate(&self.h, t);
        self.state(i, s)
    }

    /// Total duration T (s).
    pub fn duration(&self) -> f64 {
        self.h.iter().sum()
    }
}

/// State on a segment of length `h` between knots with accelerations `mi`, `mj` and positions
/// `qi`, `qj`, at fraction `s`.
fn segment_state<T: Real>(h: T, mi: T, mj: T, qi: T, qj: T, s: T) -> JointState<T> {
    let one = T::cst(1.0);
    let sixth = 1.0 / 6.0;
    let r = one - s;
    let h2 = h * h;
    // Products with constants by `Real::scale` (the same values, without the product rule's
    // zero terms).
    let q = (mi * h2 * r * r * r).scale(sixth)
        + (mj * h2 * s * s * s).scale(sixth)
        + (qj - (h2 * mj).scale(sixth)) * s
        + (qi - (h2 * mi).scale(sixth)) * r;
    // dQ/dt = (dQ/ds) / h.
    let v = -(mi * h * r * r).scale(0.5) + (mj * h * s * s).scale(0.5) + (qj - qi) / h
        - (h * (mj - mi)).scale(sixth);
    let a = mi * r + mj * s;
    let j = (mj - mi) / h;
    JointState { q, v, a, j }
}

/// Segment index and fraction of time `t` (s) on the knot grid given by the intervals `h`.
pub fn locate(h: &[f64], t: f64) -> (usize, f64) {
    let mut start = 0.0;
    for (i, &hi) in h.iter().enumerate() {
        if t < start + hi || i + 1 == h.len() {
            return (i, ((t - start) / hi).clamp(0.0, 1.0));
        }
        start += hi;
    }
    (0, 0.0)
}

/// Adds `value` at (row, col) of a tridiagonal matrix; `col` must be within one of `row`.
fn add_at<T: Real>(sub: &mut [T], diag: &mut [T], sup: &mut [T], row: usize, col: usize, value: T) {
    if col == row {
        diag[row] += value;
    } else if col + 1 == row {
        sub[row] += value;
    } else if col == row + 1 {
        sup[row] += value;
    } else {
        unreachable!("virtual-knot coupling stays tridiagonal");
    }
}

/// Solves a tridiagonal system by Gaussian elimination with partial pivoting (LAPACK's `gtsv`
/// scheme: a row swap fills one second superdiagonal). `sub[0]` and `sup[n-1]` are ignored.
/// Returns `None` when a pivot is exactly zero.
pub fn solve_tridiagonal<T: Real>(
    mut sub: Vec<T>,
    mut diag: Vec<T>,
    mut sup: Vec<T>,
    mut b: Vec<T>,
) -> Option<Vec<T>> {
    let n = diag.len();
    let zero = T::cst(0.0);
    // sup2[i]: second superdiagonal created by a swap at row i.
    let mut sup2 = vec![zero; n];
    for i in 0..n.saturating_sub(1) {
        let l = sub[i + 1];
        if diag[i].value().abs() >= l.value().abs() {
            if diag[i].value() == 0.0 {
                return None;
            }
            let f = l / diag[i];
            diag[i + 1] -= f * sup[i];
            let bi = b[i];
            b[i + 1] -= f * bi;
        } else {
            // Swap rows i and i+1.
            let f = diag[i] / l;
            diag[i] = l;
            let d1 = diag[i + 1];
            diag[i + 1] = sup[i] - f * d1;
            if i + 2 < n {
                sup2[i] = sup[i + 1];
                sup[i + 1] = -f * sup2[i];
            }
            sup[i] = d1;
            let (bi, bj) = (b[i], b[i + 1]);
            b[i] = bj;
            b[i + 1] = bi - f * bj;
        }
        sub[i + 1] = zero;
    }
    if n == 0 {
        return Some(b);
    }
    if diag[n - 1].value() == 0.0 {
        return None;
    }
    let mut x = vec![zero; n];
    for i in (0..n).rev() {
        let mut r = b[i];
        if i + 1 < n {
            r -= sup[i] * x[i + 1];
        }
        if i + 2 < n {
            r -= sup2[i] * x[i + 2];
        }
        if diag[i].value() == 0.0 {
            return None;
        }
        x[i] = r / diag[i];
    }
    Some(x)
}
