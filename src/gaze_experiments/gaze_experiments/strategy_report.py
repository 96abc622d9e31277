"""strategy_report: every gaze strategy against a baseline in a sweep's results, paired by
seed, with the oracle bound beside them. ROS-free.

    python -m gaze_experiments.strategy_report results.csv [--baseline random] [--out report.md]

For every condition cell (sweep.results.CELL_COLUMNS: threshold, noise, FoV, length,
initial objects, depth plane, search, decision cost) a Markdown table: per strategy the
trials, mean objects placed with its Student-t 95% CI, the paired difference
strategy - baseline over the seeds both ran, and the oracle's gap to it, oracle -
strategy, paired over the seeds both ran (each with its CI and two-sided p:
gaze_experiments.stats.paired_test, the paired t test, or the exact sign-flip test when
the differences are all the same; the p column names which). Beside each p column its
Holm-adjusted p; the family is the column of one table: the strategies of one cell
against the baseline, and the oracle's gaps in one cell. The oracle (ground-truth
beliefs) is the task's upper bound, not a gaze strategy: its row is labelled so, and
its gap to each strategy is the share of the score that perception costs.
"""
import argparse
import math
from collections import defaultdict

from gaze_common import strategy_registry
from gaze_common.vocabulary import ORACLE
from gaze_experiments.search_report import print_report
from gaze_experiments.stats import holm, mean_ci, paired_test
from gaze_experiments.sweep.results import cell_columns, cell_key

#: the cell columns the title says in words; any other (a condition added to the table) follows
#: them as "name value"
_TITLED = ("threshold", "noise_factor", "fov_h_deg", "fov_v_deg", "trial_length", "initial_objects",
           "depth_plane", "search", "decision_time_mode", "decision_time_s")


def _cell_title(key):
    c = dict(zip(cell_columns(), key))
    dt = c["decision_time_mode"]
    return (f"threshold {c['threshold'] * 100:g} cm, k {c['noise_factor']:g}, FoV {c['fov_h_deg']:g}x"
            f"{c['fov_v_deg']:g} deg, {c['trial_length']:g} s, {c['initial_objects']} objects at the start, "
            f"depth plane {c['depth_plane']}, search {c['search']}, decisions "
            + (f"fixed {c['decision_time_s']:g} s" if dt == "fixed" else dt)
            + "".join(f", {k.replace('_', ' ')} {v}" for k, v in c.items() if k not in _TITLED))


def report(rows, baseline="random"):
    """The Markdown report of ``rows`` (typed results rows)."""
    cells = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        by_seed = cells[cell_key(r)][r["strategy"]]
        if r["seed"] in by_seed:
            raise ValueError(f"two rows of {r['strategy']} seed {r['seed']} in one cell "
                             f"({_cell_title(cell_key(r))}): one would replace the other")
        by_seed[r["seed"]] = r["placed_correct"]
    # the registered strategies (built-ins first), any other the rows name, then the bound
    order = list(strategy_registry.names())
    order += sorted({s for by in cells.values() for s in by} - set(order) - {ORACLE}) + [ORACLE]
    out = []
    for key in sorted(cells):
        by = cells[key]
        base = by.get(baseline, {})
        oracle = by.get(ORACLE, {})
        shown = [s for s in order if s in by]
        vs_base, vs_oracle = {}, {}
        for s in shown:
            paired = sorted(set(by[s]) & set(base))
            if s != baseline and len(paired) >= 2:
                vs_base[s] = paired_test([by[s][i] for i in paired], [base[i] for i in paired])
            both = sorted(set(by[s]) & set(oracle))
            if s != ORACLE and both:
                vs_oracle[s] = paired_test([oracle[i] for i in both], [by[s][i] for i in both])
        holm_base = dict(zip(vs_base, holm([d.p for d in vs_base.values()])))
        holm_oracle = dict(zip(vs_oracle, holm([d.p for d in vs_oracle.values()])))
        out += [f"### {_cell_title(key)}", "",
                f"| strategy | n | placed [95% CI] | - {baseline}, paired [95% CI] | p (test) | Holm p | "
                "oracle - strategy, paired [95% CI] | p (test) | Holm p |",
                "|---|---|---|---|---|---|---|---|---|"]
        for s in shown:
            seeds = sorted(by[s])
            ci = mean_ci([by[s][i] for i in seeds])
            label = f"{s} (upper bound, not a gaze strategy)" if s == ORACLE else s
            out.append(f"| {label} | {len(seeds)} | {ci.mean:.2f} [{ci.low:.2f}, {ci.high:.2f}] | "
                       f"{_tested(vs_base.get(s), holm_base.get(s))} | "
                       f"{_tested(vs_oracle.get(s), holm_oracle.get(s))} |")
        out.append("")
    return "\n".join(out)


def _tested(d, p_holm):
    """A paired comparison's three cells: difference [95% CI] (n), p (test), Holm p; empty if none."""
    if d is None:
        return " |  | "
    if d.n_x < 2:
        return f"{d.diff:+.2f} (n {d.n_x}) |  | "
    return (f"{d.diff:+.2f} [{d.low:+.2f}, {d.high:+.2f}] (n {d.n_x}) | {d.p:.3g} ({d.test}) | "
            + (f"{p_holm:.3g}" if math.isfinite(p_holm) else ""))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="strategy_report", description=__doc__.splitlines()[0])
    ap.add_argument("results", help="a sweep's results CSV")
    ap.add_argument("--baseline", default="random", choices=strategy_registry.names(),
                    help="the strategy the others are paired against (default random)")
    ap.add_argument("--out", help="write the report here as well")
    a = ap.parse_args(argv)
    return print_report("strategy_report", a.results, lambda rows: report(rows, a.baseline), a.out)

if __name__ == "__main__":
    raise SystemExit(main())
