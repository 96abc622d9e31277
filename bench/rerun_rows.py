#!/usr/bin/env python3
"""Re-run rows of a results file on this machine: does each give the same trial again?

A row's digest hashes the trial's fixations, option requests and outcomes; on one machine
the same code, seed and conditions give the same digest (tests/integration/
test_determinism.py). This re-runs the chosen rows here, on the installed code, in one
sweep, and compares. Prints JSON lines {"name", "value", "unit"} on stdout:

  rerun.rows               rows re-run
  rerun.digests_equal      of them, how many gave the same digest
  rerun.placed_equal       how many placed the same number of objects
  rerun.placed_diff        mean objects placed, here - recorded (paired by row)
  rerun.placed_diff_low / _high / _p   its 95% CI and two-sided p (paired t)

and one line per row on stderr. ``--select first-trials`` takes each graph's first trial
(trial_id 1) and the trial after it on the same worker (a control); ``--where`` filters
on a column (``finished_at<2026-12-23``, ``strategy=reward``); ``--limit`` keeps the
first N. ``--env VAR=VALUE`` runs the graphs with VAR set (for example
``OPENBLAS_CORETYPE=Prescott``: other BLAS kernels). ``--params-file F`` gives the graph's
nodes ROS parameters (``results/table-render-mesh.yaml``: the camera of the rows recorded
before ``table_render`` plane became the default). ``--out F`` keeps the new rows.
``--compare F`` runs nothing: it compares the rows of F (run before, anywhere) with the
selected rows of the same key.

    tools/run python bench/rerun_rows.py results/fig3/results.csv [--select all|first-trials]
        [--where COLUMN<VALUE|COLUMN=VALUE ...] [--limit N] [--jobs N] [--env VAR=VALUE ...]
        [--params-file F ...] [--out F] [--domain-base D]
    tools/run python bench/rerun_rows.py results/fig3/results.csv --compare F [--where ...]
"""
import argparse
import json
import os
import re
import sys
from dataclasses import fields

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)
from _sweeps import sweep_rows
from gaze_common.cli_types import positive_int
from gaze_experiments import stats
from gaze_experiments.conditions import Conditions, make_conditions
from gaze_experiments.sweep import TrialSpec, read_results, run_sweep, trial_key
from gaze_experiments.sweep.cli import domain_id
from gaze_experiments.sweep.graph_options import GraphOptions


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def parse_where(text):
    m = re.fullmatch(r"(\w+)(<=|>=|<|>|=)(.*)", text)
    if not m:
        raise argparse.ArgumentTypeError(f"--where {text!r}: expected COLUMN<VALUE, COLUMN=VALUE, ...")
    return m.groups()


def matches(row, where):
    for col, op, value in where:
        if col not in row:
            raise SystemExit(f"rerun_rows: no column {col!r} in the results file")
        have = row[col]
        if isinstance(have, (int, float)) and not isinstance(have, bool):
            value = float(value)
        else:
            have = str(have)
        ok = {"<": have < value, "<=": have <= value, ">": have > value, ">=": have >= value,
              "=": have == value}[op]
        if not ok:
            return False
    return True


def first_trials(rows):
    """Each graph's first trial and the next trial of the same worker (its control)."""
    picked = []
    for r in rows:
        if r["trial_id"] != 1:
            continue
        picked.append(r)
        later = sorted((q for q in rows if q["trial_id"] == 2 and q["worker"] == r["worker"]
                        and q["node"] == r["node"] and q["finished_at"] > r["finished_at"]),
                       key=lambda q: q["finished_at"])
        picked += later[:1]
    return picked


def spec_of(row):
    """The trial of ``row`` as a sweep plan entry; its key must be the row's."""
    names = {f.name for f in fields(Conditions)}
    c = make_conditions({k: v for k, v in row.items() if k in names})
    if trial_key(c) != row["key"]:
        raise SystemExit(f"rerun_rows: row {row['key']!r} rebuilds as {trial_key(c)!r}")
    return TrialSpec(row["key"], row["trial_index"], row["base_seed"], c)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results")
    ap.add_argument("--select", choices=("all", "first-trials"), default="all")
    ap.add_argument("--where", type=parse_where, action="append", default=[])
    ap.add_argument("--limit", type=positive_int, default=None)
    ap.add_argument("--jobs", type=positive_int, default=None)
    ap.add_argument("--env", action="append", default=[], metavar="VAR=VALUE")
    ap.add_argument("--params-file", action="append", default=[], metavar="FILE",
                    help="ROS parameters for the graph's nodes, as the sweep's --params-file: "
                         "results/table-render-mesh.yaml for rows recorded before table_render plane")
    ap.add_argument("--out", default=None, help="keep the new rows in this results file")
    ap.add_argument("--domain-base", type=domain_id, default=None)
    ap.add_argument("--compare", default=None, metavar="F", help="run nothing: compare F's rows by key")
    args = ap.parse_args(argv)
    for item in args.env:
        var, sep, _ = item.partition("=")
        if not sep or not var:
            ap.error(f"--env {item!r}: expected VAR=VALUE")
    return args


def main(argv=None):
    args = parse_args(argv)
    for item in args.env:
        var, _, value = item.partition("=")
        os.environ[var] = value          # the sweep's workers and graphs inherit it
    rows = [r for r in read_results(args.results).rows if matches(r, args.where)]
    if args.select == "first-trials":
        rows = first_trials(rows)
    compared = read_results(args.compare).rows if args.compare else None
    if compared is not None:
        theirs = {r["key"] for r in compared}
        rows = [r for r in rows if r["key"] in theirs]
    rows = rows[:args.limit]
    if not rows:
        raise SystemExit("rerun_rows: no row selected")
    plan = [spec_of(r) for r in rows]
    if len({s.key for s in plan}) != len(plan):
        raise SystemExit("rerun_rows: a key is selected twice")
    # the same trials, less CPU
    options = GraphOptions(executor="events", compose=True, lean=True, params_files=tuple(args.params_file))
    sweep = dict(jobs=args.jobs, options=options, domain_base=args.domain_base, progress_every=60.0)
    if compared is not None:
        new = compared
    elif args.out:
        if run_sweep(plan, args.out, label="rerun_rows", **sweep) != 0:
            raise SystemExit(1)
        new = read_results(args.out).rows
    else:
        new = sweep_rows(plan, "rerun_rows", **sweep)
        if new is None:
            raise SystemExit(1)
    by_key = {r["key"]: r for r in new}
    pairs = [(r, by_key[r["key"]]) for r in rows]
    for old, now in pairs:
        print(f"[rerun_rows] {old['key']} (trial {old['trial_id']} of worker {old['worker']}, "
              f"{old['finished_at']}): recorded {old['placed_correct']} {old['digest'][:12]}, "
              f"here {now['placed_correct']} {now['digest'][:12]} "
              f"{'same trial' if now['digest'] == old['digest'] else 'another trial'}", file=sys.stderr)
    emit("rerun.rows", len(pairs), "rows")
    emit("rerun.digests_equal", sum(o["digest"] == n["digest"] for o, n in pairs), "rows")
    emit("rerun.placed_equal", sum(o["placed_correct"] == n["placed_correct"] for o, n in pairs), "rows")
    cmp = stats.paired_test([n["placed_correct"] for _, n in pairs], [o["placed_correct"] for o, _ in pairs])
    emit("rerun.placed_diff", round(cmp.diff, 3), "objects")
    emit("rerun.placed_diff_low", round(cmp.low, 3), "objects")
    emit("rerun.placed_diff_high", round(cmp.high, 3), "objects")
    emit("rerun.placed_diff_p", round(cmp.p, 4), "")
    return 0


if __name__ == "__main__":
    sys.exit(main())
