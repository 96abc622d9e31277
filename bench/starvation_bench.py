#!/usr/bin/env python3
"""Does an arm starve? The longest span in which an arm's side had an object to place and
the arm placed none (Score.longest_wait_<arm>, from the simulator's ground truth), over
trials of the real graph.

Runs a sweep (round-robin, threshold 0.5 cm, 5 seeds of 300 s by default: the condition
in which a held object parked between the eye and its container once starved an arm for
228 s) and prints JSON lines {"name", "value", "unit"} on stdout:

  starvation.<strategy>.<thr_cm>.longest_wait_s.max     the worst arm of the worst seed
  starvation.<strategy>.<thr_cm>.longest_wait_s.median  over every arm of every seed
  starvation.<strategy>.<thr_cm>.over_60s               arms (of 2 x seeds) that waited > 60 s

Per-seed figures go to stderr.

    tools/run python bench/starvation_bench.py [--strategy round_robin] [--threshold 0.005]
                                               [--seeds 5] [--length 300] [--jobs N]
"""
import argparse
import json
import os
import statistics
import sys

import _environment  # noqa: F401  (enters the project's environment when run outside it)
from _sweeps import sweep_rows
from gaze_common.cli_types import condition, positive_int
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import available_cores, build_plan
from gaze_experiments.sweep.cli import domain_id


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strategy", default="round_robin")
    ap.add_argument("--threshold", type=condition("threshold"), default=0.005, help="m")
    ap.add_argument("--seeds", type=positive_int, default=5)
    ap.add_argument("--base-seed", type=condition("seed"), default=1000)
    ap.add_argument("--length", type=condition("trial_length"), default=300.0, help="trial length (sim s)")
    ap.add_argument("--jobs", type=positive_int, default=available_cores())
    ap.add_argument("--domain-base", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "160") or 160))
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    plan = build_plan([make_conditions(threshold=args.threshold, trial_length=args.length)],
                      [args.strategy], args.seeds, args.base_seed)
    rows = sweep_rows(plan, "starvation_bench", jobs=args.jobs, domain_base=args.domain_base)
    if rows is None:
        return 1
    waits = []
    for r in sorted(rows, key=lambda r: r["seed"]):
        print(f"[starvation_bench] seed {r['seed']}: {r['placed_correct']} placed; longest wait right "
              f"{r['longest_wait_right']:.1f} s, left {r['longest_wait_left']:.1f} s", file=sys.stderr)
        waits += [r["longest_wait_right"], r["longest_wait_left"]]
    key = f"starvation.{args.strategy}.{args.threshold * 100:g}cm.longest_wait_s"
    emit(key + ".max", round(max(waits), 2), "s")
    emit(key + ".median", round(statistics.median(waits), 2), "s")
    emit(f"starvation.{args.strategy}.{args.threshold * 100:g}cm.over_60s", sum(w > 60.0 for w in waits), "arms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
