"""search_report: map against raster in a sweep's results, paired by seed. ROS-free.

    python -m gaze_experiments.search_report results.csv [--out report.md]

For every strategy and condition cell (sweep.results.CELL_COLUMNS but the search: FoV,
threshold, noise, length, initial objects, depth plane, decision cost) that has both
searches, a Markdown table row: trials, mean objects placed with the Student-t 95% CI
per search, the paired difference map - raster over the seeds both ran (CI and two-sided
p: gaze_experiments.stats.paired_test, the paired t test, or the exact sign-flip test when
the differences are all the same; the p column names which), its Holm-adjusted p (the
family: every row of the table), and the share of decisions that searched. Rows from
before the search column count as raster. Two rows of one cell, search and seed are
refused: one would silently replace the other.
"""
import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

from gaze_experiments.provenance import provenance_line
from gaze_experiments.stats import holm, mean_ci, paired_test
from gaze_experiments.sweep import read_results
from gaze_experiments.sweep.results import cell_columns, cell_key


def _columns():
    """The cell columns but the search (the table's, when called)."""
    return [c for c in cell_columns() if c != "search"]


def cell_of(row):
    """(strategy, the row's condition cell without its search)."""
    return (row["strategy"], *cell_key(row, leave_out=("search",)))


#: the cell columns the table has columns of its own for
_SHOWN = ("fov_h_deg", "fov_v_deg", "threshold", "noise_factor", "trial_length", "initial_objects", "depth_plane",
          "decision_time_mode", "decision_time_s")


def _others(c):
    """The cell's other conditions away from their default (a condition added to the table
    since the columns were chosen: perception, duration_cv, the diffusion law), or '-'."""
    from gaze_common import condition_table as table
    away = []
    for e in table.TABLE:
        if e.column in c and e.column not in _SHOWN and c[e.column] not in ("", None) \
                and c[e.column] != e.shown_value(e.default):
            v = c[e.column]
            away.append(f"{e.column} {v:g}" if isinstance(v, float) else f"{e.column} {v}")
    return ", ".join(away) or "-"


def _decisions(mode, seconds):
    return f"fixed {seconds:g} s" if mode == "fixed" else mode


def report(rows):
    """The Markdown report of ``rows`` (typed results rows)."""
    cells = defaultdict(lambda: {"raster": {}, "map": {}})
    for r in rows:
        by_seed = cells[cell_of(r)][r.get("search") or "raster"]
        if r["seed"] in by_seed:
            raise ValueError(f"two rows of {r['strategy']} seed {r['seed']} search {r.get('search') or 'raster'} "
                             f"in one cell ({dict(zip(_columns(), cell_of(r)[1:]))}): "
                             "one would replace the other")
        by_seed[r["seed"]] = r
    found = []
    for key in sorted(cells):
        by = cells[key]
        seeds = sorted(set(by["raster"]) & set(by["map"]))
        if not seeds:
            continue
        placed = {s: [by[s][i]["placed_correct"] for i in seeds] for s in ("raster", "map")}
        found.append((key, by, seeds, placed, paired_test(placed["map"], placed["raster"])))
    adjusted = holm([d.p for *_, d in found])
    lines = ["| strategy | FoV (deg) | thr (cm) | k | s | objects | plane | decisions | n | "
             "raster placed [95% CI] | map placed [95% CI] | map - raster, paired [95% CI] | p (test) | Holm p | "
             "searching raster / map | other conditions |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (key, by, seeds, placed, d), p_holm in zip(found, adjusted):
        strategy, *values = key
        c = dict(zip(_columns(), values))
        ci = {s: mean_ci(placed[s]) for s in placed}
        share = {s: sum(by[s][i]["decisions_searching"] for i in seeds)
                 / max(1, sum(by[s][i]["decisions"] for i in seeds)) for s in placed}
        p = f"{d.p:.3g} ({d.test})" if math.isfinite(d.p) else "-"
        lines.append(
            f"| {strategy} | {c['fov_h_deg']:g}x{c['fov_v_deg']:g} | {c['threshold'] * 100:g} | "
            f"{c['noise_factor']:g} | {c['trial_length']:g} | {c['initial_objects']} | {c['depth_plane']} | "
            f"{_decisions(c['decision_time_mode'], c['decision_time_s'])} | {len(seeds)} | "
            + " | ".join(f"{ci[s].mean:.2f} [{ci[s].low:.2f}, {ci[s].high:.2f}]" for s in ("raster", "map"))
            + f" | {d.diff:+.2f} [{d.low:+.2f}, {d.high:+.2f}] | {p} | "
            + (f"{p_holm:.3g}" if math.isfinite(p_holm) else "-")
            + f" | {share['raster']:.0%} / {share['map']:.0%} | {_others(c)} |")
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
        rows = read_results(results).rows
        text = provenance_line(rows, [Path(results).parent]) + "\n\n" + make_text(rows)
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
