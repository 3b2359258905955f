//! The scalar type the core numerics are written over: `f64` for values, [`Dual`] for exact
//! first derivatives, [`Interval`] for enclosures of every value over a box of inputs.
//!
//! The spline system, the constraint functions and the arm's inverse dynamics are generic over
//! [`Real`]. Evaluated on [`Dual`] numbers seeded with a unit tangent on one interval `h_j`,
//! they return the value together with its exact derivative with respect to `h_j`
//! (forward-mode automatic differentiation). No finite differences are used anywhere in the
//! planner; the tests compare these derivatives against finite differences.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

pub mod interval;

pub use interval::Interval;

/// A real number type the core numerics can be evaluated on.
pub trait Real:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    /// A constant (zero derivative).
    fn cst(x: f64) -> Self;
    /// The value, without derivative.
    fn value(self) -> f64;
    /// Sine and cosine together: a derivative type needs both of its value's for either, so
    /// this is the one it implements.
    fn sin_cos(self) -> (Self, Self);
    /// Sine (types whose sine alone is cheaper override it, with the same value).
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    /// Cosine (as [`Real::sin`]).
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// Absolute value (derivative sign(x) x'; at 0 the derivative of +x is taken).
    fn abs(self) -> Self {
        if self.value() < 0.0 { -self } else { self }
    }
    /// `self * k` for a constant `k`: the same value as `self * Self::cst(k)`, which
    /// derivative types compute term by term without the product rule's cross terms.
    fn scale(self, k: f64) -> Self {
        self * Self::cst(k)
    }
    /// `self / k` for a constant `k`: the same value as `self / Self::cst(k)`, which
    /// derivative types compute term by term without the quotient rule's other terms.
    fn divided(self, k: f64) -> Self {
        self / Self::cst(k)
    }
}

impl Real for f64 {
    fn cst(x: f64) -> Self {
        x
    }
    fn value(self) -> f64 {
        self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
}

/// A dual number `v + d ε` with `ε² = 0`: a value and its derivative along one direction,
/// over any [`Real`] scalar: `Dual` (of `f64`) for exact derivatives, `Dual<Interval>` for
/// enclosures of a value and of its derivative over a box (the mean-value form's slope).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dual<T = f64> {
    /// The value.
    pub v: T,
    /// The derivative along the seeded direction.
    pub d: T,
}

impl<T> Dual<T> {
    /// A variable with value `v` and derivative `d`.
    pub fn new(v: T, d: T) -> Self {
        Self { v, d }
    }
}

impl<T: Real> Real for Dual<T> {
    fn cst(x: f64) -> Self {
        Self {
            v: T::cst(x),
            d: T::cst(0.0),
        }
    }
    fn value(self) -> f64 {
        self.v.value()
    }
    fn scale(self, k: f64) -> Self {
        Self {
            v: self.v.scale(k),
            d: self.d.scale(k),
        }
    }
    fn divided(self, k: f64) -> Self {
        Self {
            v: self.v.divided(k),
            d: self.d.divided(k),
        }
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (
            Self {
                v: s,
                d: self.d * c,
            },
            Self {
                v: c,
                d: -self.d * s,
            },
        )
    }
}

impl<T: Real> Add for Dual<T> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
}

impl<T: Real> Sub for Dual<T> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
}

impl<T: Real> Mul for Dual<T> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self {
            v: self.v * o.v,
            d: self.d * o.v + self.v * o.d,
        }
    }
}

impl<T: Real> Div for Dual<T> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        Self {
            v,
            d: (self.d - v * o.d) / o.v,
        }
    }
}

impl<T: Real> Neg for Dual<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            v: -self.v,
            d: -self.d,
        }
    }
}

impl<T: Real> AddAssign for Dual<T> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<T: Real> SubAssign for Dual<T> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

/// A value and its derivatives along `N` directions at once: the vector form of [`Dual`]
/// (Ceres's `Jet`). One evaluation on `Jet<N>` gives `N` columns of a Jacobian, with the value
/// part (and every sine and cosine of it) computed once instead of `N` times; the derivative
/// arithmetic is the same as `N` evaluations on [`Dual`], operation for operation, so the columns
/// are bit-identical to the ones `Dual` gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<const N: usize> {
    /// The value.
    pub v: f64,
    /// The derivatives along the `N` seeded directions.
    pub d: [f64; N],
}

impl<const N: usize> Jet<N> {
    /// A variable with value `v` and derivative 1 along direction `k` (`k >= N`: a constant).
    pub fn seeded(v: f64, k: usize) -> Self {
        let mut d = [0.0; N];
        if let Some(e) = d.get_mut(k) {
            *e = 1.0;
        }
        Self { v, d }
    }

    fn map(self, f: impl Fn(f64) -> f64) -> [f64; N] {
        std::array::from_fn(|k| f(self.d[k]))
    }
}

impl<const N: usize> Real for Jet<N> {
    fn cst(x: f64) -> Self {
        Self { v: x, d: [0.0; N] }
    }
    fn value(self) -> f64 {
        self.v
    }
    fn scale(self, k: f64) -> Self {
        Self {
            v: self.v * k,
            d: self.map(|d| d * k),
        }
    }
    fn divided(self, k: f64) -> Self {
        Self {
            v: self.v / k,
            d: self.map(|d| d / k),
        }
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (
            Self {
                v: s,
                d: self.map(|d| d * c),
            },
            Self {
                v: c,
                d: self.map(|d| -d * s),
            },
        )
    }
}

impl<const N: usize> Add for Jet<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            v: self.v + o.v,
            d: std::array::from_fn(|k| self.d[k] + o.d[k]),
        }
    }
}

impl<const N: usize> Sub for Jet<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            v: self.v - o.v,
            d: std::array::from_fn(|k| self.d[k] - o.d[k]),
        }
    }
}

// The product and quotient rules mix the operators.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize> Mul for Jet<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self {
            v: self.v * o.v,
            d: std::array::from_fn(|k| self.d[k] * o.v + self.v * o.d[k]),
        }
    }
}

// The product and quotient rules mix the operators.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize> Div for Jet<N> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        Self {
            v,
            d: std::array::from_fn(|k| (self.d[k] - v * o.d[k]) / o.v),
        }
    }
}

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            v: -self.v,
            d: self.map(|d| -d),
        }
    }
}

impl<const N: usize> AddAssign for Jet<N> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<const N: usize> SubAssign for Jet<N> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

/// A value with its gradient and Hessian along `N` directions at once (second-order forward
/// mode): `g` the first derivatives, `h` the upper triangle of the second ones, packed by rows
/// (`(a, b)` with `a <= b` at [`Hyper::slot`]); `M` must be `N (N + 1) / 2`. One evaluation
/// gives the whole Hessian of a function of `N` variables, where nested [`Dual`]s need one per
/// pair of directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hyper<const N: usize, const M: usize> {
    /// The value.
    pub v: f64,
    /// The first derivatives.
    pub g: [f64; N],
    /// The second derivatives, upper triangle by rows.
    pub h: [f64; M],
}

impl<const N: usize, const M: usize> Hyper<N, M> {
    const PACKED: () = assert!(M == N * (N + 1) / 2, "M must be N (N + 1) / 2");

    /// Where second derivative `(a, b)` (`a <= b < N`) is in [`Hyper::h`].
    pub const fn slot(a: usize, b: usize) -> usize {
        a * N - a * (a + 1) / 2 + b
    }

    /// A variable with value `v` and derivative 1 along direction `k` (`k >= N`: a constant).
    pub fn seeded(v: f64, k: usize) -> Self {
        let () = Self::PACKED;
        let mut g = [0.0; N];
        if let Some(e) = g.get_mut(k) {
            *e = 1.0;
        }
        Self { v, g, h: [0.0; M] }
    }

    /// The second derivative along `a` and `b` (any order).
    pub fn second(&self, a: usize, b: usize) -> f64 {
        self.h[Self::slot(a.min(b), a.max(b))]
    }

    /// The packed second derivatives, `terms(k, a, b)` at slot `k` of pair `(a, b)`.
    fn packed(terms: impl Fn(usize, usize, usize) -> f64) -> [f64; M] {
        let mut out = [0.0; M];
        let mut k = 0;
        for a in 0..N {
            for b in a..N {
                out[k] = terms(k, a, b);
                k += 1;
            }
        }
        out
    }
}

impl<const N: usize, const M: usize> Real for Hyper<N, M> {
    fn cst(x: f64) -> Self {
        Self {
            v: x,
            g: [0.0; N],
            h: [0.0; M],
        }
    }
    fn value(self) -> f64 {
        self.v
    }
    fn scale(self, k: f64) -> Self {
        Self {
            v: self.v * k,
            g: std::array::from_fn(|a| self.g[a] * k),
            h: std::array::from_fn(|a| self.h[a] * k),
        }
    }
    fn divided(self, k: f64) -> Self {
        Self {
            v: self.v / k,
            g: self.g.map(|d| d / k),
            h: self.h.map(|d| d / k),
        }
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        let g = self.g;
        (
            Self {
                v: s,
                g: std::array::from_fn(|k| c * g[k]),
                h: Self::packed(|k, a, b| c * self.h[k] - s * g[a] * g[b]),
            },
            Self {
                v: c,
                g: std::array::from_fn(|k| -s * g[k]),
                h: Self::packed(|k, a, b| -s * self.h[k] - c * g[a] * g[b]),
            },
        )
    }
}

impl<const N: usize, const M: usize> Add for Hyper<N, M> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            v: self.v + o.v,
            g: std::array::from_fn(|k| self.g[k] + o.g[k]),
            h: std::array::from_fn(|k| self.h[k] + o.h[k]),
        }
    }
}

impl<const N: usize, const M: usize> Sub for Hyper<N, M> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            v: self.v - o.v,
            g: std::array::from_fn(|k| self.g[k] - o.g[k]),
            h: std::array::from_fn(|k| self.h[k] - o.h[k]),
        }
    }
}

// The product and quotient rules mix the operators.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize, const M: usize> Mul for Hyper<N, M> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let (x, y) = (self, o);
        Self {
            v: x.v * y.v,
            g: std::array::from_fn(|k| x.g[k] * y.v + x.v * y.g[k]),
            h: Self::packed(|k, a, b| {
                x.h[k] * y.v + x.v * y.h[k] + (x.g[a] * y.g[b] + x.g[b] * y.g[a])
            }),
        }
    }
}

// The product and quotient rules mix the operators.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize, const M: usize> Div for Hyper<N, M> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        // q = x / y, so x = q y: q'' = (x'' - q y'' - q' y' - y' q') / y.
        let (x, y) = (self, o);
        let v = x.v / y.v;
        let g: [f64; N] = std::array::from_fn(|k| (x.g[k] - v * y.g[k]) / y.v);
        Self {
            v,
            g,
            h: Self::packed(|k, a, b| {
                (x.h[k] - v * y.h[k] - (g[a] * y.g[b] + g[b] * y.g[a])) / y.v
            }),
        }
    }
}

impl<const N: usize, const M: usize> Neg for Hyper<N, M> {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            v: -self.v,
            g: self.g.map(|d| -d),
            h: self.h.map(|d| -d),
        }
    }
}

impl<const N: usize, const M: usize> AddAssign for Hyper<N, M> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<const N: usize, const M: usize> SubAssign for Hyper<N, M> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dual_quotient_and_trig_rules() {
        let x = Dual::new(0.7, 1.0);
        let f = (x * x).sin() / (x + Dual::cst(2.0));
        let exact = (2.0 * 0.7 * (0.49f64).cos() * 2.7 - (0.49f64).sin()) / (2.7 * 2.7);
        // Exact up to rounding of a handful of operations (dimensionless).
        const ROUNDING_TOL: f64 = 1e-14;
        assert!((f.d - exact).abs() < ROUNDING_TOL);
    }

    /// The same rational-trigonometric expression on a `Jet<3>` and on three `Dual`s.
    fn expression<T: Real>(x: [T; 3]) -> T {
        let [a, b, c] = x;
        (a * b).sin() / (c + T::cst(2.0)) - (b - c).cos() * a + (a / b).abs() * (-c)
    }

    #[test]
    fn jet_columns_are_the_duals_bit_for_bit() {
        let x = [0.7, -1.3, 0.4];
        let jet = expression(std::array::from_fn(|i| Jet::<3>::seeded(x[i], i)));
        for k in 0..3 {
            let dual = expression(std::array::from_fn(|i| {
                Dual::new(x[i], if i == k { 1.0 } else { 0.0 })
            }));
            assert_eq!(jet.v.to_bits(), dual.v.to_bits());
            assert_eq!(jet.d[k].to_bits(), dual.d.to_bits());
        }
        // A direction past the width seeds nothing.
        assert_eq!(Jet::<2>::seeded(1.0, 5).d, [0.0; 2]);
    }

    #[test]
    fn sin_cos_is_sin_and_cos_bit_for_bit() {
        fn same<T: Real + PartialEq>(x: T) {
            let (s, c) = x.sin_cos();
            assert!(s == x.sin() && c == x.cos(), "{x:?}");
        }
        same(0.7);
        same(Interval::new(0.3, 0.9));
        same(Dual::new(0.7, -1.3));
        same(Dual::new(Dual::new(0.7, -1.3), Dual::new(0.2, 0.4)));
        same(Jet::<3>::seeded(0.7, 1) * Jet::seeded(-1.3, 2));
        same(Hyper::<3, 6>::seeded(0.7, 1) * Hyper::seeded(-1.3, 2));
    }

    #[test]
    fn scale_and_divided_are_the_product_and_quotient_by_a_constant() {
        // `==` on every part (a zero derivative may differ in its sign: the full rules add
        // the other terms, zeros, to it).
        fn same<T: Real + PartialEq>(x: T) {
            for k in [3.0, -0.7, 1e-300, -2.5e8] {
                assert!(x.scale(k) == x * T::cst(k), "{x:?} * {k}");
                assert!(x.scale(k) == T::cst(k) * x, "{k} * {x:?}");
                assert!(x.divided(k) == x / T::cst(k), "{x:?} / {k}");
            }
        }
        same(0.7);
        same(Dual::new(0.7, -1.3));
        same(Dual::new(Dual::new(0.7, -1.3), Dual::new(0.2, 0.4)));
        same(Jet::<3>::seeded(0.7, 1) * Jet::seeded(-1.3, 2));
        same(Hyper::<3, 6>::seeded(0.7, 1) * Hyper::seeded(-1.3, 2));
    }

    #[test]
    fn hyper_hessian_matches_nested_duals() {
        // Every second derivative of the expression against the nested-dual one of its pair,
        // to rounding of a few dozen operations (dimensionless).
        const ROUNDING_TOL: f64 = 1e-13;
        let x = [0.7, -1.3, 0.4];
        let hyper = expression(std::array::from_fn(|i| Hyper::<3, 6>::seeded(x[i], i)));
        for a in 0..3 {
            for b in 0..3 {
                let unit = |i: usize, k: usize| if i == k { 1.0 } else { 0.0 };
                let nested = expression(std::array::from_fn(|i| {
                    Dual::new(Dual::new(x[i], unit(i, a)), Dual::new(unit(i, b), 0.0))
                }));
                let (h, n) = (hyper.second(a, b), nested.d.d);
                assert!(
                    (h - n).abs() <= ROUNDING_TOL * (1.0 + n.abs()),
                    "({a}, {b}): {h} vs {n}"
                );
                assert!((hyper.g[b] - nested.d.v).abs() <= ROUNDING_TOL * (1.0 + nested.d.v.abs()));
            }
        }
        assert_eq!(hyper.v.to_bits(), expression(x).to_bits());
    }
}
