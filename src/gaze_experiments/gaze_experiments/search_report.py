"""search_report: map against raster in a sweep's results, paired by seed. ROS-free.

    python -m gaze_experiments.search_report results.csv [--out report.md]

For every (strategy, FoV, threshold, noise, length) cell that has both searches, a
Markdown table: trials, mean objects placed with the Student-t 95% CI per search, the
paired difference map - raster over the seeds both ran (CI and two-sided p of the
paired t test, gaze_experiments.stats), and the share of decisions that searched.
Rows from before the search column count as raster.
"""
import argparse
import sys
from collections import defaultdict

from gaze_experiments.stats import mean_ci, paired_test
from gaze_experiments.sweep import read_results


def cell_of(row):
    return (row["strategy"], row["fov_h_deg"], row["fov_v_deg"], row["threshold"],
            row["noise_factor"], row["trial_length"])


def report(rows):
    """The Markdown report of ``rows`` (typed results rows)."""
    cells = defaultdict(lambda: {"raster": {}, "map": {}})
    for r in rows:
        cells[cell_of(r)][r.get("search") or "raster"][r["seed"]] = r
    lines = ["| strategy | FoV (deg) | thr (cm) | k | s | n | raster placed [95% CI] | "
             "map placed [95% CI] | map - raster, paired [95% CI] | p | searching raster / map |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(cells):
        by = cells[key]
        seeds = sorted(set(by["raster"]) & set(by["map"]))
        if not seeds:
            continue
        strategy, h, v, thr, k, length = key
        placed = {s: [by[s][i]["placed_correct"] for i in seeds] for s in ("raster", "map")}
        ci = {s: mean_ci(placed[s]) for s in placed}
        d = paired_test(placed["map"], placed["raster"])
        share = {s: sum(by[s][i]["decisions_searching"] for i in seeds)
                 / max(1, sum(by[s][i]["decisions"] for i in seeds)) for s in placed}
        lines.append(
            f"| {strategy} | {h:g}x{v:g} | {thr * 100:g} | {k:g} | {length:g} | {len(seeds)} | "
            + " | ".join(f"{ci[s].mean:.2f} [{ci[s].low:.2f}, {ci[s].high:.2f}]" for s in ("raster", "map"))
            + f" | {d.diff:+.2f} [{d.low:+.2f}, {d.high:+.2f}] | {d.p:.3g} | "
            f"{share['raster']:.0%} / {share['map']:.0%} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="search_report", description=__doc__.splitlines()[0])
    ap.add_argument("results", help="a sweep's results CSV")
    ap.add_argument("--out", help="write the report here as well")
    a = ap.parse_args(argv)
    return print_report("search_report", a.results, report, a.out)


def print_report(prog, results, make_text, out=None):
    """Print ``make_text(rows)`` of the results file ``results`` (and write it to ``out``);
    the exit code: 2 with the reason on stderr if the file cannot be read."""
    try:
        text = make_text(read_results(results).rows)
    except (OSError, ValueError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    if out:
        with open(out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
