#!/usr/bin/env python3
"""Sweep throughput: task seconds simulated per wall second, whole machine.

Runs the same short sweep (8 trials of 60 s by default: the reward strategy at the
paper's conditions, seeds base_seed + i) on the local backend in today's baseline
setting (separate node processes on rclpy's SingleThreadedExecutor, ``--jobs 1``), then
in each setting this code offers (``--executor events``, ``--compose``, ``--lean``, at ``--jobs 1``
and at ``--jobs`` = the cores it may use), and takes the best. Prints JSON lines
{"name", "value", "unit"} on stdout:

  sweep.sim_s_per_wall_s.baseline   single executor, --jobs 1
  sweep.sim_s_per_wall_s.<setting>  each other setting (e.g. events_jobs1, composed_events_lean_jobs2;
                                    *_perception_node_*: detection in the perception node, its cost)
  sweep.sim_s_per_wall_s            the best setting
  sweep.speedup                     best / baseline (the issue's goal: >= 2.5)
  sweep.best                        which setting that was
  sweep.digests_equal               1 if every seed gave the same trial digest in every setting

Each sweep's own wall time includes starting its graphs. Per-run lines go to stderr.
``--rounds R`` runs the settings R times, interleaved, and reports each setting's median
(these machines' speed varies from minute to minute). ``--settings a,b`` runs only
those besides the baseline.

    tools/run python bench/sweep_bench.py [--trials 8] [--length 60] [--jobs N] [--rounds R]
                                          [--settings S,...] [--domain-base D]
"""
import argparse
import json
import os
import statistics
import sys
import time

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)
from _sweeps import sweep_rows
from gaze_common.cli_types import condition, positive_int
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import available_cores, build_plan
from gaze_experiments.sweep.cli import domain_id
from gaze_experiments.sweep.graph_options import GraphOptions


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def one_sweep(plan, name, jobs, options, domain_base):
    t0 = time.monotonic()
    rows = sweep_rows(plan, f"sweep_bench-{name}", jobs=jobs, options=options,
                      domain_base=domain_base, progress_every=60.0)
    wall = time.monotonic() - t0
    if rows is None:
        raise SystemExit(1)
    sim = sum(r["sim_s"] for r in rows)
    print(f"[sweep_bench] {name}: {options.flags()} --jobs {jobs}, "
          f"{len(rows)} trials, {sim:.0f} sim s "
          f"in {wall:.1f} s wall ({sim / wall:.2f} sim s/wall s)", file=sys.stderr)
    return sim / wall, {r["seed"]: r for r in rows}


def report_digests(sweeps):
    """Whether every seed gave one digest in every sweep; if not, the rows that differ (stderr)."""
    equal = True
    for seed in sorted(sweeps[0][1]):
        by_digest = {}
        for i, (name, rows) in enumerate(sweeps):
            by_digest.setdefault(rows[seed]["digest"], []).append((i, name, rows[seed]))
        if len(by_digest) > 1:
            equal = False
            for digest, runs in by_digest.items():
                r = runs[0][2]
                print(f"[sweep_bench] seed {seed}: digest {digest[:16]} in "
                      f"{', '.join(f'{name} (sweep {i + 1})' for i, name, _ in runs)}: {r['placed_correct']} placed, "
                      f"{r['fixations']} fixations, {r['options_executed']} options, {r['decision_points']} "
                      f"decision points, {r['resends']} resends, attempt {r['attempt']}", file=sys.stderr)
    return equal


def settings_for(jobs):
    """(name, jobs, GraphOptions) of the baseline, then of every setting it is compared with."""
    events, composed = GraphOptions("events"), GraphOptions("events", compose=True)
    lean = GraphOptions("events", compose=True, lean=True)
    # the cost of the perception node (detection out of the simulator: perception_mode:=node)
    node = GraphOptions("events", compose=True, lean=True, perception_node=True)
    settings = [("baseline", 1, GraphOptions()), ("events_jobs1", 1, events),
                ("composed_events_jobs1", 1, composed), ("composed_events_lean_jobs1", 1, lean),
                ("composed_events_lean_perception_node_jobs1", 1, node)]
    if jobs > 1:
        n = jobs
        settings += [(f"single_jobs{n}", n, GraphOptions()), (f"events_jobs{n}", n, events),
                     (f"composed_events_jobs{n}", n, composed), (f"composed_events_lean_jobs{n}", n, lean),
                     (f"composed_events_lean_perception_node_jobs{n}", n, node)]
    return settings


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=positive_int, default=8)
    ap.add_argument("--length", type=condition("trial_length"), default=60.0, help="trial length (sim s)")
    ap.add_argument("--base-seed", type=condition("seed"), default=1000)
    ap.add_argument("--jobs", type=positive_int, default=available_cores(),
                    help="graphs at once in the parallel settings")
    ap.add_argument("--rounds", type=positive_int, default=1,
                    help="interleaved rounds; each setting's median is reported")
    ap.add_argument("--settings", help="comma-separated settings to run besides the baseline "
                                       "(default: all of them)")
    ap.add_argument("--domain-base", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    args = ap.parse_args(argv)
    if args.settings:
        settings = settings_for(args.jobs)
        unknown = sorted(set(args.settings.split(",")) - {s[0] for s in settings})
        if unknown:
            ap.error(f"--settings: unknown {unknown}; known: {', '.join(s[0] for s in settings[1:])}")
    return args


def main(argv=None):
    args = parse_args(argv)
    plan = build_plan([make_conditions(trial_length=args.length)], ["reward"], args.trials, args.base_seed)
    settings = settings_for(args.jobs)
    if args.settings:
        wanted = args.settings.split(",")
        settings = [s for s in settings if s[0] == "baseline" or s[0] in wanted]
    rates = {name: [] for name, *_ in settings}
    digests = []
    for _ in range(args.rounds):
        for name, jobs, options in settings:
            rate, d = one_sweep(plan, name, jobs, options, args.domain_base)
            rates[name].append(rate)
            digests.append((name, d))
    median = {name: statistics.median(r) for name, r in rates.items()}
    # the perception node is a way to run, not a speed-up: never "best"
    best = max((n for n in median if n != "baseline" and "perception_node" not in n), key=median.get)
    emit("sweep.sim_s_per_wall_s.baseline", round(median["baseline"], 3), "sim s / wall s")
    for name, *_ in settings[1:]:
        emit(f"sweep.sim_s_per_wall_s.{name}", round(median[name], 3), "sim s / wall s")
    emit("sweep.sim_s_per_wall_s", round(median[best], 3), "sim s / wall s")
    emit("sweep.speedup", round(median[best] / median["baseline"], 3), "x")
    emit("sweep.best", best, "setting")
    equal = report_digests(digests)
    emit("sweep.digests_equal", int(equal), "bool")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
