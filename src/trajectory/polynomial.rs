//! One joint's motion on one segment: a polynomial of degree at most 5 in the segment's
//! fraction `s = (t - t_i) / h` (`s` in [0, 1]), and its exact extrema.
//!
//! Working in the fraction keeps the coefficients of a 1 ms quintic and a 10 s cubic on the same
//! scale; a time derivative of order `d` is the `s` derivative divided by `h^d`.
//!
//! The extrema of a derivative `f = p^(d)` on [0, 1] are at the ends or at the real roots of
//! `f'` inside (degree at most 4). Roots are isolated by recursion on the derivatives: between
//! two consecutive critical points of a polynomial it is monotone, so each sign change is
//! bracketed and closed by safeguarded Newton to [`ROOT_WIDTH`]; degrees 1 and 2 are solved
//! in closed form. No closed formula, no tolerance on the
//! polynomial's values, nothing that can miss a double root's neighbourhood: a root where `f'`
//! touches zero without changing sign is not an extremum of `f`, and the ends and the bracketed
//! roots are all the candidates there are.

/// Largest degree of a segment's polynomial (quintic Hermite).
pub const MAX_DEGREE: usize = 5;

/// `c[0] + c[1] s + ... + c[5] s^5`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Polynomial(pub [f64; MAX_DEGREE + 1]);

impl Polynomial {
    /// The value at `s` (Horner).
    pub fn eval(&self, s: f64) -> f64 {
        self.0.iter().rev().fold(0.0, |acc, &c| acc * s + c)
    }

    /// The derivative with respect to `s`.
    pub fn derivative(&self) -> Polynomial {
        let mut d = [0.0; MAX_DEGREE + 1];
        for k in 1..=MAX_DEGREE {
            d[k - 1] = self.0[k] * k as f64;
        }
        Polynomial(d)
    }

    /// The degree (the highest nonzero coefficient; 0 for a constant or zero).
    pub fn degree(&self) -> usize {
        (0..=MAX_DEGREE)
            .rev()
            .find(|&k| self.0[k] != 0.0)
            .unwrap_or(0)
    }

    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|c| c.is_finite())
    }

    /// The real roots in the open interval (0, 1) where the polynomial changes sign, sorted
    /// (for a polynomial of degree at most 4: the derivative of a segment's motion).
    pub fn sign_changes(&self) -> Roots {
        let mut out = Roots::default();
        roots_in(self, &mut out);
        out
    }

    /// The largest |value| on [0, 1] and where: at an end or at a root of the derivative.
    /// A polynomial that is not finite gives NaN.
    pub fn max_abs(&self) -> (f64, f64) {
        self.max_abs_given(self.derivative().sign_changes())
    }

    /// [`max_abs`](Self::max_abs) given the sign changes of the derivative (when the caller
    /// has them already).
    pub fn max_abs_given(&self, turns: Roots) -> (f64, f64) {
        if !self.is_finite() {
            return (f64::NAN, 0.0);
        }
        let mut best = (self.eval(0.0).abs(), 0.0);
        for s in std::iter::once(1.0).chain(turns) {
            let v = self.eval(s).abs();
            if v > best.0 {
                best = (v, s);
            }
        }
        best
    }

    /// The smallest and the largest value on [0, 1], each with where: `[(min, s), (max, s)]`.
    pub fn range(&self) -> [(f64, f64); 2] {
        self.range_given(self.derivative().sign_changes())
    }

    /// [`range`](Self::range) given the sign changes of the derivative.
    pub fn range_given(&self, turns: Roots) -> [(f64, f64); 2] {
        if !self.is_finite() {
            return [(f64::NAN, 0.0), (f64::NAN, 0.0)];
        }
        let v0 = self.eval(0.0);
        let (mut lo, mut hi) = ((v0, 0.0), (v0, 0.0));
        for s in std::iter::once(1.0).chain(turns) {
            let v = self.eval(s);
            if v < lo.0 {
                lo = (v, s);
            }
            if v > hi.0 {
                hi = (v, s);
            }
        }
        [lo, hi]
    }

    /// The total variation on [0, 1] (the sum of |changes| between turning points), given the
    /// sign changes of the derivative.
    pub fn variation_given(&self, turns: Roots) -> f64 {
        let mut prev = self.eval(0.0);
        let mut total = 0.0;
        for s in turns.into_iter().chain([1.0]) {
            let v = self.eval(s);
            total += (v - prev).abs();
            prev = v;
        }
        total
    }
}

/// At most four roots in (0, 1), sorted (no allocation).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Roots {
    len: usize,
    r: [f64; 4],
}

impl Roots {
    fn push(&mut self, x: f64) {
        if self.len < self.r.len() {
            self.r[self.len] = x;
            self.len += 1;
        }
    }

    /// The roots.
    pub fn as_slice(&self) -> &[f64] {
        &self.r[..self.len]
    }

    /// Number of roots.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl IntoIterator for Roots {
    type Item = f64;
    type IntoIter = std::iter::Take<std::array::IntoIter<f64, 4>>;
    fn into_iter(self) -> Self::IntoIter {
        self.r.into_iter().take(self.len)
    }
}

/// The sign-changing roots of `p` (degree at most 4) in (0, 1), in order. Degree 1 and 2 in
/// closed form (the quadratic by the cancellation-free pair of formulas); degree 3 and 4 by
/// bracketing between the derivative's roots (where `p` is monotone) and safeguarded Newton.
fn roots_in(p: &Polynomial, out: &mut Roots) {
    let c = &p.0;
    match p.degree() {
        0 => {}
        1 => {
            let r = -c[0] / c[1];
            if r > 0.0 && r < 1.0 {
                out.push(r);
            }
        }
        2 => {
            let (a, b, k) = (c[2], c[1], c[0]);
            let disc = b * b - 4.0 * a * k;
            // A double root (disc = 0) is no sign change.
            if disc > 0.0 {
                let q = -0.5 * (b + if b < 0.0 { -1.0 } else { 1.0 } * disc.sqrt());
                let (mut r1, mut r2) = (q / a, if q != 0.0 { k / q } else { f64::NAN });
                if r1 > r2 {
                    std::mem::swap(&mut r1, &mut r2);
                }
                for r in [r1, r2] {
                    if r > 0.0 && r < 1.0 {
                        out.push(r);
                    }
                }
            }
        }
        3 | 4 => {
            let dp = p.derivative();
            let critical = dp.sign_changes();
            let mut a = 0.0;
            let mut fa = p.eval(0.0);
            for b in critical.into_iter().chain(std::iter::once(1.0)) {
                let fb = p.eval(b);
                if fa == 0.0 && a > 0.0 {
                    // A root exactly at a critical point: a candidate (the caller compares
                    // values), pushed once.
                    if out.as_slice().last() != Some(&a) {
                        out.push(a);
                    }
                } else if (fa < 0.0) != (fb < 0.0) && fb != 0.0 {
                    out.push(newton_bisect(p, &dp, a, b, fa));
                }
                (a, fa) = (b, fb);
            }
        }
        // Degree 5 is a segment's position itself, never a derivative.
        _ => {
            let dp = p.derivative();
            let mut a = 0.0;
            let mut fa = p.eval(0.0);
            for b in dp.sign_changes().into_iter().chain(std::iter::once(1.0)) {
                let fb = p.eval(b);
                if (fa < 0.0) != (fb < 0.0) && fb != 0.0 && fa != 0.0 {
                    out.push(newton_bisect(p, &dp, a, b, fa));
                }
                (a, fa) = (b, fb);
            }
        }
    }
}

/// The root of `p` in [a, b], where `p(a)` (= `fa`) and `p(b)` differ in sign and `p` is
/// monotone: Newton steps from the bracket's middle, a bisection wherever a step would leave
/// the bracket or not halve it, until the bracket is [`ROOT_WIDTH`] wide or a step is below it.
fn newton_bisect(p: &Polynomial, dp: &Polynomial, mut a: f64, mut b: f64, fa: f64) -> f64 {
    let negative_at_a = fa < 0.0;
    let mut x = 0.5 * (a + b);
    // 53 halvings exhaust [0, 1] to ROOT_WIDTH; Newton needs far fewer.
    for _ in 0..64 {
        let fx = p.eval(x);
        if fx == 0.0 {
            return x;
        }
        if (fx < 0.0) == negative_at_a {
            a = x;
        } else {
            b = x;
        }
        if b - a <= ROOT_WIDTH {
            break;
        }
        let step = fx / dp.eval(x);
        let next = x - step;
        if next > a && next < b && step.abs() < 0.5 * (b - a) {
            if step.abs() <= ROOT_WIDTH {
                return next;
            }
            x = next;
        } else {
            x = 0.5 * (a + b);
        }
    }
    x.clamp(a, b)
}

/// Width (as a fraction of the segment) to which roots are bracketed: the spacing of `f64`
/// just below 1. At an extremum the value is flat, so this locates it far beyond what the
/// value can tell.
pub const ROOT_WIDTH: f64 = f64::EPSILON / 2.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_of_a_product_are_found_in_order() {
        // (s - 0.2)(s - 0.5)(s - 0.9) = s^3 - 1.6 s^2 + 0.73 s - 0.09
        let p = Polynomial([-0.09, 0.73, -1.6, 1.0, 0.0, 0.0]);
        let r = p.sign_changes();
        assert_eq!(r.len(), 3);
        for (got, want) in r.as_slice().iter().zip([0.2, 0.5, 0.9]) {
            assert!((got - want).abs() < 1e-14, "{got} vs {want}");
        }
    }

    #[test]
    fn a_double_root_is_no_sign_change() {
        // (s - 0.5)^2
        let p = Polynomial([0.25, -1.0, 1.0, 0.0, 0.0, 0.0]);
        assert!(p.sign_changes().is_empty());
        let (v, s) = p.max_abs();
        assert_eq!((v, s), (0.25, 0.0));
    }

    #[test]
    fn max_abs_finds_an_interior_peak() {
        // 4 s (1 - s): peak 1 at s = 0.5.
        let p = Polynomial([0.0, 4.0, -4.0, 0.0, 0.0, 0.0]);
        let (v, s) = p.max_abs();
        assert!((v - 1.0).abs() < 1e-15 && (s - 0.5).abs() < 1e-15);
    }
}
