"""Small-sample statistics for the experiments, in plain numpy (scipy is not installed). ROS-free.

- Student t distribution: CDF through the regularized incomplete beta function
  (its continued fraction, evaluated by the modified Lentz method), quantiles by
  bisection on that CDF. Any real df > 0 (Welch's df is not an integer).
- ``mean_ci``: mean with a t-based confidence interval (the paper's 95% CIs).
- ``welch_test``: two-sample comparison without assuming equal variances.
- ``paired_test``: the same seeds under two strategies (the sweep's design).
- ``linregress``: least-squares slope with its t-based CI, for trends over a
  condition (finding 2-4 of the paper).

A sample of one has no spread: its CI and p values are NaN, never a guess.
"""
import math
from dataclasses import asdict, dataclass

import numpy as np

_EPS = 1e-15
_TINY = 1e-300


def _betacf(a, b, x, max_iter=500):
    """Continued fraction of I_x(a, b) (valid and fast for x < (a + 1) / (a + b + 2))."""
    c = 1.0
    d = 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, max_iter + 1):
        m2 = 2 * m
        # even step: d_{2m} = m (b - m) x / ((a + 2m - 1)(a + 2m))
        num = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2))
        d = 1.0 + num * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + num / c
        c = c if abs(c) > _TINY else _TINY
        h *= d * c
        # odd step: d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1))
        num = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0))
        d = 1.0 + num * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + num / c
        c = c if abs(c) > _TINY else _TINY
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < _EPS:
            return h
    raise ArithmeticError(f"incomplete beta continued fraction did not converge (a={a}, b={b}, x={x})")


def betainc(a, b, x):
    """Regularized incomplete beta function I_x(a, b) for a, b > 0 and 0 <= x <= 1."""
    if not (a > 0 and b > 0):
        raise ValueError("a and b must be > 0")
    if not 0.0 <= x <= 1.0:
        raise ValueError("x must be in [0, 1]")
    if x == 0.0 or x == 1.0:
        return float(x)
    log_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                 + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t, df):
    """P(T <= t) for Student's t with ``df`` degrees of freedom (df > 0, real)."""
    if not df > 0:
        raise ValueError("df must be > 0")
    if math.isinf(t):
        return 1.0 if t > 0 else 0.0
    tail = 0.5 * betainc(df / 2.0, 0.5, df / (df + t * t))   # P(T > |t|)
    return 1.0 - tail if t >= 0 else tail


def t_sf2(t, df):
    """Two-sided p value P(|T| >= |t|)."""
    return betainc(df / 2.0, 0.5, df / (df + t * t)) if math.isfinite(t) else 0.0


def t_ppf(p, df):
    """Quantile of Student's t: the t with P(T <= t) = p (bisection to 1e-12 relative)."""
    if not 0.0 < p < 1.0:
        raise ValueError("p must be in (0, 1)")
    if not df > 0:
        raise ValueError("df must be > 0")
    if p == 0.5:
        return 0.0
    if p < 0.5:
        return -t_ppf(1.0 - p, df)
    lo, hi = 0.0, 1.0
    while t_cdf(hi, df) < p:
        lo, hi = hi, hi * 2.0
        if hi > 1e12:
            raise ArithmeticError("t quantile out of range")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


def t_critical(df, level=0.95):
    """Two-sided critical value: t_{(1 + level) / 2, df}."""
    return t_ppf(0.5 + level / 2.0, df)


def _sample(x):
    a = np.asarray(list(x) if not isinstance(x, np.ndarray) else x, dtype=float).ravel()
    if a.size and not np.all(np.isfinite(a)):
        raise ValueError("sample has non-finite values")
    return a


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
    """Mean of ``x`` with its two-sided Student-t confidence interval."""
    a = _sample(x)
    n = int(a.size)
    if n == 0:
        nan = float("nan")
        return Summary(0, nan, nan, nan, nan, nan, nan, level)
    m = float(a.mean())
    if n == 1:
        nan = float("nan")
        return Summary(1, m, nan, nan, nan, nan, nan, level)
    sd = float(a.std(ddof=1))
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


def _comparison(kind, nx, ny, diff, se, df, level):
    nan = float("nan")
    if not (df > 0 and math.isfinite(df)):
        return Comparison(kind, nx, ny, diff, se, nan, nan, nan, nan, nan, level)
    if se == 0.0:
        # No spread at all: identical samples give p = 1, a constant offset p = 0.
        p = 1.0 if diff == 0.0 else 0.0
        t = 0.0 if diff == 0.0 else math.copysign(math.inf, diff)
        return Comparison(kind, nx, ny, diff, 0.0, t, df, p, diff, diff, level)
    t = diff / se
    hw = t_critical(df, level) * se
    return Comparison(kind, nx, ny, diff, se, t, df, t_sf2(t, df), diff - hw, diff + hw, level)


def welch_test(x, y, level=0.95):
    """Welch's two-sample t test and CI of mean(x) - mean(y) (Welch-Satterthwaite df)."""
    a, b = _sample(x), _sample(y)
    nx, ny = int(a.size), int(b.size)
    nan = float("nan")
    if nx < 2 or ny < 2:
        diff = float(a.mean() - b.mean()) if nx and ny else nan
        return Comparison("welch", nx, ny, diff, nan, nan, nan, nan, nan, nan, level)
    vx, vy = float(a.var(ddof=1)) / nx, float(b.var(ddof=1)) / ny
    se = math.sqrt(vx + vy)
    diff = float(a.mean() - b.mean())
    if se == 0.0:
        df = float(nx + ny - 2)
    else:
        df = (vx + vy) ** 2 / (vx ** 2 / (nx - 1) + vy ** 2 / (ny - 1))
    return _comparison("welch", nx, ny, diff, se, df, level)


def paired_test(x, y, level=0.95):
    """Paired t test and CI of mean(x - y) (x[i] and y[i] share a seed)."""
    a, b = _sample(x), _sample(y)
    if a.size != b.size:
        raise ValueError("paired samples must have the same length")
    n = int(a.size)
    d = a - b
    nan = float("nan")
    if n < 2:
        return Comparison("paired", n, n, float(d.mean()) if n else nan, nan, nan, nan, nan, nan, nan, level)
    se = float(d.std(ddof=1)) / math.sqrt(n)
    return _comparison("paired", n, n, float(d.mean()), se, float(n - 1), level)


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
    a, b = _sample(x), _sample(y)
    if a.size != b.size:
        raise ValueError("x and y must have the same length")
    n = int(a.size)
    nan = float("nan")
    sxx = float(((a - a.mean()) ** 2).sum()) if n else 0.0
    if n < 2 or sxx == 0.0:
        return Trend(n, nan, nan, nan, nan, nan, nan, level)
    slope = float(((a - a.mean()) * (b - b.mean())).sum() / sxx)
    intercept = float(b.mean() - slope * a.mean())
    if n < 3:
        return Trend(n, slope, intercept, nan, nan, nan, nan, level)
    resid = b - (intercept + slope * a)
    s2 = float((resid ** 2).sum()) / (n - 2)
    se = math.sqrt(s2 / sxx)
    if se == 0.0:
        p = 1.0 if slope == 0.0 else 0.0
        return Trend(n, slope, intercept, 0.0, slope, slope, p, level)
    hw = t_critical(n - 2, level) * se
    return Trend(n, slope, intercept, se, slope - hw, slope + hw, t_sf2(slope / se, n - 2), level)
