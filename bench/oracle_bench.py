#!/usr/bin/env python3
"""The task's upper bound: trials of the oracle (the arms act on ground-truth beliefs of
negligible spread; the gaze does not matter) on the real graph.

Runs a sweep of strategy ``oracle`` (5 seeds, 300 s, the paper's conditions otherwise)
at each threshold and prints JSON lines {"name", "value", "unit"} on stdout:

  oracle.placed_per_300s.<thr_cm>       mean objects correctly placed per 300 s of task time
  oracle.placed_per_300s.<thr_cm>.min   the worst seed, and .max the best
  oracle.hold_timeouts                  lockstep holds that timed out over all trials (should be 0)

Per-seed scores go to stderr.

    tools/run python bench/oracle_bench.py [--seeds 5] [--thresholds 0.005,0.01] [--length 300]
                                           [--jobs N] [--domain-base D] [--depth-plane table]
"""
import argparse
import json
import os
import sys

import _environment  # noqa: F401  (enters the project's environment when run outside it)
from _sweeps import sweep_rows
from gaze_common.cli_types import condition, list_of, positive_int
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import available_cores, build_plan
from gaze_experiments.sweep.cli import domain_id


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=positive_int, default=5, help="trials per threshold (seeds base_seed + i)")
    ap.add_argument("--base-seed", type=condition("seed"), default=1000)
    ap.add_argument("--thresholds", type=list_of(condition("threshold")), default="0.005,0.01",
                    help="comma-separated thresholds (m)")
    ap.add_argument("--length", type=condition("trial_length"), default=300.0, help="trial length (sim s)")
    ap.add_argument("--jobs", type=positive_int, default=available_cores())
    ap.add_argument("--domain-base", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    ap.add_argument("--depth-plane", default="table", help="the camera's depth plane (the oracle ignores the camera)")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    thresholds = args.thresholds
    conditions = [make_conditions(threshold=t, trial_length=args.length, depth_plane=args.depth_plane)
                  for t in thresholds]
    plan = build_plan(conditions, ["oracle"], args.seeds, args.base_seed)
    rows = sweep_rows(plan, "oracle_bench", jobs=args.jobs, domain_base=args.domain_base)
    if rows is None:
        return 1
    scale = 300.0 / args.length
    for t in thresholds:
        mine = sorted((r for r in rows if abs(r["threshold"] - t) < 1e-9), key=lambda r: r["seed"])
        placed = [r["placed_correct"] * scale for r in mine]
        print(f"[oracle_bench] threshold {t * 100:g} cm: " + ", ".join(
            f"seed {r['seed']}: {r['placed_correct']}" for r in mine), file=sys.stderr)
        key = f"oracle.placed_per_300s.{t * 100:g}cm"
        emit(key, round(sum(placed) / len(placed), 3), "objects")
        emit(key + ".min", min(placed), "objects")
        emit(key + ".max", max(placed), "objects")
    emit("oracle.hold_timeouts", sum(r["hold_timeouts"] for r in rows), "holds")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
