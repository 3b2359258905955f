//! Interval arithmetic: a closed interval `[lo, hi]` of reals that every operation keeps
//! enclosing the exact result of its operands' points.
//!
//! Each bound is computed in round-to-nearest and then moved outward by one unit in the last
//! place (`next_down` / `next_up`), which encloses the exact result whatever the rounding did:
//! a correctly rounded result is within half a unit of the exact one (a bound that is exact
//! only loses one ulp of tightness). sin and cos add a margin for the libm's own error and
//! take the extremes wherever the interval may reach a multiple of pi/2, found with a margin
//! for the error of `x * 2/pi`; beyond |x| = 2^50 (where that margin reaches a quarter turn)
//! or over a whole turn they are `[-1, 1]`. Division by an interval that contains 0 gives the
//! whole line; a NaN anywhere gives the whole line too, so nothing undefined is ever a
//! narrow enclosure. No operation looks at a single point of its operands.
//!
//! `inari` (the IEEE 1788 library) is not used: it needs a Haswell target and GMP/MPFR.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

use crate::scalar::Real;

/// A closed interval `[lo, hi]`, `lo <= hi` (either may be infinite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// The whole line.
const WHOLE: Interval = Interval {
    lo: f64::NEG_INFINITY,
    hi: f64::INFINITY,
};

/// Absolute margin on a libm sine or cosine (a few units of 2^-53 at most; the results are
/// within [-1, 1]).
const TRIG_MARGIN: f64 = 4.0 * f64::EPSILON;

/// Beyond this |x| the quarter turns of sin and cos are not told apart: `[-1, 1]`.
const TRIG_ARGUMENT_LIMIT: f64 = (1u64 << 50) as f64;

impl Interval {
    /// `[lo, hi]`; the whole line when either is NaN or `lo > hi`.
    pub fn new(lo: f64, hi: f64) -> Self {
        if lo <= hi { Self { lo, hi } } else { WHOLE }
    }

    /// The point `x` (the whole line if it is NaN).
    pub fn point(x: f64) -> Self {
        Self::new(x, x)
    }

    /// The whole line.
    pub fn whole() -> Self {
        WHOLE
    }

    /// `hi - lo`, rounded up.
    pub fn width(self) -> f64 {
        (self.hi - self.lo).next_up()
    }

    /// The midpoint (finite when both bounds are).
    pub fn mid(self) -> f64 {
        0.5 * self.lo + 0.5 * self.hi
    }

    /// Whether `x` is in it.
    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// The smallest interval holding both.
    pub fn hull(self, o: Self) -> Self {
        Self::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }

    /// The largest |x| over it.
    pub fn magnitude(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// Whether every point of it is <= every point of `o`.
    pub fn certainly_le(self, o: Self) -> bool {
        self.hi <= o.lo
    }

    /// Whether some point of it is > some point of `o`.
    pub fn possibly_gt(self, o: Self) -> bool {
        self.hi > o.lo
    }

    /// `[lo, hi]` from bounds computed in round-to-nearest, moved outward by one ulp.
    #[inline]
    fn outward(lo: f64, hi: f64) -> Self {
        if lo.is_nan() || hi.is_nan() {
            return WHOLE;
        }
        Self::new(lo.next_down(), hi.next_up())
    }
}

/// `a * b` with 0 times anything (an infinity too) 0: an interval bound that is 0 stands for
/// the point 0.
#[inline]
fn product(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 { 0.0 } else { a * b }
}

impl Add for Interval {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::outward(self.lo + o.lo, self.hi + o.hi)
    }
}

impl Sub for Interval {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::outward(self.lo - o.hi, self.hi - o.lo)
    }
}

impl Mul for Interval {
    type Output = Self;
    /// By the signs of the bounds (two products, four only when both straddle 0).
    #[inline]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (self, o);
        if a.lo.is_nan() || a.hi.is_nan() || b.lo.is_nan() || b.hi.is_nan() {
            return WHOLE;
        }
        let p = product;
        let (lo, hi) = if a.lo >= 0.0 {
            if b.lo >= 0.0 {
                (p(a.lo, b.lo), p(a.hi, b.hi))
            } else if b.hi <= 0.0 {
                (p(a.hi, b.lo), p(a.lo, b.hi))
            } else {
                (p(a.hi, b.lo), p(a.hi, b.hi))
            }
        } else if a.hi <= 0.0 {
            if b.lo >= 0.0 {
                (p(a.lo, b.hi), p(a.hi, b.lo))
            } else if b.hi <= 0.0 {
                (p(a.hi, b.hi), p(a.lo, b.lo))
            } else {
                (p(a.lo, b.hi), p(a.lo, b.lo))
            }
        } else if b.lo >= 0.0 {
            (p(a.lo, b.hi), p(a.hi, b.hi))
        } else if b.hi <= 0.0 {
            (p(a.hi, b.lo), p(a.lo, b.lo))
        } else {
            (
                p(a.lo, b.hi).min(p(a.hi, b.lo)),
                p(a.lo, b.lo).max(p(a.hi, b.hi)),
            )
        };
        Self::outward(lo, hi)
    }
}

impl Div for Interval {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        if o.contains(0.0) || o.lo.is_nan() || o.hi.is_nan() {
            return WHOLE;
        }
        let q = [
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ];
        if q.iter().any(|x| x.is_nan()) {
            return WHOLE;
        }
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self::outward(lo, hi)
    }
}

impl Neg for Interval {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

impl AddAssign for Interval {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl SubAssign for Interval {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

/// An enclosure of `f` (sin or cos) over `x`: `f` takes its maximum where `x * 2/pi` is
/// `max_at` modulo 4 and its minimum at `max_at + 2`.
fn trig(x: Interval, f: fn(f64) -> f64, max_at: f64) -> Interval {
    let full = Interval::new(-1.0, 1.0);
    if !(x.lo.is_finite() && x.hi.is_finite())
        || x.magnitude() > TRIG_ARGUMENT_LIMIT
        || x.hi - x.lo >= 6.0
    {
        return full;
    }
    let (fa, fb) = (f(x.lo), f(x.hi));
    let mut lo = (fa.min(fb) - TRIG_MARGIN).max(-1.0);
    let mut hi = (fa.max(fb) + TRIG_MARGIN).min(1.0);
    // Quarter turns u = x * 2/pi, each with an error below 4 ulps of |u| (2/pi's rounding and
    // the product's); every whole u the interval may reach is looked at.
    let two_over_pi = std::f64::consts::FRAC_2_PI;
    let (ua, ub) = (x.lo * two_over_pi, x.hi * two_over_pi);
    let margin = 4.0 * f64::EPSILON * ua.abs().max(ub.abs()) + 1e-300;
    let mut m = (ua - margin).ceil();
    while m <= ub + margin {
        let phase = (m - max_at).rem_euclid(4.0);
        if phase == 0.0 {
            hi = 1.0;
        } else if phase == 2.0 {
            lo = -1.0;
        }
        m += 1.0;
    }
    Interval::new(lo, hi)
}

impl Real for Interval {
    fn cst(x: f64) -> Self {
        Self::point(x)
    }
    /// The midpoint: what a point evaluation of the same expression would be near.
    fn value(self) -> f64 {
        self.mid()
    }
    fn sin(self) -> Self {
        trig(self, f64::sin, 1.0)
    }
    fn cos(self) -> Self {
        trig(self, f64::cos, 0.0)
    }
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    fn abs(self) -> Self {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Self::new(0.0, self.magnitude())
        }
    }
}
