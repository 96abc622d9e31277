"""Small-sample statistics for the experiments: a thin layer over scipy.stats. ROS-free.

scipy computes; this module only shapes its answers into the records the reports print,
each naming the test that gave its p (``test``):

- ``mean_ci``: mean with its Student-t confidence interval (the paper's 95% CIs),
  ``scipy.stats.t``.
- ``paired_test``: the same seeds under two strategies (the sweep's design),
  ``scipy.stats.ttest_rel`` ("paired t"); differences that are all the same get the
  exact sign-flip permutation test instead ("exact sign-flip", ``sign_flip_p``).
- ``welch_test``: two samples without assuming equal variances,
  ``scipy.stats.ttest_ind(equal_var=False)`` ("Welch t"); two constant samples get the
  exact two-sample permutation test ("exact permutation").
- ``seed_trend``: a trend over a condition when every seed ran every condition
  (findings 2-4 of the paper): a least-squares slope per seed, then a one-sample t test
  of the seeds' slopes, ``scipy.stats.ttest_1samp`` ("t on per-seed slopes"; constant
  slopes: "exact sign-flip"). The seed is the unit: a seed's trials share their scene.
- ``linregress``: least-squares slope of pooled points with its t-based CI,
  ``scipy.stats.linregress`` ("least-squares t"); for independent points only.
- ``holm``: Holm's step-down adjustment of a family of p values.
- ``sign_test``: how many of a finding's tests point one way, ``scipy.stats.binomtest``.

A sample of one has no spread: its CI and p values are NaN, never a guess. Samples
with no spread at all (every difference the same) are answered here, not by scipy,
which returns NaN or warns for them: equal means give p = 1, a constant offset the
exact permutation test's p (at n pairs 2 * 0.5**n, never 0).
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


def _no_spread(a, rel=0.0):
    """No spread: every value the same, or (rel > 0) within rel of their size, for values that
    are computed (slopes), where rounding alone would leave a spread for a t test to divide by."""
    return a.size == 0 or float(np.ptp(a)) <= rel * max(1.0, float(np.max(np.abs(a))))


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
    test: str = ""          # the test that gave p: paired t | Welch t | exact sign-flip | exact permutation


PAIRED_T, WELCH_T, SIGN_FLIP, PERMUTATION = "paired t", "Welch t", "exact sign-flip", "exact permutation"
SEED_SLOPES, LEAST_SQUARES = "t on per-seed slopes", "least-squares t"


def sign_flip_p(d):
    """Two-sided p of the exact sign-flip permutation test of mean(d) = 0 (the paired
    permutation test: under the null each difference is as likely with either sign). All
    2**n sign patterns are enumerated (scipy.stats.permutation_test), so n <= 20; a
    constant d needs no enumeration: only the identity and the full flip reach |mean(d)|,
    p = 2 * 0.5**n (1 at n = 1), the smallest p n pairs can give."""
    a = _sample(d)
    n = int(a.size)
    if n == 0:
        return NAN
    if _no_spread(a):
        return 1.0 if a[0] == 0.0 else min(1.0, 2.0 * 0.5 ** n)
    if n > 20:
        raise ValueError(f"sign_flip_p enumerates 2**n sign patterns; n = {n} is too many")
    res = _sp.permutation_test((a,), np.mean, permutation_type="samples", n_resamples=np.inf,
                               alternative="two-sided")
    return float(res.pvalue)


def _permutation_p_constant(nx, ny, diff):
    """Two-sided p of the exact two-sample permutation test when each sample is constant:
    of the C(nx + ny, nx) relabellings only the observed one (and, with nx = ny, its swap)
    separates the samples as far."""
    if diff == 0.0:
        return 1.0
    return min(1.0, (2.0 if nx == ny else 1.0) / math.comb(nx + ny, nx))


def _constant(kind, nx, ny, diff, df, level):
    """No spread (the paired differences, or both samples, constant): identical means give
    p = 1, a constant offset the exact permutation test's p; the CI is the point itself."""
    t = 0.0 if diff == 0.0 else math.copysign(math.inf, diff)
    if kind == "paired":
        p, test = sign_flip_p([diff] * nx), SIGN_FLIP
    else:
        p, test = _permutation_p_constant(nx, ny, diff), PERMUTATION
    return Comparison(kind, nx, ny, diff, 0.0, t, float(df), p, diff, diff, level, test)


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
                      float(ci.low), float(ci.high), level, PAIRED_T if kind == "paired" else WELCH_T)


def welch_test(x, y, level=0.95):
    """Welch's two-sample t test and CI of mean(x) - mean(y) (Welch-Satterthwaite df)."""
    a, b = _sample(x), _sample(y)
    nx, ny = int(a.size), int(b.size)
    if nx < 2 or ny < 2:
        diff = float(a.mean() - b.mean()) if nx and ny else NAN
        return Comparison("welch", nx, ny, diff, NAN, NAN, NAN, NAN, NAN, NAN, level, WELCH_T)
    diff = float(a.mean() - b.mean())
    if _no_spread(a) and _no_spread(b):
        return _constant("welch", nx, ny, diff, nx + ny - 2, level)
    res = _quiet(_sp.ttest_ind, a, b, equal_var=False)
    return _from_scipy("welch", nx, ny, diff, res, level)


def paired_test(x, y, level=0.95):
    """Paired t test and CI of mean(x - y) (x[i] and y[i] share a seed); differences with
    no spread get the exact sign-flip test (``sign_flip_p``), whose p is never 0."""
    a, b = _sample(x), _sample(y)
    if a.size != b.size:
        raise ValueError("paired samples must have the same length")
    n = int(a.size)
    d = a - b
    if n < 2:
        return Comparison("paired", n, n, float(d.mean()) if n else NAN, NAN, NAN, NAN, NAN, NAN, NAN, level,
                          PAIRED_T)
    diff = float(d.mean())
    if _no_spread(d):
        return _constant("paired", n, n, diff, n - 1, level)
    res = _quiet(_sp.ttest_rel, a, b)
    return _from_scipy("paired", n, n, diff, res, level)


@dataclass(frozen=True)
class Trend(_Tested):
    """A slope y = intercept + slope * x with its CI and two-sided p; ``n`` is the sample
    the test's df comes from (points for ``linregress``, seeds for ``seed_trend``),
    ``points`` the (x, y) pairs fitted, ``test`` the test that gave p."""
    n: int
    slope: float
    intercept: float
    se: float
    low: float
    high: float
    p: float
    level: float = 0.95
    test: str = ""
    points: int = 0


def linregress(x, y, level=0.95):
    """Least-squares slope of y over x with its Student-t CI (df = n - 2). It treats the
    points as independent: for points that share seeds use ``seed_trend``."""
    a, b = _sample(x), _sample(y)
    if a.size != b.size:
        raise ValueError("x and y must have the same length")
    n = int(a.size)
    if n < 2 or _no_spread(a):
        return Trend(n, NAN, NAN, NAN, NAN, NAN, NAN, level, LEAST_SQUARES, n)
    if _no_spread(b):
        # A flat line: slope 0 exactly, nothing to test against it.
        return Trend(n, 0.0, float(b[0]), 0.0, 0.0, 0.0, 1.0, level, LEAST_SQUARES, n) if n >= 3 else \
            Trend(n, 0.0, float(b[0]), NAN, NAN, NAN, NAN, level, LEAST_SQUARES, n)
    res = _sp.linregress(a, b)
    slope, intercept = float(res.slope), float(res.intercept)
    if n < 3:
        return Trend(n, slope, intercept, NAN, NAN, NAN, NAN, level, LEAST_SQUARES, n)
    se = float(res.stderr)
    hw = t_critical(n - 2, level) * se
    return Trend(n, slope, intercept, se, slope - hw, slope + hw, float(res.pvalue), level, LEAST_SQUARES, n)


def seed_trend(points, level=0.95):
    """The trend of y over x when the seeds repeat across the x values: ``points`` maps a
    seed to its (x, y) pairs. Each seed's least-squares slope over its own points, then a
    one-sample t test of those slopes against 0 (df = seeds - 1; ``scipy.stats.ttest_1samp``),
    so that what a seed's trials share (its scene) cancels out of its slope. Only seeds with
    a point at every x any seed has are used: every slope is then the same contrast, and
    their mean is the pooled least-squares slope of those seeds' points. Slopes that are all
    the same get the exact sign-flip test. ``n`` is the seeds used."""
    xs = set()
    for pts in points.values():
        xs.update(float(x) for x, _ in pts)
    full = {s: pts for s, pts in points.items() if {float(x) for x, _ in pts} == xs}
    k, used = len(full), sum(len(pts) for pts in full.values())
    if k == 0 or len(xs) < 2:
        return Trend(k, NAN, NAN, NAN, NAN, NAN, NAN, level, SEED_SLOPES, used)
    slopes, intercepts = [], []
    for s in sorted(full):
        x = np.array([float(x) for x, _ in full[s]])
        y = _sample([y for _, y in full[s]])
        xm = x - x.mean()
        b = float(np.dot(xm, y - y.mean()) / np.dot(xm, xm))
        slopes.append(b)
        intercepts.append(float(y.mean() - b * x.mean()))
    sl = np.array(slopes)
    slope, intercept = float(sl.mean()), float(np.mean(intercepts))
    if k < 2:
        return Trend(k, slope, intercept, NAN, NAN, NAN, NAN, level, SEED_SLOPES, used)
    if _no_spread(sl, rel=1e-9):
        return Trend(k, slope, intercept, 0.0, slope, slope, sign_flip_p([slope] * k), level, SIGN_FLIP, used)
    res = _quiet(_sp.ttest_1samp, sl, 0.0)
    ci = res.confidence_interval(confidence_level=level)
    return Trend(k, slope, intercept, float(sl.std(ddof=1) / math.sqrt(k)), float(ci.low), float(ci.high),
                 float(res.pvalue), level, SEED_SLOPES, used)


def holm(ps):
    """Holm's step-down adjustment of one family of p values (the family-wise error rate
    at most the level for any dependence between the tests): the i-th smallest of m p
    values times (m - i + 1), made non-decreasing in that order and capped at 1. NaN
    values (untestable) are no member of the family and stay NaN. Returns a list in the
    order of ``ps``."""
    ps = [float(p) for p in ps]
    idx = sorted((i for i, p in enumerate(ps) if math.isfinite(p)), key=lambda i: ps[i])
    m = len(idx)
    out = [NAN] * len(ps)
    running = 0.0
    for rank, i in enumerate(idx):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        out[i] = running
    return out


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
