#!/usr/bin/env python3
"""perception:=internal against perception:=node: the same trials, and what the node costs.

Runs the same trials (the reward strategy at 1 cm, 60 s, seeds base_seed + i, at noise
factors 1 and 2: the extra noise's stream is the perception core's) on composed lean
graphs on events, once with detection inside gaze_sim (perception_mode internal) and
once by the perception node beside it (labels segmenter), and compares the digests.
Prints JSON lines {"name", "value", "unit"} on stdout:

  perception_node.trials           trials per mode
  perception_node.digests_same     trials whose digest is the same in both modes
  perception_node.wall_s.internal  mean wall s per trial, detection in gaze_sim
  perception_node.wall_s.node      mean wall s per trial, detection in the perception node

and each differing trial on stderr. Exit 1 if any differs.

    tools/run python bench/perception_node_bench.py [--seeds 5] [--length 60] [--domain-base D]
"""
import argparse
import json
import os
import statistics
import sys

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)
from _sweeps import sweep_rows
from gaze_common.cli_types import condition, positive_int
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import build_plan
from gaze_experiments.sweep.cli import domain_id
from gaze_experiments.sweep.graph_options import GraphOptions


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def key(row):
    return f"seed {row['seed']} k {row['noise_factor']}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=positive_int, default=5)
    ap.add_argument("--length", type=condition("trial_length"), default=60.0)
    ap.add_argument("--base-seed", type=condition("seed"), default=3300)
    ap.add_argument("--domain-base", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    args = ap.parse_args(argv)
    conds = [make_conditions(trial_length=args.length, threshold=0.01, noise_factor=k) for k in (1.0, 2.0)]
    plan = build_plan(conds, ["reward"], args.seeds, args.base_seed)
    got = {}
    for mode, node in (("internal", False), ("node", True)):
        rows = sweep_rows(plan, f"perception_node-{mode}", jobs=2, progress_every=60.0,
                          options=GraphOptions("events", compose=True, lean=True, perception_node=node),
                          domain_base=args.domain_base)
        if rows is None:
            return 1
        got[mode] = {key(r): r for r in rows}
    same = [k for k in got["internal"] if got["node"].get(k, {}).get("digest") == got["internal"][k]["digest"]]
    for k in sorted(set(got["internal"]) - set(same)):
        a, b = got["internal"][k], got["node"].get(k, {})
        print(f"[perception_node] {k}: internal {a['digest'][:16]} ({a['placed_correct']} placed), "
              f"node {b.get('digest', '-')[:16]} ({b.get('placed_correct')} placed)", file=sys.stderr)
    emit("perception_node.trials", len(plan), "trials")
    emit("perception_node.digests_same", len(same), "trials")
    for mode in got:
        emit(f"perception_node.wall_s.{mode}", round(statistics.mean(r["wall_s"] for r in got[mode].values()), 2),
             "wall s per trial")
    return 0 if len(same) == len(plan) else 1


if __name__ == "__main__":
    raise SystemExit(main())
