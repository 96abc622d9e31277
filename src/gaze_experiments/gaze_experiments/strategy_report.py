"""strategy_report: every gaze strategy against a baseline in a sweep's results, paired by
seed, with the oracle bound beside them. ROS-free.

    python -m gaze_experiments.strategy_report results.csv [--baseline random] [--out report.md]

For every condition cell (threshold, noise, FoV, length, depth plane, search, decision
cost) a Markdown table: per strategy the trials, mean objects placed with its Student-t
95% CI, and the paired difference strategy - baseline over the seeds both ran (CI and
two-sided p of the paired t test, gaze_experiments.stats). The oracle (ground-truth
beliefs) is the task's upper bound, not a gaze strategy: its row is labelled so, and
its gap to each strategy is the share of the score that perception costs.
"""
import argparse
from collections import defaultdict

from gaze_common.vocabulary import GAZE_STRATEGIES, ORACLE
from gaze_experiments.search_report import print_report
from gaze_experiments.stats import mean_ci, paired_test

CELL = ("threshold", "noise_factor", "fov_h_deg", "fov_v_deg", "trial_length", "depth_plane",
        "search", "decision_time_mode")


def _cell_title(key):
    thr, k, h, v, length, plane, search, dt = key
    return (f"threshold {thr * 100:g} cm, k {k:g}, FoV {h:g}x{v:g} deg, {length:g} s, depth plane "
            f"{plane or 'mid_height'}, search {search or 'raster'}, decisions {dt or 'free'}")


def report(rows, baseline="random"):
    """The Markdown report of ``rows`` (typed results rows)."""
    cells = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        cells[tuple(r.get(c, "") for c in CELL)][r["strategy"]][r["seed"]] = r["placed_correct"]
    order = [s for s in GAZE_STRATEGIES] + [ORACLE]
    out = []
    for key in sorted(cells):
        by = cells[key]
        base = by.get(baseline, {})
        out += [f"### {_cell_title(key)}", "",
                f"| strategy | n | placed [95% CI] | - {baseline}, paired [95% CI] | p | oracle - strategy |",
                "|---|---|---|---|---|---|"]
        oracle = by.get(ORACLE, {})
        for s in [s for s in order if s in by]:
            seeds = sorted(by[s])
            ci = mean_ci([by[s][i] for i in seeds])
            label = f"{s} (upper bound, not a gaze strategy)" if s == ORACLE else s
            paired = sorted(set(seeds) & set(base))
            if s != baseline and len(paired) >= 2:
                d = paired_test([by[s][i] for i in paired], [base[i] for i in paired])
                vs = f"{d.diff:+.2f} [{d.low:+.2f}, {d.high:+.2f}] (n {len(paired)})"
                p = f"{d.p:.3g}"
            else:
                vs, p = "", ""
            both = sorted(set(seeds) & set(oracle))
            gap = (f"{sum(oracle[i] - by[s][i] for i in both) / len(both):.2f}"
                   if both and s != ORACLE else "")
            out.append(f"| {label} | {len(seeds)} | {ci.mean:.2f} [{ci.low:.2f}, {ci.high:.2f}] | {vs} | {p} | {gap} |")
        out.append("")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="strategy_report", description=__doc__.splitlines()[0])
    ap.add_argument("results", help="a sweep's results CSV")
    ap.add_argument("--baseline", default="random", choices=GAZE_STRATEGIES,
                    help="the strategy the others are paired against (default random)")
    ap.add_argument("--out", help="write the report here as well")
    a = ap.parse_args(argv)
    return print_report("strategy_report", a.results, lambda rows: report(rows, a.baseline), a.out)

if __name__ == "__main__":
    raise SystemExit(main())
