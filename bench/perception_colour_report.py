#!/usr/bin/env python3
"""Whole trials with the colour segmenter against the labels segmenter, paired by seed.

Reads two sweep results files of the same seeds and conditions (one with the perception
node's ``segmenter:=colour``, one with ``labels``), pairs their rows by seed and prints,
per figure, each set's mean with its 95 % CI and the paired difference colour - labels
with its CI and p (gaze_experiments.stats: the paired t test, the exact sign-flip test
when the differences have no spread). Writes the same as a markdown table to ``--out``
(default: none). Prints JSON lines {"name", "value", "unit"} on stdout:

  perception_colour.pairs                          seeds both files hold
  perception_colour.<figure>.colour / .labels      each set's mean
  perception_colour.<figure>.diff / .diff_low / .diff_high / .p   colour - labels, paired

The figures: placed_correct, placed_wrong, dropped, fixations, options_executed.

    tools/run python bench/perception_colour_report.py --colour results/perception-colour/colour.csv \\
        --labels results/perception-colour/labels.csv --out results/perception-colour/report.md
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import csv
import json
import sys

from gaze_experiments.stats import mean_ci, paired_test

FIGURES = ("placed_correct", "placed_wrong", "dropped", "fixations", "options_executed")


def rows_by_seed(path):
    with open(path, newline="") as f:
        return {int(r["seed"]): r for r in csv.DictReader(f)}


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--colour", required=True, help="results CSV of the colour segmenter's trials")
    ap.add_argument("--labels", required=True, help="results CSV of the labels segmenter's trials")
    ap.add_argument("--out", help="markdown table to write")
    args = ap.parse_args(argv)
    colour, labels = rows_by_seed(args.colour), rows_by_seed(args.labels)
    seeds = sorted(set(colour) & set(labels))
    emit("perception_colour.pairs", len(seeds), "seeds")
    if len(seeds) < 2:
        print("perception_colour_report: fewer than two paired seeds", file=sys.stderr)
        return 1
    lines = [f"Paired by seed ({len(seeds)} seeds: {', '.join(map(str, seeds))}); mean [95 % CI]; "
             "colour - labels: the paired difference, its CI and p.", "",
             "| figure | colour | labels | colour - labels | p |", "|---|---|---|---|---|"]
    for fig in FIGURES:
        c = [float(colour[s][fig]) for s in seeds]
        b = [float(labels[s][fig]) for s in seeds]
        mc, mb, d = mean_ci(c), mean_ci(b), paired_test(c, b)
        for name, value in (("colour", mc.mean), ("labels", mb.mean), ("diff", d.diff), ("diff_low", d.low),
                            ("diff_high", d.high), ("p", d.p)):
            emit(f"perception_colour.{fig}.{name}", round(value, 4), "p" if name == "p" else "per trial")
        lines.append(f"| {fig} | {mc.mean:.2f} [{mc.low:.2f}, {mc.high:.2f}] | {mb.mean:.2f} [{mb.low:.2f}, "
                     f"{mb.high:.2f}] | {d.diff:+.2f} [{d.low:+.2f}, {d.high:+.2f}] | {d.p:.3f} ({d.test}) |")
    lines += ["", "Per seed (placed correctly, colour / labels): "
              + ", ".join(f"{s}: {colour[s]['placed_correct']} / {labels[s]['placed_correct']}" for s in seeds)]
    text = "\n".join(lines) + "\n"
    print(text, file=sys.stderr)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
