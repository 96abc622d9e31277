#!/usr/bin/env python3
"""Speed of the whole graph: one trial of the five node processes (lockstep, rtf 0).

Starts one sweep worker (gaze_sim, visual_memory, gaze_arbiter, two arm executives,
each its own process, plus the worker's trial client) on a ROS domain of its own,
runs one trial at the paper's default conditions (threshold 1 cm, k 1, FoV 60x40,
300 s) and prints JSON lines {"name", "value", "unit"} on stdout:

  graph.real_time_factor        sim s per wall s over the trial (goal >= 10)
  graph.trial_wall_s            wall s from the reset request to the final score
  graph.score                   objects correctly placed
  graph.cpu_share.<node>        CPU time of that process over the trial / trial wall
                                (user + system, psutil; 1.0 = one core busy)
  graph.cpu_share.total         the sum over the graph and the trial client
  graph.decision_time_mean_s    the reward strategy's mean decision time
  graph.hold_timeouts           lockstep holds that timed out (should be 0)

Everything else goes to stderr.

    tools/run python bench/graph_bench.py [--length 300] [--seed 0] [--strategy reward]
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import shutil
import sys
import tempfile
import time

import psutil

from gaze_common import strategy_registry
from gaze_common.cli_types import condition
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import Worker
from gaze_experiments.sweep.cli import domain_id


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def wait_event(worker, kinds, timeout):
    deadline = time.monotonic() + timeout
    import select
    while time.monotonic() < deadline:
        select.select([worker], [], [], 0.5)
        for ev in worker.read_events():
            if ev.get("ev") in kinds:
                return ev
            if ev.get("ev") != "progress":
                print(f"[graph_bench] {ev}", file=sys.stderr)
        if worker.eof or not worker.alive():
            raise RuntimeError(f"the worker exited; see {worker.logdir}/agent.log")
    raise TimeoutError(f"no {kinds} event in {timeout} s")


def cpu_s(proc):
    t = proc.cpu_times()
    return t.user + t.system


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--length", type=condition("trial_length"), default=300.0, help="trial length (sim s)")
    ap.add_argument("--seed", type=condition("seed"), default=0)
    ap.add_argument("--strategy", default="reward", choices=strategy_registry.values())
    ap.add_argument("--domain", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "0") or 0))
    ap.add_argument("--logs", help="keep the node logs here (default: a temporary folder)")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    logdir = args.logs or tempfile.mkdtemp(prefix="graph-bench-")
    conditions = make_conditions(seed=args.seed, strategy=args.strategy, trial_length=args.length)
    worker = Worker(0, args.domain, logdir, rtf=0.0, lockstep=True)
    try:
        ready = wait_event(worker, {"ready", "busy"}, 120.0)
        if ready["ev"] == "busy":
            raise RuntimeError(f"ROS domain {args.domain} is in use by {ready.get('nodes')}; pass --domain")
        procs = {name: psutil.Process(pid) for name, pid in ready["pids"].items()}
        procs["trial_client"] = psutil.Process(worker.pid)
        print(f"[graph_bench] graph up on domain {args.domain}: {ready['pids']}", file=sys.stderr)
        before = {n: cpu_s(p) for n, p in procs.items()}
        t0 = time.monotonic()
        worker.send({"op": "trial", "key": "bench", "conditions": conditions.as_dict()})
        result = wait_event(worker, {"result", "error"}, 60.0 + 10.0 * args.length)
        wall = time.monotonic() - t0
        after = {n: cpu_s(p) for n, p in procs.items()}
        if result["ev"] == "error":
            raise RuntimeError(f"the trial failed: {result.get('reason')}")
        row = result["row"]
    finally:
        worker.stop()
        if not args.logs:
            shutil.rmtree(logdir, ignore_errors=True)
    emit("graph.real_time_factor", round(row["sim_s"] / wall, 3), "sim s / wall s")
    emit("graph.trial_wall_s", round(wall, 3), "s")
    emit("graph.score", row["placed_correct"], "objects")
    total = 0.0
    for name in procs:
        share = (after[name] - before[name]) / wall
        total += share
        emit(f"graph.cpu_share.{name}", round(share, 4), "cores")
    emit("graph.cpu_share.total", round(total, 4), "cores")
    emit("graph.decision_time_mean_s", row.get("decision_time_mean", 0.0), "s")
    emit("graph.hold_timeouts", row["hold_timeouts"], "holds")
    print(f"[graph_bench] {row['sim_s']:g} sim s in {wall:.1f} s wall; {row['fixations']} fixations, "
          f"{row['options_executed']} options", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
