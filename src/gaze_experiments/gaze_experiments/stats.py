"""Small-sample statistics for the experiments: a thin layer over scipy.stats. ROS-free.

scipy computes; this module only shapes its answers into the records the reports print:

- ``mean_ci``: mean with its Student-t confidence interval (the paper's 95% CIs),
  ``scipy.stats.t``.
- ``paired_test``: the same seeds under two strategies (the sweep's design),
  ``scipy.stats.ttest_rel``.
- ``welch_test``: two samples without assuming equal variances,
  ``scipy.stats.ttest_ind(equal_var=False)``.
- ``linregress``: least-squares slope with its t-based CI, for trends over a
  condition (findings 2-4 of the paper), ``scipy.stats.linregress``.
- ``sign_test``: how many of a finding's tests point one way, ``scipy.stats.binomtest``.

A sample of one has no spread: its CI and p values are NaN, never a guess. Samples
with no spread at all (every difference the same) are answered here, not by scipy,
which returns NaN or warns for them: equal means give p = 1, a constant offset p = 0.
"""
import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as _sp

NAN = float("nan")


def t_critical(df, level=0.95):
    """Two-sided critical value of Student's t: t_{(1 + level) / 2, df}."""
    return float(_sp.t.ppf(0.5 + level / 2.0, df))


def _sample(x):
    a = np.asarray(list(x) if not isinstance(x, np.ndarray) else x, dtype=float).ravel()
    if a.size and not np.all(np.isfinite(a)):
        raise ValueError("sample has non-finite values")
    return a


def _no_spread(a):
    return a.size == 0 or float(np.ptp(a)) == 0.0


@dataclass(frozen=True)
class Summary:
    n: int
    mean: float
    sd: float
    se: float
    half_width: float       # of the CI
    low: float
    high: float
    level: float = 0.95

    def as_dict(self):
        return asdict(self)


def mean_ci(x, level=0.95):
    """Mean of ``x`` with its two-sided Student-t confidence interval (df = n - 1)."""
    a = _sample(x)
    n = int(a.size)
    if n == 0:
        return Summary(0, NAN, NAN, NAN, NAN, NAN, NAN, level)
    m = float(a.mean())
    if n == 1:
        return Summary(1, m, NAN, NAN, NAN, NAN, NAN, level)
    sd = 0.0 if _no_spread(a) else float(a.std(ddof=1))
    se = sd / math.sqrt(n)
    hw = t_critical(n - 1, level) * se
    return Summary(n, m, sd, se, hw, m - hw, m + hw, level)


class _Tested:
    """``significant`` and ``as_dict`` of a test result with fields ``p`` and ``level``,
    the same for a comparison of means and for a trend."""

    @property
    def significant(self):
        return bool(self.p < 1.0 - self.level) if math.isfinite(self.p) else False

    def as_dict(self):
        d = asdict(self)
        d["significant"] = self.significant
        return d


@dataclass(frozen=True)
class Comparison(_Tested):
    """mean(x) - mean(y) with its CI and a two-sided t test."""
    kind: str               # welch | paired
    n_x: int
    n_y: int
    diff: float
    se: float
    t: float
    df: float
    p: float
    low: float
    high: float
    level: float = 0.95


def _constant(kind, nx, ny, diff, df, level):
    """Neither sample varies: identical means give p = 1, a constant offset p = 0."""
    p = 1.0 if diff == 0.0 else 0.0
    t = 0.0 if diff == 0.0 else math.copysign(math.inf, diff)
    return Comparison(kind, nx, ny, diff, 0.0, t, float(df), p, diff, diff, level)


def _quiet(test, *args, **kwargs):
    """scipy warns of 'catastrophic cancellation' when one sample is constant; its
    variance is then exactly 0 and the test exact, so that warning says nothing here."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Precision loss occurred", category=RuntimeWarning)
        return test(*args, **kwargs)


def _from_scipy(kind, nx, ny, diff, res, level):
    ci = res.confidence_interval(confidence_level=level)
    t = float(res.statistic)
    se = diff / t if t != 0.0 else float((ci.high - ci.low) / (2.0 * t_critical(float(res.df), level)))
    return Comparison(kind, nx, ny, diff, abs(se), t, float(res.df), float(res.pvalue),
                      float(ci.low), float(ci.high), level)


def welch_test(x, y, level=0.95):
    """Welch's two-sample t test and CI of mean(x) - mean(y) (Welch-Satterthwaite df)."""
    a, b = _sample(x), _sample(y)
    nx, ny = int(a.size), int(b.size)
    if nx < 2 or ny < 2:
        diff = float(a.mean() - b.mean()) if nx and ny else NAN
        return Comparison("welch", nx, ny, diff, NAN, NAN, NAN, NAN, NAN, NAN, level)
    diff = float(a.mean() - b.mean())
    if _no_spread(a) and _no_spread(b):
        return _constant("welch", nx, ny, diff, nx + ny - 2, level)
    res = _quiet(_sp.ttest_ind, a, b, equal_var=False)
    return _from_scipy("welch", nx, ny, diff, res, level)


def paired_test(x, y, level=0.95):
    """Paired t test and CI of mean(x - y) (x[i] and y[i] share a seed)."""
    a, b = _sample(x), _sample(y)
    if a.size != b.size:
        raise ValueError("paired samples must have the same length")
    n = int(a.size)
    d = a - b
    if n < 2:
        return Comparison("paired", n, n, float(d.mean()) if n else NAN, NAN, NAN, NAN, NAN, NAN, NAN, level)
    diff = float(d.mean())
    if _no_spread(d):
        return _constant("paired", n, n, diff, n - 1, level)
    res = _quiet(_sp.ttest_rel, a, b)
    return _from_scipy("paired", n, n, diff, res, level)


@dataclass(frozen=True)
class Trend(_Tested):
    """Least-squares line y = intercept + slope * x, the slope's CI and two-sided p."""
    n: int
    slope: float
    intercept: float
    se: float
    low: float
    high: float
    p: float
    level: float = 0.95


def linregress(x, y, level=0.95):
    """Least-squares slope of y over x with its Student-t CI (df = n - 2)."""
    a, b = _sample(x), _sample(y)
    if a.size != b.size:
        raise ValueError("x and y must have the same length")
    n = int(a.size)
    if n < 2 or _no_spread(a):
        return Trend(n, NAN, NAN, NAN, NAN, NAN, NAN, level)
    if _no_spread(b):
        # A flat line: slope 0 exactly, nothing to test against it.
        return Trend(n, 0.0, float(b[0]), 0.0, 0.0, 0.0, 1.0, level) if n >= 3 else \
            Trend(n, 0.0, float(b[0]), NAN, NAN, NAN, NAN, level)
    res = _sp.linregress(a, b)
    slope, intercept = float(res.slope), float(res.intercept)
    if n < 3:
        return Trend(n, slope, intercept, NAN, NAN, NAN, NAN, level)
    se = float(res.stderr)
    hw = t_critical(n - 2, level) * se
    return Trend(n, slope, intercept, se, slope - hw, slope + hw, float(res.pvalue), level)


@dataclass(frozen=True)
class SignTest:
    """k of n tests in one direction, against the null that each way is as likely
    (one-sided exact binomial test; tests with no difference are left out)."""
    k: int
    n: int
    p: float


def sign_test(k, n):
    if n <= 0:
        return SignTest(k, n, NAN)
    return SignTest(k, n, float(_sp.binomtest(k, n, 0.5, alternative="greater").pvalue))
