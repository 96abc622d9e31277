#!/usr/bin/env python3
"""The wall time between trials of one graph: many short trials in a row on one worker.

Runs ``--trials`` consecutive trials (200 by default, 30 s each, the sweep's fastest
setting: one composed graph on EventsExecutor, --lean, --jobs 1; the reward strategy and
the oracle bound alternating, seeds base_seed + i) and reads each row's ``reset_s`` (the
reset's round trip) and ``gap_s`` (from the previous trial's final score to this trial's
start, which holds the client's 0.2 s drain of the last decisions in flight). A graph that
stalls between two trials, or a reset lost or left waiting, shows as a large gap. Prints
JSON lines {"name", "value", "unit"} on stdout:

  between_trials.trials            rows measured
  between_trials.gap_s.max         the largest gap (issue 30's goal: under 2 s)
  between_trials.gap_s.median
  between_trials.reset_s.max       the slowest reset round trip
  between_trials.resets_over_2s    resets that took over 2 s (goal: 0)
  between_trials.retried           trials that needed a second attempt (a graph restarted)

    tools/run python bench/between_trials.py [--trials 200] [--length 30] [--domain-base D]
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
from gaze_experiments.sweep import build_plan
from gaze_experiments.sweep.cli import domain_id
from gaze_experiments.sweep.graph_options import GraphOptions


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=positive_int, default=200, help="trials in a row (two strategies alternate)")
    ap.add_argument("--length", type=condition("trial_length"), default=30.0, help="trial length (sim s)")
    ap.add_argument("--base-seed", type=condition("seed"), default=1000)
    ap.add_argument("--domain-base", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    per_strategy = (args.trials + 1) // 2
    plan = build_plan([make_conditions(trial_length=args.length)], ["reward", "oracle"], per_strategy,
                      args.base_seed)[:args.trials]
    t0 = time.monotonic()
    rows = sweep_rows(plan, "between_trials", jobs=1, options=GraphOptions("events", compose=True, lean=True),
                      domain_base=args.domain_base, progress_every=60.0)
    if rows is None:
        return 1
    gaps = [r["gap_s"] for r in rows if r["gap_s"] != ""]
    resets = [r["reset_s"] for r in rows]
    worst = max(rows, key=lambda r: -1.0 if r["gap_s"] == "" else r["gap_s"])
    print(f"[between_trials] {len(rows)} trials in {time.monotonic() - t0:.0f} s wall; the largest gap "
          f"{worst['gap_s']} s before {worst['strategy']} seed {worst['seed']} (trial {worst['trial_id']} "
          f"of its graph)", file=sys.stderr)
    emit("between_trials.trials", len(rows), "trials")
    emit("between_trials.gap_s.max", round(max(gaps), 3) if gaps else None, "s")
    emit("between_trials.gap_s.median", round(statistics.median(gaps), 3) if gaps else None, "s")
    emit("between_trials.reset_s.max", round(max(resets), 3), "s")
    emit("between_trials.resets_over_2s", sum(1 for r in resets if r > 2.0), "resets")
    emit("between_trials.retried", sum(1 for r in rows if r["attempt"] > 1), "trials")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
