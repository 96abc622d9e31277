"""The statistics of fig3's report: one test of a finding (:class:`Outcome`), the verdict rule
over a finding's tests (:func:`verdict`), the paired comparisons and per-seed trends, and the
cells they are printed in."""
import math
from dataclasses import dataclass, replace

from gaze_experiments import stats
from gaze_experiments.fig3.panels import label

# -- tests and verdicts ---------------------------------------------------------------------

@dataclass(frozen=True)
class Outcome:
    """One test of a finding: its estimate against the paper's expected sign, its p, the
    test that gave it, and its Holm-adjusted p within the finding's family (NaN: not set)."""
    estimate: float
    low: float
    high: float
    p: float
    significant: bool
    expect: int                 # +1: the paper expects > 0, -1: < 0
    n: str                      # as printed
    test: str = ""
    p_holm: float = float("nan")

    @property
    def direction(self):
        """+1 the paper's direction, -1 the other, 0 no difference (or untestable)."""
        if not math.isfinite(self.estimate) or self.estimate == 0:
            return 0
        return 1 if (self.estimate > 0) == (self.expect > 0) else -1

    @property
    def testable(self):
        return math.isfinite(self.estimate)

    @property
    def significant_holm(self):
        return math.isfinite(self.p_holm) and self.p_holm < 0.05

    @property
    def result(self):
        if not self.testable:
            return "untestable"
        d = self.direction
        if d == 0:
            return "no difference"
        if d > 0:
            return "as the paper" if self.significant else "same direction, not significant"
        return "OPPOSITE, significant" if self.significant else "opposite direction, not significant"


def outcome_of_comparison(c, expect=+1):
    n = f"n={c.n_x}" if c.kind == "paired" else f"n={c.n_x}, {c.n_y}"
    if c.n_x == 0 or c.n_y == 0:
        return Outcome(float("nan"), float("nan"), float("nan"), float("nan"), False, expect, n, c.test)
    return Outcome(c.diff, c.low, c.high, c.p, c.significant, expect, n, c.test)


def outcome_of_trend(t, expect):
    return Outcome(t.slope, t.low, t.high, t.p, t.significant, expect, f"n={t.n} seeds", t.test)


def with_holm(outcomes):
    """The outcomes of one family with their Holm-adjusted p (stats.holm over their p)."""
    outcomes = list(outcomes)
    return [replace(o, p_holm=h) for o, h in zip(outcomes, stats.holm([o.p for o in outcomes]))]


VERDICT_RULE = (
    "Verdict rule, applied to each finding separately against each baseline (finding 2: for each "
    "strategy), over its tests, a condition shared by panels counted once. Each test is significant "
    "when its p < 0.05 (for a t test: when its 95% CI excludes 0) and has a direction: the paper's, the "
    "other, or no difference. With n tests, k+ in the paper's direction (s+ of them significant) and k- "
    "the other way (s- significant), and a sign test of k+ against k- (one-sided exact binomial, "
    "p < 0.05; tests with no difference left out):\n"
    "- HOLDS: no test significantly against the paper (s- = 0), at least half of the tests "
    "significantly in its direction (2 s+ >= n), and more tests its way than the other (k+ > k-).\n"
    "- DOES NOT HOLD: more tests significantly against the paper than for it while most point the "
    "other way (s- > s+ and k- >= k+), or the sign test shows the other direction.\n"
    "- PARTLY: neither of those, more tests significantly for the paper than against it (s+ > s-) or "
    "none significant either way (s+ = s- = 0), and either the sign test shows the paper's direction "
    "or at least half of the tests are significantly in it.\n"
    "- TIE: anything else, among it every even split of the significant tests (s+ = s- > 0, e.g. one "
    "each way): the tests show no consistent difference either way (the finding is not shown, nor its "
    "opposite).\n"
    "The verdict counts each test at its own p < 0.05; the verdict line also says how many of s+ and "
    "s- stay significant after Holm's adjustment within the finding's family (the tests the verdict "
    "counts). The tests of one finding share seeds and are not independent; the sign test treats them "
    "as if they were, so read it as a summary, not as a p value of the finding.")


@dataclass(frozen=True)
class Verdict:
    word: str                   # HOLDS | PARTLY | TIE | DOES NOT HOLD | UNTESTED
    n: int
    k_for: int
    s_for: int
    k_against: int
    s_against: int
    zero: int
    sign_p: float
    holm_for: int = -1          # of s_for, those significant after Holm (-1: no Holm p given)
    holm_against: int = -1

    def text(self):
        if self.word == "UNTESTED":
            return "UNTESTED (no data)"
        tail = f", {self.zero} with no difference" if self.zero else ""
        holm = (f"; significant after Holm: {self.holm_for} for, {self.holm_against} against"
                if self.holm_for >= 0 else "")
        sp = f"; sign test p={self.sign_p:.2g}" if math.isfinite(self.sign_p) else ""
        return (f"{self.k_for} of {self.n} in the paper's direction, {self.s_for} significant; "
                f"{self.k_against} the other way, {self.s_against} significant{tail}{holm}{sp} -> {self.word}")


def verdict(outcomes):
    """The verdict rule (VERDICT_RULE) over a finding's outcomes against one baseline. The
    word counts each test at its own p; the Holm counts are reported beside it when every
    outcome carries a Holm p (``with_holm``)."""
    r = [o for o in outcomes if o.testable]
    n = len(r)
    if n == 0:
        return Verdict("UNTESTED", 0, 0, 0, 0, 0, 0, float("nan"))
    kp = sum(o.direction > 0 for o in r)
    km = sum(o.direction < 0 for o in r)
    sp = sum(o.direction > 0 and o.significant for o in r)
    sm = sum(o.direction < 0 and o.significant for o in r)
    zero = n - kp - km
    p_for = stats.sign_test(kp, kp + km).p
    p_against = stats.sign_test(km, kp + km).p
    if sm == 0 and 2 * sp >= n and kp > km:
        word = "HOLDS"
    elif (sm > sp and km >= kp) or (math.isfinite(p_against) and p_against < 0.05):
        word = "DOES NOT HOLD"
    elif (sp > sm or sp == sm == 0) and ((math.isfinite(p_for) and p_for < 0.05) or (sp > 0 and 2 * sp >= n)):
        # an even split of the significant tests (s+ = s- > 0) is no lean either way: TIE
        word = "PARTLY"
    else:
        word = "TIE"
    hf = ha = -1
    if all(math.isfinite(o.p_holm) or not math.isfinite(o.p) for o in r) and any(math.isfinite(o.p_holm) for o in r):
        hf = sum(o.direction > 0 and o.significant_holm for o in r)
        ha = sum(o.direction < 0 and o.significant_holm for o in r)
    return Verdict(word, n, kp, sp, km, sm, zero, p_for, hf, ha)


def _f(x, nd=2):
    if isinstance(x, float) and not math.isfinite(x):
        return "n/a"
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


def _diff_cell(c, note=""):
    """A comparison as printed: difference [95% CI], * = significant (p < 0.05), and its n."""
    n = f"n={c.n_x}" if c.kind == "paired" else f"n={c.n_x}, {c.n_y}"
    if c.n_x == 0 or (c.kind == "welch" and c.n_y == 0):
        return "-"
    if not math.isfinite(c.low):
        return f"{c.diff:+.2f} ({n}{note})"
    star = " *" if c.significant else ""
    return f"{c.diff:+.2f} [{c.low:+.2f}, {c.high:+.2f}]{star} ({n}{note})"


def _trend_cell(t):
    """A trend as printed: slope [95% CI] (n seeds); its p goes in a column of its own."""
    if not math.isfinite(t.slope):
        return f"n/a (n={t.n} seeds)"
    lo, hi = (f"{t.low:+.3g}", f"{t.high:+.3g}") if math.isfinite(t.low) else ("?", "?")
    return f"{t.slope:+.3g} [{lo}, {hi}] (n={t.n} seeds)"


def _p_cell(x):
    """A p as printed, with the test that gave it (a Comparison, Trend or Outcome)."""
    return f"{x.p:.3g} ({x.test})" if math.isfinite(x.p) else "-"


def _holm_cell(p):
    return f"{p:.3g}" if math.isfinite(p) else "-"


def _tested_cells(x, p_holm, note=""):
    """The three cells of a test in a table: estimate, p (test), Holm p."""
    est = _trend_cell(x) if isinstance(x, stats.Trend) else _diff_cell(x, note)
    return f"{est} | {_p_cell(x)} | {_holm_cell(p_holm)}"


def paired(cells, ca, sa, cb, sb):
    """Paired comparison of cell (ca, sa) with (cb, sb) on the seeds both have (stats.paired_test:
    paired t, or the exact sign-flip test when the differences are all the same)."""
    ra, rb = cells.scores(ca, sa), cells.scores(cb, sb)
    seeds = sorted(set(ra) & set(rb))
    return stats.paired_test([ra[s] for s in seeds], [rb[s] for s in seeds])


def gap_trend(p, cells, defaults, a, b, variant=None):
    """The trend of the paired gap a - b over the panel's condition, per seed (stats.seed_trend:
    each seed's least-squares slope of its gaps, on the seeds with a gap at every condition,
    then a one-sample t test of the slopes)."""
    variant = p.variants[0] if variant is None else variant
    pts = {}
    for v in p.values:
        c = p.cond(v, variant, defaults)
        ra, rb = cells.scores(c, a), cells.scores(c, b)
        for sd in sorted(set(ra) & set(rb)):
            pts.setdefault(sd, []).append((p.x_of(v), ra[sd] - rb[sd]))
    return stats.seed_trend(pts)


def level_trend(p, cells, defaults, s):
    """The trend of strategy s's score over the panel's condition, per seed (stats.seed_trend,
    as gap_trend)."""
    pts = {}
    for v in p.values:
        for r in cells.get(p.cond(v, p.variants[0], defaults), s):
            pts.setdefault(r["seed"], []).append((p.x_of(v), r["placed_correct"]))
    return stats.seed_trend(pts)


def _verdict_lines(by_group, what="against"):
    """'**Verdict against random: ... -> HOLDS.**' per group (a baseline, or a strategy)."""
    return [f"**Verdict {what} {label(g)}: {verdict(o).text()}.**" for g, o in by_group.items()] + [""]


def _holm_of(comparisons):
    """{key: Holm-adjusted p} of one family, a mapping key -> Comparison (or Trend)."""
    return dict(zip(comparisons, stats.holm([c.p for c in comparisons.values()])))
