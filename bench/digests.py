#!/usr/bin/env python3
"""The safety net of a change that must not change any trial: 16 fixed trials, their digests.

Every registered gaze strategy and the oracle bound at 0.5 and 1 cm on the table plane
(base seed 3100), and reward and reward_timed on the mid-height plane with the map search
(base seed 3200), 30 s each, on two composed lean graphs on events (the same digests as
any other graph setting). Writes the rows' digests as JSON to ``--out`` and, given
``--against`` (such a file from the code before the change), compares them. Prints JSON
lines {"name", "value", "unit"} on stdout:

  digests.trials        trials run
  digests.same          trials whose digest equals the --against file's (with --against)
  digests.different     trials whose digest differs or is missing there

and each differing trial on stderr. Exit 1 if any differs.

    tools/run python bench/digests.py --out before.json     (on the code before the change)
    tools/run python bench/digests.py --out after.json --against before.json
    tools/run python bench/digests.py --out after.json --against before.json \
        --params-file results/table-render-mesh.yaml     (against code before 02b0c92)
"""
import argparse
import json
import os
import sys
import time

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)
from _sweeps import sweep_rows
from gaze_common import strategy_registry
from gaze_common.vocabulary import ORACLE
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import build_plan
from gaze_experiments.sweep.cli import domain_id
from gaze_experiments.sweep.graph_options import GraphOptions

BUILT_IN = ("reward", "random", "round_robin", "reward_timed", "unc", "ru")


def plan():
    # the built-in strategies only: a plugin on the path must not change the net
    missing = set(BUILT_IN) - set(strategy_registry.names())
    if missing:
        raise SystemExit(f"digests: strategies not registered: {sorted(missing)}")
    table = [make_conditions(trial_length=30.0, threshold=t) for t in (0.005, 0.01)]
    mid = [make_conditions(trial_length=30.0, depth_plane="mid_height", search="map")]
    return (build_plan(table, list(BUILT_IN) + [ORACLE], 1, 3100)
            + build_plan(mid, ["reward", "reward_timed"], 1, 3200))


def key(row):
    return " ".join(str(row[c]) for c in ("strategy", "threshold", "depth_plane", "search", "seed"))


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="JSON file of {trial: digest} to write")
    ap.add_argument("--against", help="JSON file of an earlier run to compare with")
    ap.add_argument("--params-file", action="append", default=[], metavar="FILE",
                    help="ROS parameters for the graph's nodes (results/table-render-mesh.yaml: the "
                         "camera of code before 02b0c92, to compare with it)")
    ap.add_argument("--domain-base", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    before = None
    if args.against:
        with open(args.against) as f:
            before = json.load(f)
    trials = plan()
    t0 = time.monotonic()
    options = GraphOptions("events", compose=True, lean=True, params_files=tuple(args.params_file))
    rows = sweep_rows(trials, "digests", jobs=2, options=options,
                      domain_base=args.domain_base, progress_every=60.0)
    if rows is None:
        return 1
    got = {key(r): r["digest"] for r in rows}
    with open(args.out, "w") as f:
        json.dump(got, f, indent=1, sort_keys=True)
    print(f"[digests] {len(rows)} trials in {time.monotonic() - t0:.0f} s wall -> {args.out}", file=sys.stderr)
    print(json.dumps({"name": "digests.trials", "value": len(rows), "unit": "trials"}))
    if before is None:
        return 0
    differ = sorted(k for k in set(got) | set(before) if got.get(k) != before.get(k))
    for k in differ:
        print(f"[digests] {k}: {before.get(k)} before, {got.get(k)} now", file=sys.stderr)
    print(json.dumps({"name": "digests.same", "value": len(set(got) | set(before)) - len(differ), "unit": "trials"}))
    print(json.dumps({"name": "digests.different", "value": len(differ), "unit": "trials"}))
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
