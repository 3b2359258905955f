"""The exact one-sided 95 % Clopper-Pearson upper bound of a binomial rate, by SciPy.

Argument: `k,n,bound;k,n,bound;...` (armcheck's bounds). For each, the bound must be SciPy's
Beta quantile beta.ppf(0.95, k + 1, n - k) (1 when k = n) within 1e-9 relative, and the
binomial CDF at it must be 0.05 (the definition) within 1e-9. Prints one line per case and
`all agree` when every case does."""
import sys

from scipy import stats

REL = 1e-9  # relative tolerance on the bound
CDF = 1e-9  # absolute tolerance on P(X <= k) = 0.05

ok = True
for case in sys.argv[1].split(";"):
    k, n, ours = case.split(",")
    k, n, ours = int(k), int(n), float(ours)
    want = 1.0 if k >= n else float(stats.beta.ppf(0.95, k + 1, n - k))
    cdf = float(stats.binom.cdf(k, n, ours)) if k < n else 0.05
    good = abs(ours - want) <= REL * want and abs(cdf - 0.05) <= CDF
    ok &= good
    print(f"k={k} n={n} armcheck={ours!r} scipy={want!r} P(X<=k)={cdf!r} {'ok' if good else 'DIFFERS'}")
print("all agree" if ok else "DISAGREE")
