//! Properties of the piecewise-polynomial trajectory: exact extrema against dense sampling, and
//! ros2_control's Hermite interpolation meeting its points' fields.

use armcheck::trajectory::{Interpolation, Origin, Polynomial, Waypoints, interpolate};
use proptest::prelude::*;

/// Dense grid of fractions at which the exact extrema are checked.
const DENSE: usize = 20_000;

/// Rounding allowance of a polynomial value (relative to the sum of |coefficients|, the largest
/// value it can take on [0, 1]).
const VALUE_REL_TOL: f64 = 1e-12;

/// The interpolant at its knots against the points' own fields (relative to their scale).
const KNOT_REL_TOL: f64 = 1e-10;

fn coefficients() -> impl Strategy<Value = [f64; 6]> {
    prop::array::uniform6(-10.0..10.0f64)
}

/// Sum of |c_k|: a bound on |p| over [0, 1].
fn size(p: &Polynomial) -> f64 {
    p.0.iter().map(|c| c.abs()).sum::<f64>().max(1.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The exact max |f| of every derivative is at least every dense sample, and no sample
    /// misses it by more than the grid allows (|f''| <= sum |c''| on [0, 1]).
    #[test]
    fn exact_maxima_bound_dense_sampling(c in coefficients()) {
        let mut p = Polynomial(c);
        for _ in 0..4 {
            let (exact, at) = p.max_abs();
            prop_assert!((0.0..=1.0).contains(&at));
            prop_assert!((p.eval(at).abs() - exact).abs() <= VALUE_REL_TOL * size(&p));
            let dense = (0..=DENSE)
                .map(|k| p.eval(k as f64 / DENSE as f64).abs())
                .fold(0.0, f64::max);
            prop_assert!(dense <= exact + VALUE_REL_TOL * size(&p), "dense {dense} > exact {exact}");
            let curvature = size(&p.derivative().derivative());
            let spacing = 1.0 / DENSE as f64;
            prop_assert!(
                exact - dense <= curvature * spacing * spacing / 8.0 + VALUE_REL_TOL * size(&p),
                "exact {exact} beyond the dense {dense} by more than the grid allows"
            );
            p = p.derivative();
        }
    }

    /// The exact range of a position bounds and meets dense sampling.
    #[test]
    fn exact_ranges_bound_dense_sampling(c in coefficients()) {
        let p = Polynomial(c);
        let [(lo, _), (hi, _)] = p.range();
        let samples: Vec<f64> = (0..=DENSE).map(|k| p.eval(k as f64 / DENSE as f64)).collect();
        let tol = VALUE_REL_TOL * size(&p);
        let curvature = size(&p.derivative().derivative()) / (8.0 * (DENSE * DENSE) as f64);
        let dense_lo = samples.iter().copied().fold(f64::INFINITY, f64::min);
        let dense_hi = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        prop_assert!(lo <= dense_lo + tol && dense_lo - lo <= curvature + tol);
        prop_assert!(hi >= dense_hi - tol && hi - dense_hi <= curvature + tol);
    }

    /// Every root reported changes the sign (or is a root itself), in order, inside (0, 1).
    #[test]
    fn sign_changes_are_sign_changes(r in prop::collection::vec(0.01..0.99f64, 1..4), lead in 0.5..3.0f64) {
        // lead * prod (s - r_i): roots known.
        let mut c = vec![lead];
        for &ri in &r {
            let mut next = vec![0.0; c.len() + 1];
            for (k, &a) in c.iter().enumerate() {
                next[k + 1] += a;
                next[k] -= a * ri;
            }
            c = next;
        }
        let mut coeffs = [0.0; 6];
        coeffs[..c.len()].copy_from_slice(&c);
        let p = Polynomial(coeffs);
        let found = p.sign_changes();
        let mut want = r.clone();
        want.sort_by(f64::total_cmp);
        want.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        // Distinct simple roots are all found, to the precision their separation allows.
        if want.windows(2).all(|w| w[1] - w[0] > 1e-3) {
            prop_assert_eq!(found.len(), want.len());
            for (got, w) in found.as_slice().iter().zip(&want) {
                prop_assert!((got - w).abs() < 1e-9, "{got} vs {w}");
            }
        }
        prop_assert!(found.as_slice().windows(2).all(|w| w[0] <= w[1]));
    }

    /// ros2_control's interpolation meets every point's position, and its velocity and
    /// acceleration where both ends of the segment give them; the kind follows the fields.
    #[test]
    fn hermite_segments_meet_their_points(
        q in prop::collection::vec(prop::collection::vec(-3.0..3.0f64, 2), 2..6),
        v in prop::collection::vec(prop::collection::vec(-2.0..2.0f64, 2), 6),
        a in prop::collection::vec(prop::collection::vec(-5.0..5.0f64, 2), 6),
        fields in prop::collection::vec(0u8..3, 6),
        dt in prop::collection::vec(0.001..2.0f64, 6),
        first in 0.0..1.0f64,
    ) {
        let n = q.len();
        let mut w = Waypoints::default();
        let mut t = first;
        for k in 0..n {
            w.time.push(t);
            t += dt[k];
            w.positions.push(q[k].clone());
            w.velocities.push((fields[k] >= 1).then(|| v[k].clone()));
            w.accelerations.push((fields[k] == 2).then(|| a[k].clone()));
        }
        let traj = interpolate(&w, Origin::Planned).unwrap();
        let lead = usize::from(first > 0.0);
        prop_assert_eq!(traj.num_segments(), n - 1 + lead);
        for k in 0..n {
            let knot = k + lead;
            let scale = |x: f64| KNOT_REL_TOL * x.abs().max(1.0);
            for j in 0..2 {
                // The segment ending at the knot and the one starting there.
                let mut sides = Vec::new();
                if knot > 0 {
                    sides.push((knot - 1, 1.0));
                }
                if knot < traj.num_segments() {
                    sides.push((knot, 0.0));
                }
                for (seg, s) in sides {
                    let x = traj.sample(j, seg, s);
                    prop_assert!((x.q - q[k][j]).abs() <= scale(q[k][j]));
                    // A derivative of order d at an end is a sum of positions over h^d: known
                    // to KNOT_REL_TOL of the positions' size over h^d, beside its own.
                    let h = traj.intervals()[seg];
                    let q_size = 3.0;
                    let kind = traj.interpolations()[seg];
                    if matches!(kind, Interpolation::Cubic | Interpolation::Quintic) {
                        let tol = KNOT_REL_TOL * (v[k][j].abs() + q_size / h);
                        prop_assert!((x.v - v[k][j]).abs() <= tol, "v {} vs {}", x.v, v[k][j]);
                    }
                    if kind == Interpolation::Quintic {
                        let tol = KNOT_REL_TOL * (a[k][j].abs() + q_size / (h * h));
                        prop_assert!((x.a - a[k][j]).abs() <= tol, "a {} vs {}", x.a, a[k][j]);
                    }
                }
            }
        }
        for (seg, kind) in traj.interpolations().iter().enumerate() {
            let (ka, kb) = if seg < lead { (0, 0) } else { (seg - lead, seg - lead + 1) };
            let both = fields[ka].min(fields[kb]);
            let want = match both {
                0 => Interpolation::Linear,
                1 => Interpolation::Cubic,
                _ => Interpolation::Quintic,
            };
            prop_assert_eq!(*kind, want, "segment {}", seg);
        }
    }
}
