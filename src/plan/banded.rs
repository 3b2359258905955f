//! The timing problem in the banded formulation: the intervals and the knot accelerations are
//! both variables, the spline's velocity continuity their equality constraints, and every limit
//! row local to its segment, so the Jacobian and the Lagrangian's Hessian are block-banded and
//! the SQP's subproblems grow linearly with the path.
//!
//! ```text
//! x = (h_0 .. h_{S-1}, M_{k,j} for the interior knots k = 1..S-1 and joints j)
//! minimise  Σ h_i
//! subject to  (v_j(end of segment k-1) - v_j(start of segment k)) / V_j = 0   every interior knot
//!             the rows of [`TimingProblem`], each on its own segment's variables
//!             h_i >= h_min
//! ```
//!
//! Segment `i` depends on `h_i`, the accelerations of its two knots and, through the virtual
//! knots' positions (`q_1 = q_0 + h_0² M_1/6`, `q_{S-1} = q_S + h_{S-1}² M_{S-1}/6`), on `h_0`
//! (segment 1) and `h_{S-1}` (segment S-2): a handful of variables ([`BandedProblem::segment_vars`]).
//! First derivatives are exact by [`Jet`] numbers seeded on those variables, second
//! derivatives exact by one [`Hyper`] evaluation per block (nested duals, `Dual<Dual>`, one
//! evaluation per pair, for blocks of more than 10 variables): the SQP gets the Lagrangian's
//! exact Hessian as one small block per segment and per continuity equation.
//! A feasible point of this problem is exactly a point of [`TimingProblem`] (the continuity
//! equations are the spline system), so both have the same optima.

use nalgebra::{DMatrix, DVector};

use crate::plan::spline::JointSpline;
use crate::plan::splines::Splines;
use crate::plan::sqp::{Cone, HessianBlock, Nlp, SparseRows, bernstein_min};
use crate::plan::timing::{RowKind, TimingProblem};
use crate::problem::Problem;
use crate::scalar::{Dual, Hyper, Jet, Real};

/// A moving row's fraction counts as stationary (its curvature then includes the fraction's
/// own, see [`BandedProblem::lagrangian_hessian`]) where the row's derivative along the
/// fraction is at most this, relative to `1 + |f_ss|` (dimensionless: the peak locators stop at
/// 1e-14 of a segment).
const STATIONARY_TOL: f64 = 1e-8;

/// Directions one first-derivative evaluation carries ([`Jet`] width) where a segment's
/// variables are more than 6: a segment of a 2R arm has 5 to 7 variables, of a 3R arm 7 to 9.
const FIRST_CHUNK: usize = 8;

/// Rows with their multipliers.
type Weighted = Vec<(usize, f64)>;

/// The banded timing NLP over one [`TimingProblem`]'s rows.
pub struct BandedProblem<'a> {
    timing: &'a TimingProblem<'a>,
    joints: usize,
    segments: usize,
    /// Scale of each joint's continuity rows (rad/s or m/s): its velocity limit, else its
    /// largest knot speed at the start.
    velocity_scale: Vec<f64>,
    /// The inequality rows of each segment (indices into the timing problem's rows).
    by_segment: Vec<Vec<usize>>,
    /// The variables each segment depends on, all joints ([`Self::segment_vars`]).
    vars_of_segment: Vec<Vec<usize>>,
    /// The variables each continuity row depends on (its two segments, its joint).
    vars_of_equality: Vec<Vec<usize>>,
    /// Step floors: `h_min` for intervals, none (infinite) for accelerations.
    floors: Vec<f64>,
}

impl<'a> BandedProblem<'a> {
    /// The banded problem of `timing`, and the point of it at the intervals `h` (their knot
    /// accelerations solved): `None` where `h` gives no spline.
    pub fn new(timing: &'a TimingProblem<'a>, h: &[f64]) -> Option<(Self, Vec<f64>)> {
        let problem = timing.problem();
        let splines = Splines::new(&problem.points, h).ok()?;
        let joints = problem.num_joints();
        let segments = h.len();
        let mut x = h.to_vec();
        let mut floors = vec![problem.min_interval; segments];
        let mut largest_v = vec![0.0_f64; joints];
        for k in 1..segments {
            for j in 0..joints {
                let spline = splines.joint(j);
                let m = spline.knot_accelerations()[k];
                x.push(m);
                largest_v[j] = largest_v[j].max(spline.state(k, 0.0).v.abs());
            }
        }
        // The accelerations' steps are unbounded: the continuity equations hold them to the
        // intervals' (bounding them too cost 11 % more time at 100 points, 2R, for no fewer
        // iterations).
        floors.resize(segments + (segments - 1) * joints, f64::INFINITY);
        let velocity_scale = (0..joints)
            .map(|j| {
                problem
                    .limits
                    .velocity
                    .as_ref()
                    .map_or(largest_v[j], |v| v[j])
                    .max(f64::MIN_POSITIVE.sqrt())
            })
            .collect();
        let mut by_segment = vec![Vec::new(); segments];
        for (r, row) in timing.rows.iter().enumerate() {
            by_segment[row.segment].push(r);
        }
        let mut banded = Self {
            timing,
            joints,
            segments,
            velocity_scale,
            by_segment,
            vars_of_segment: Vec::new(),
            vars_of_equality: Vec::new(),
            floors,
        };
        let all_joints: Vec<usize> = (0..joints).collect();
        banded.vars_of_segment = (0..segments)
            .map(|i| banded.segment_vars(&[i], &all_joints))
            .collect();
        banded.vars_of_equality = (0..banded.num_equalities())
            .map(|e| {
                let (k, j) = banded.equality(e);
                banded.segment_vars(&[k - 1, k], &[j])
            })
            .collect();
        Some((banded, x))
    }

    /// The intervals of a point.
    pub fn intervals<'x>(&self, x: &'x [f64]) -> &'x [f64] {
        &x[..self.segments]
    }

    fn problem(&self) -> &Problem {
        self.timing.problem()
    }

    /// Index of the acceleration of interior knot `k` (1..S-1), joint `j`.
    fn m_index(&self, k: usize, j: usize) -> usize {
        self.segments + (k - 1) * self.joints + j
    }

    /// Number of continuity rows (the first constraints).
    pub fn num_equalities(&self) -> usize {
        (self.segments - 1) * self.joints
    }

    /// The variables segments `segments` depend on for joints `joints`, ascending.
    pub fn segment_vars(&self, segments: &[usize], joints: &[usize]) -> Vec<usize> {
        let last = self.segments - 1;
        let mut vars: Vec<usize> = segments.to_vec();
        for &i in segments {
            for k in [i, i + 1] {
                if (1..=last).contains(&k) {
                    vars.extend(joints.iter().map(|&j| self.m_index(k, j)));
                }
                if k == 1 {
                    vars.push(0);
                }
                if k == last {
                    vars.push(last);
                }
            }
        }
        vars.sort_unstable();
        vars.dedup();
        vars
    }

    /// Position of knot `k` of joint `j`, with the variables' values from `val`.
    fn knot_position<T: Real>(
        &self,
        k: usize,
        j: usize,
        val: &(impl Fn(usize) -> T + ?Sized),
    ) -> T {
        let points = &self.problem().points;
        let last = self.segments;
        let sixth = T::cst(1.0 / 6.0);
        if k == 1 {
            let h = val(0);
            T::cst(points[0][j]) + h * h * sixth * val(self.m_index(1, j))
        } else if k == last - 1 {
            let h = val(last - 1);
            T::cst(points[points.len() - 1][j]) + h * h * sixth * val(self.m_index(k, j))
        } else if k == 0 {
            T::cst(points[0][j])
        } else if k == last {
            T::cst(points[points.len() - 1][j])
        } else {
            T::cst(points[k - 1][j])
        }
    }

    /// Acceleration of knot `k` of joint `j` (zero at both ends).
    fn knot_acceleration<T: Real>(
        &self,
        k: usize,
        j: usize,
        val: &(impl Fn(usize) -> T + ?Sized),
    ) -> T {
        if k == 0 || k == self.segments {
            T::cst(0.0)
        } else {
            val(self.m_index(k, j))
        }
    }

    /// Segment `i` of joint `j` as a one-segment spline.
    fn joint_segment<T: Real>(
        &self,
        i: usize,
        j: usize,
        val: &(impl Fn(usize) -> T + ?Sized),
    ) -> JointSpline<T> {
        JointSpline::segment(
            val(i),
            [
                self.knot_position(i, j, val),
                self.knot_position(i + 1, j, val),
            ],
            [
                self.knot_acceleration(i, j, val),
                self.knot_acceleration(i + 1, j, val),
            ],
        )
    }

    /// The continuity row of interior knot `k`, joint `j`.
    fn continuity<T: Real>(&self, k: usize, j: usize, val: &(impl Fn(usize) -> T + ?Sized)) -> T {
        let left = self.joint_segment(k - 1, j, val).state(0, T::cst(1.0)).v;
        let right = self.joint_segment(k, j, val).state(0, T::cst(0.0)).v;
        (left - right).divided(self.velocity_scale[j])
    }

    /// Values of the inequality rows `rows` (all on segment `i`).
    fn segment_rows<T: Real>(
        &self,
        i: usize,
        rows: &[usize],
        peak_at: &[f64],
        val: &(impl Fn(usize) -> T + ?Sized),
        moving: Option<T>,
    ) -> Vec<T> {
        let joints = (0..self.joints)
            .map(|j| self.joint_segment(i, j, val))
            .collect();
        self.timing
            .evaluate_on(&Splines::from_joints(joints), rows, peak_at, true, moving)
    }

    /// The whole trajectory of a point; `None` where an interval is not positive and finite.
    fn splines(&self, x: &[f64]) -> Option<Splines<f64>> {
        let h = self.intervals(x);
        if !h.iter().all(|v| *v > 0.0 && v.is_finite()) {
            return None;
        }
        let m: Vec<Vec<f64>> = (0..self.joints)
            .map(|j| (1..self.segments).map(|k| x[self.m_index(k, j)]).collect())
            .collect();
        Some(Splines::from_accelerations(&self.problem().points, h, &m))
    }

    /// The knot and joint of equality `e`.
    fn equality(&self, e: usize) -> (usize, usize) {
        (e / self.joints + 1, e % self.joints)
    }

    /// First derivatives of the rows `which` along each of `vars`, flat by row:
    /// `out[r * vars.len() + a]` is `∂row_r/∂vars[a]` (so a row's derivatives are
    /// contiguous). By jets of width 6 where the variables fit (a 2R arm's
    /// segment has 5 to 7), else [`FIRST_CHUNK`] of them per evaluation.
    fn first(&self, x: &[f64], vars: &[usize], which: &Rows) -> Vec<f64> {
        if vars.len() <= 6 {
            self.first_by::<6>(x, vars, which)
        } else {
            self.first_by::<FIRST_CHUNK>(x, vars, which)
        }
    }

    /// [`Self::first`] by jets of width `N`.
    fn first_by<const N: usize>(&self, x: &[f64], vars: &[usize], which: &Rows) -> Vec<f64> {
        let nv = vars.len();
        let mut out = Vec::new();
        let mut rows = 0;
        for (c, chunk) in vars.chunks(N).enumerate() {
            let val = |v: usize| {
                let slot = chunk.iter().position(|&c| c == v).unwrap_or(N);
                Jet::<N>::seeded(x[v], slot)
            };
            let values = match *which {
                Rows::Continuity { k, j } => vec![self.continuity(k, j, &val)],
                Rows::Segment { i, rows, peak_at } => {
                    self.segment_rows(i, rows, peak_at, &val, None)
                }
                Rows::Cone { row } => self
                    .velocity_coefficients(row, &val)
                    .map_or_else(Vec::new, |c| c.to_vec()),
            };
            if c == 0 {
                rows = values.len();
                out = vec![0.0; rows * nv];
            }
            for (r, d) in values.iter().enumerate().take(rows) {
                out[r * nv + c * N..r * nv + c * N + chunk.len()]
                    .copy_from_slice(&d.d[..chunk.len()]);
            }
        }
        out
    }

    /// The Hessian of `term` over `vars` and, if `s` is given, the fraction `s` last, with
    /// `∂term/∂s` at that point: by one [`Hyper`] evaluation where the variables fit its width
    /// (up to 3 joints every block, 4 joints all but a moving row's; the narrowest of 5, 6 and
    /// 10 that fits, as a 2R arm's interior segment has 5 variables), else by nested duals, one
    /// evaluation per pair. Both are exact; they differ by rounding.
    fn second(
        &self,
        x: &[f64],
        vars: &[usize],
        s: Option<f64>,
        term: &Term,
    ) -> (DMatrix<f64>, f64) {
        match vars.len() + usize::from(s.is_some()) {
            p if p <= 5 => self.second_hyper::<5, 15>(x, vars, s, term),
            p if p <= 6 => self.second_hyper::<6, 21>(x, vars, s, term),
            p if p <= 10 => self.second_hyper::<10, 55>(x, vars, s, term),
            _ => self.second_nested(x, vars, s, term),
        }
    }

    /// [`Self::second`] by one [`Hyper`] of width `N` (at least the variables and the fraction).
    fn second_hyper<const N: usize, const M: usize>(
        &self,
        x: &[f64],
        vars: &[usize],
        s: Option<f64>,
        term: &Term,
    ) -> (DMatrix<f64>, f64) {
        let p = vars.len() + usize::from(s.is_some());
        let val = |v: usize| {
            let slot = vars.iter().position(|&c| c == v).unwrap_or(N);
            Hyper::<N, M>::seeded(x[v], slot)
        };
        // Slot `vars.len()` is the fraction.
        let fraction = s.map(|s| Hyper::seeded(s, vars.len()));
        let r = term.eval(self, &val, fraction);
        let hess = DMatrix::from_fn(p, p, |a, b| r.second(a, b));
        let slope = if s.is_some() { r.g[vars.len()] } else { 0.0 };
        (hess, slope)
    }

    /// [`Self::second`] by nested duals.
    fn second_nested(
        &self,
        x: &[f64],
        vars: &[usize],
        s: Option<f64>,
        term: &Term,
    ) -> (DMatrix<f64>, f64) {
        let p = vars.len() + usize::from(s.is_some());
        let mut hess = DMatrix::zeros(p, p);
        let mut slope = 0.0;
        let unit = |a: usize, b: usize| f64::from(u8::from(a == b));
        for a in 0..p {
            for b in a..p {
                // Slot `vars.len()` is the fraction.
                let val = |v: usize| {
                    let da = vars.get(a).map_or(0.0, |&va| unit(v, va));
                    let db = vars.get(b).map_or(0.0, |&vb| unit(v, vb));
                    Dual::new(Dual::new(x[v], da), Dual::new(db, 0.0))
                };
                let fraction = s.map(|s| {
                    let (da, db) = (unit(a, vars.len()), unit(b, vars.len()));
                    Dual::new(Dual::new(s, da), Dual::new(db, 0.0))
                });
                let r = term.eval(self, &val, fraction);
                hess[(a, b)] = r.d.d;
                hess[(b, a)] = r.d.d;
                if a == vars.len() {
                    slope = r.v.d;
                }
            }
        }
        (hess, slope)
    }
}

/// Rows whose first derivatives [`BandedProblem::first`] takes.
enum Rows<'a> {
    /// The continuity row of knot `k`, joint `j`.
    Continuity { k: usize, j: usize },
    /// The inequality rows `rows`, all on segment `i`.
    Segment {
        i: usize,
        rows: &'a [usize],
        peak_at: &'a [f64],
    },
    /// The Bernstein coefficients of velocity row `row`'s cone.
    Cone { row: usize },
}

/// A term of the Lagrangian whose Hessian block [`BandedProblem::second`] takes: generic over
/// the scalar, so one definition serves [`Hyper`] and nested [`Dual`]s.
enum Term<'a> {
    /// `λ` times the continuity row of knot `k`, joint `j`.
    Continuity { k: usize, j: usize, lambda: f64 },
    /// The sum of rows at fixed places on segment `i`, each times its weight.
    Fixed {
        i: usize,
        rows: &'a [usize],
        weights: &'a [f64],
        peak_at: &'a [f64],
    },
    /// `λ` times one row on segment `i` that follows a moving point (its fraction given).
    Moving {
        i: usize,
        row: usize,
        lambda: f64,
        peak_at: &'a [f64],
    },
    /// The weighted sum of a velocity cone's Bernstein coefficients.
    Cone { row: usize, weights: [f64; 3] },
}

impl Term<'_> {
    fn eval<T: Real>(&self, p: &BandedProblem, val: &dyn Fn(usize) -> T, s: Option<T>) -> T {
        match *self {
            Term::Continuity { k, j, lambda } => p.continuity(k, j, val).scale(lambda),
            Term::Fixed {
                i,
                rows,
                weights,
                peak_at,
            } => p
                .segment_rows(i, rows, peak_at, val, None)
                .iter()
                .zip(weights)
                .fold(T::cst(0.0), |sum, (c, &w)| sum + c.scale(w)),
            Term::Moving {
                i,
                row,
                lambda,
                peak_at,
            } => p.segment_rows(i, &[row], peak_at, val, s)[0].scale(lambda),
            Term::Cone { row, weights } => {
                p.velocity_coefficients(row, val).map_or(T::cst(0.0), |c| {
                    c.iter()
                        .zip(weights)
                        .fold(T::cst(0.0), |sum, (c, w)| sum + c.scale(w))
                })
            }
        }
    }
}

impl Nlp for BandedProblem<'_> {
    fn num_vars(&self) -> usize {
        self.segments + self.num_equalities()
    }

    fn lower_bounds(&self) -> Vec<f64> {
        let mut lower = vec![self.problem().min_interval; self.segments];
        lower.resize(self.num_vars(), f64::NEG_INFINITY);
        lower
    }

    fn objective(&self, x: &[f64]) -> f64 {
        self.intervals(x).iter().sum()
    }

    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        DVector::from_fn(x.len(), |i, _| f64::from(u8::from(i < self.segments)))
    }

    fn num_equalities(&self) -> usize {
        BandedProblem::num_equalities(self)
    }

    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        let ne = self.num_equalities();
        let Some(splines) = self.splines(x) else {
            return vec![f64::INFINITY; ne + self.timing.rows.len()];
        };
        let val = |v: usize| x[v];
        let mut c: Vec<f64> = (0..ne)
            .map(|e| {
                let (k, j) = self.equality(e);
                self.continuity(k, j, &val)
            })
            .collect();
        let all: Vec<usize> = (0..self.timing.rows.len()).collect();
        let peak_at = self.timing.peak_fractions(&splines);
        c.extend(self.timing.evaluate(&splines, &all, &peak_at));
        c
    }

    fn jacobian(&self, x: &[f64], rows: &[usize]) -> SparseRows {
        let ne = self.num_equalities();
        let Some(splines) = self.splines(x) else {
            return SparseRows::not_finite(rows.len());
        };
        let peak_at = self.timing.peak_fractions(&splines);
        // Inequality rows by segment (a counting sort: `start[i]..start[i + 1]` of `slots` and
        // `local` are segment i's), so that one evaluation per segment serves them all.
        let segment_of = |r: usize| self.timing.rows[r - ne].segment;
        let mut start = vec![0_usize; self.segments + 1];
        for &r in rows.iter().filter(|&&r| r >= ne) {
            start[segment_of(r) + 1] += 1;
        }
        for i in 0..self.segments {
            start[i + 1] += start[i];
        }
        // Room for every row's entries: at most its segment's variables (a continuity row's
        // at most 7).
        let room = (0..self.segments)
            .map(|i| (start[i + 1] - start[i]) * self.vars_of_segment[i].len())
            .sum::<usize>()
            + 7 * (rows.len() - start[self.segments]);
        let mut out = SparseRows::with_empty_rows(rows.len(), room);
        let mut next = start.clone();
        let mut slots = vec![0; start[self.segments]];
        let mut local = vec![0; start[self.segments]];
        for (slot, &r) in rows.iter().enumerate() {
            if r < ne {
                let (k, j) = self.equality(r);
                let vars = &self.vars_of_equality[r];
                let d = self.first(x, vars, &Rows::Continuity { k, j });
                out.set(slot, vars.iter().zip(&d).map(|(&v, &d)| (v, d)));
            } else {
                let at = &mut next[segment_of(r)];
                slots[*at] = slot;
                local[*at] = r - ne;
                *at += 1;
            }
        }
        for i in 0..self.segments {
            let (a, b) = (start[i], start[i + 1]);
            if a == b {
                continue;
            }
            let vars = &self.vars_of_segment[i];
            let which = Rows::Segment {
                i,
                rows: &local[a..b],
                peak_at: &peak_at,
            };
            let d = self.first(x, vars, &which);
            for (&slot, row) in slots[a..b].iter().zip(d.chunks_exact(vars.len())) {
                out.set(
                    slot,
                    vars.iter()
                        .zip(row)
                        .map(|(&v, &d)| (v, d))
                        .filter(|e| e.1 != 0.0),
                );
            }
        }
        out
    }

    fn lagrangian_hessian(&self, x: &[f64], multipliers: &[f64]) -> Option<Vec<HessianBlock>> {
        let ne = self.num_equalities();
        let mut blocks = Vec::new();
        let Some(splines) = self.splines(x) else {
            return Some(blocks);
        };
        for (e, &lambda) in multipliers.iter().enumerate().take(ne) {
            if lambda == 0.0 {
                continue;
            }
            let (k, j) = self.equality(e);
            let vars = &self.vars_of_equality[e];
            let (values, _) = self.second(x, vars, None, &Term::Continuity { k, j, lambda });
            blocks.push(HessianBlock {
                vars: vars.clone(),
                values,
            });
        }
        let peak_at = self.timing.peak_fractions(&splines);
        for (i, rows) in self.by_segment.iter().enumerate() {
            let active: Vec<(usize, f64)> = rows
                .iter()
                .map(|&r| (r, multipliers.get(ne + r).copied().unwrap_or(0.0)))
                .filter(|e| e.1 != 0.0)
                .collect();
            if active.is_empty() {
                continue;
            }
            let vars = &self.vars_of_segment[i];
            // Rows at fixed places in one pass; a row that follows a moving point with its
            // fraction as one more variable, eliminated: at a stationary fraction s*(x) the
            // row's curvature is f_xx - f_xs f_sx / f_ss (implicit function theorem).
            let (moving, fixed): (Weighted, Weighted) = active.iter().partition(|e| {
                self.timing
                    .moving_fraction(e.0, &splines, &peak_at)
                    .is_some()
            });
            if !fixed.is_empty() {
                let (rows, weights): (Vec<usize>, Vec<f64>) = fixed.iter().copied().unzip();
                let term = Term::Fixed {
                    i,
                    rows: &rows,
                    weights: &weights,
                    peak_at: &peak_at,
                };
                let (values, _) = self.second(x, vars, None, &term);
                blocks.push(HessianBlock {
                    vars: vars.clone(),
                    values,
                });
            }
            for &(r, lambda) in &moving {
                let s = self.timing.moving_fraction(r, &splines, &peak_at);
                let term = Term::Moving {
                    i,
                    row: r,
                    lambda,
                    peak_at: &peak_at,
                };
                let (full, slope) = self.second(x, vars, s, &term);
                let p = vars.len();
                let fss = full[(p, p)];
                let stationary = s.is_some_and(|s| s > 0.0 && s < 1.0)
                    && fss != 0.0
                    && slope.abs() <= STATIONARY_TOL * (1.0 + fss.abs());
                let mut values = full.view((0, 0), (p, p)).into_owned();
                if stationary {
                    let fxs = full.view((0, p), (p, 1)).into_owned();
                    values -= &fxs * fxs.transpose() / fss;
                }
                blocks.push(HessianBlock {
                    vars: vars.clone(),
                    values,
                });
            }
        }
        Some(blocks)
    }

    fn step_floors(&self) -> Option<Vec<f64>> {
        Some(self.floors.clone())
    }
}

/// The banded problem with every moving velocity-peak row ([`RowKind::PeakVelocity`]) as a
/// cone ([`Nlp::cone`]) for the SQP: the row bounds `sign v(s) <= V` over its whole segment,
/// and the velocity is quadratic in the fraction `s`, so the row holds exactly where the
/// Bernstein coefficients of `1 - sign v(s) / V`,
///
/// ```text
/// c0 = 1 - sign v(0) / V,   c1 = 1 - sign (v(0) + h a(0) / 2) / V,   c2 = 1 - sign v(1) / V,
/// ```
///
/// lie in the cone of quadratics nonnegative on `[0, 1]`. The coefficients are smooth (polynomial
/// in the segment's accelerations, rational in its interval), where the row itself, the
/// velocity at its stationary point, is not twice differentiable at a segment that cruises at
/// the limit (both knot accelerations zero: the cone's vertex). Its value here is the exact
/// maximum, `-min_s` of that quadratic (at the sign's own maximum, never at a minimum). The
/// interior-point solver takes the plain [`BandedProblem`].
pub struct ConicVelocity<'p, 'a>(pub &'p BandedProblem<'a>);

impl BandedProblem<'_> {
    /// The cone coefficients of inequality row `row` (an index into the timing problem's rows)
    /// if it is a moving velocity peak, with the variables' values from `val`.
    fn velocity_coefficients<T: Real>(
        &self,
        row: usize,
        val: &(impl Fn(usize) -> T + ?Sized),
    ) -> Option<[T; 3]> {
        let row = self.timing.rows.get(row)?;
        if row.kind != RowKind::PeakVelocity {
            return None;
        }
        let segment = self.joint_segment(row.segment, row.joint, val);
        let (start, end) = (segment.state(0, T::cst(0.0)), segment.state(0, T::cst(1.0)));
        let middle = start.v + val(row.segment) * start.a * T::cst(0.5);
        let (one, scale) = (T::cst(1.0), T::cst(row.sign / row.limit));
        Some([
            one - scale * start.v,
            one - scale * middle,
            one - scale * end.v,
        ])
    }

    /// The variables of row `row`'s cone (its segment, its joint).
    fn cone_vars(&self, row: usize) -> Vec<usize> {
        let r = &self.timing.rows[row];
        self.segment_vars(&[r.segment], &[r.joint])
    }
}

impl Nlp for ConicVelocity<'_, '_> {
    fn num_vars(&self) -> usize {
        self.0.num_vars()
    }

    fn lower_bounds(&self) -> Vec<f64> {
        self.0.lower_bounds()
    }

    fn objective(&self, x: &[f64]) -> f64 {
        self.0.objective(x)
    }

    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        self.0.gradient(x)
    }

    fn num_equalities(&self) -> usize {
        self.0.num_equalities()
    }

    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        let mut c = self.0.constraints(x);
        let ne = self.0.num_equalities();
        if c.get(ne).is_some_and(|v| v.is_finite()) {
            let val = |v: usize| x[v];
            for (r, value) in c.iter_mut().enumerate().skip(ne) {
                if let Some(coefficients) = self.0.velocity_coefficients(r - ne, &val) {
                    *value = -bernstein_min(coefficients);
                }
            }
        }
        c
    }

    fn jacobian(&self, x: &[f64], rows: &[usize]) -> SparseRows {
        self.0.jacobian(x, rows)
    }

    fn lagrangian_hessian(&self, x: &[f64], multipliers: &[f64]) -> Option<Vec<HessianBlock>> {
        self.0.lagrangian_hessian(x, multipliers)
    }

    fn step_floors(&self) -> Option<Vec<f64>> {
        self.0.step_floors()
    }

    fn cone(&self, x: &[f64], row: usize) -> Option<Cone> {
        let r = row.checked_sub(self.0.num_equalities())?;
        let values = self.0.velocity_coefficients(r, &|v: usize| x[v])?;
        let vars = self.0.cone_vars(r);
        let d = self.0.first(x, &vars, &Rows::Cone { row: r });
        let gradients = std::array::from_fn(|j| {
            vars.iter()
                .enumerate()
                .map(|(a, &v)| (v, d.get(j * vars.len() + a).copied().unwrap_or(f64::NAN)))
                .filter(|e| e.1 != 0.0)
                .collect()
        });
        Some(Cone { values, gradients })
    }

    fn cone_hessian(&self, x: &[f64], row: usize, weights: [f64; 3]) -> Option<HessianBlock> {
        let r = row.checked_sub(self.0.num_equalities())?;
        self.0.velocity_coefficients(r, &|v: usize| x[v])?;
        let vars = self.0.cone_vars(r);
        let (values, _) = self
            .0
            .second(x, &vars, None, &Term::Cone { row: r, weights });
        Some(HessianBlock { vars, values })
    }
}
