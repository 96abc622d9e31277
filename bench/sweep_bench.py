#!/usr/bin/env python3
"""Sweep throughput: task seconds simulated per wall second, whole machine.

Runs the same short sweep twice on the local backend (8 trials of 60 s by default: the
reward strategy at the paper's conditions, seeds base_seed + i): first in today's
baseline setting (separate node processes, ``--jobs 1``), then at the best setting this
code offers for the machine (``--jobs`` = the cores it may use). Prints JSON lines
{"name", "value", "unit"} on stdout:

  sweep.sim_s_per_wall_s.baseline   --jobs 1
  sweep.sim_s_per_wall_s            --jobs N (N in sweep.jobs)
  sweep.speedup                     the ratio of the two (the issue's goal: >= 2.5)
  sweep.jobs                        N
  sweep.digests_equal               1 if every seed gave the same trial digest in both runs

Each sweep's own wall time includes starting its graphs. Per-run lines go to stderr.

    tools/run python bench/sweep_bench.py [--trials 8] [--length 60] [--jobs N] [--domain-base D]
"""
import argparse
import json
import os
import sys
import time

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)
from _sweeps import sweep_rows
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import available_cores, build_plan


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def one_sweep(plan, name, jobs, domain_base):
    t0 = time.monotonic()
    rows = sweep_rows(plan, f"sweep_bench-{name}", jobs=jobs, domain_base=domain_base, progress_every=60.0)
    wall = time.monotonic() - t0
    if rows is None:
        raise SystemExit(1)
    sim = sum(r["sim_s"] for r in rows)
    print(f"[sweep_bench] {name}: --jobs {jobs}, {len(rows)} trials, {sim:.0f} sim s in {wall:.1f} s wall",
          file=sys.stderr)
    return sim / wall, {r["seed"]: r["digest"] for r in rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--length", type=float, default=60.0, help="trial length (sim s)")
    ap.add_argument("--base-seed", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=available_cores(), help="graphs at once in the best setting")
    ap.add_argument("--domain-base", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    args = ap.parse_args(argv)
    plan = build_plan([make_conditions(trial_length=args.length)], ["reward"], args.trials, args.base_seed)
    base, base_digests = one_sweep(plan, "baseline", 1, args.domain_base)
    best, digests = one_sweep(plan, "best", args.jobs, args.domain_base)
    emit("sweep.sim_s_per_wall_s.baseline", round(base, 3), "sim s / wall s")
    emit("sweep.sim_s_per_wall_s", round(best, 3), "sim s / wall s")
    emit("sweep.speedup", round(best / base, 3), "x")
    emit("sweep.jobs", args.jobs, "graphs")
    emit("sweep.digests_equal", int(digests == base_digests), "bool")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
