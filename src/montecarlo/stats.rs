//! The statistics of a study: nearest-rank quantiles and the exact (Clopper-Pearson) upper
//! confidence bound of a failure rate.

/// The confidence level of [`failure_rate_upper`].
pub const CONFIDENCE: f64 = 0.95;

/// What the failure rate's bound is, for people and reports.
pub const BOUND_NAME: &str = "one-sided 95 % Clopper-Pearson upper bound";

/// The nearest-rank `q`-quantile of `values` (`0 < q <= 1`): the smallest value with at least
/// a fraction `q` of the values at or below it, `sorted[ceil(q n) - 1]`. A value that is not
/// a number (a run that diverged) ranks above every number, so a quantile that reaches one is
/// NaN. `values` must be sorted by [`rank`]; NaN when empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let n = sorted.len();
    let k = ((q * n as f64).ceil() as usize).clamp(1, n);
    sorted[k - 1]
}

/// The order of [`quantile`]: numbers ascending, then every NaN.
pub fn rank(a: &f64, b: &f64) -> std::cmp::Ordering {
    match (a.is_nan(), b.is_nan()) {
        (false, false) => a.total_cmp(b),
        (x, y) => x.cmp(&y),
    }
}

/// `values` sorted by [`rank`].
pub fn sorted(values: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.into_iter().collect();
    v.sort_by(rank);
    v
}

/// ln P(X <= k) for X ~ Binomial(n, p), 0 < p < 1, by log-sum-exp of the terms (each
/// `ln C(n, i)` built up term by term).
fn ln_cdf(k: usize, n: usize, p: f64) -> f64 {
    let (lp, lq) = (p.ln(), (-p).ln_1p());
    let mut ln_c = 0.0;
    let mut terms = Vec::with_capacity(k + 1);
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        terms.push(ln_c + i as f64 * lp + (n - i) as f64 * lq);
    }
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    top + terms.iter().map(|t| (t - top).exp()).sum::<f64>().ln()
}

/// The exact one-sided upper confidence bound (level [`CONFIDENCE`]) of a rate from `failures`
/// of `samples`: the `p` with P(X <= failures | samples, p) = 1 - CONFIDENCE (Clopper and
/// Pearson 1934), found by bisection to the last bits; 1 when every sample failed, NaN when
/// there are none.
pub fn failure_rate_upper(failures: usize, samples: usize) -> f64 {
    if samples == 0 {
        return f64::NAN;
    }
    if failures >= samples {
        return 1.0;
    }
    let target = (1.0 - CONFIDENCE).ln();
    // The CDF falls as p grows: at p -> 0 it is 1, at p -> 1 it is 0.
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if ln_cdf(failures, samples, mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_forms() {
        // No failure: P(X = 0) = (1 - p)^n = 0.05, so p = 1 - 0.05^(1/n).
        for n in [1, 10, 200, 5000] {
            let want = 1.0 - 0.05_f64.powf(1.0 / n as f64);
            let got = failure_rate_upper(0, n);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "n = {n}: {got} vs {want}"
            );
        }
        // One of one is certain; none of none is unknown.
        assert_eq!(failure_rate_upper(1, 1), 1.0);
        assert!(failure_rate_upper(0, 0).is_nan());
        // n - 1 of n: P(X <= n-1) = 1 - p^n = 0.05, so p = 0.95^(1/n).
        let want = 0.95_f64.powf(1.0 / 20.0);
        assert!((failure_rate_upper(19, 20) - want).abs() <= 1e-12);
    }

    #[test]
    fn nearest_rank() {
        let v = sorted([5.0, 1.0, f64::NAN, 3.0, 2.0]);
        assert_eq!(&v[..4], &[1.0, 2.0, 3.0, 5.0]);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.2), 1.0);
        assert_eq!(quantile(&v, 0.8), 5.0);
        assert!(quantile(&v, 1.0).is_nan());
    }
}
