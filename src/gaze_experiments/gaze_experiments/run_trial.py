"""run_trial: run one trial on a running graph and print its score.

    run_trial [--config conditions.yaml] [--seed N] [--threshold M] [--noise K]
              [--fov HxV] [--length S] [--initial-objects N] [--strategy NAME]
              [--search raster|map] [--depth-plane table|mid_height] [--json]

The graph (gaze_sim, visual_memory, gaze_arbiter, two arm executives) must be
running; tools/trial starts it, runs this and stops it again.
"""
import argparse
import json
import sys
import time

import yaml

from gaze_common import strategy_registry
from gaze_common.cli_types import positive_float
from gaze_common.ros_env import ensure_localhost
from gaze_common.vocabulary import DECISION_TIME_MODES, DEPTH_PLANES, SEARCHES
from gaze_experiments.conditions import make_conditions


def parse_args(argv):
    # The conditions' ranges are make_conditions' to check (main: exit 2 with the reason).
    ap = argparse.ArgumentParser(prog="run_trial", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML file of conditions (keys as below, fov as 60x40)")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--threshold", type=float, help="reach/grasp sensitivity (m), e.g. 0.01")
    ap.add_argument("--noise", type=float, help="observation noise factor k")
    ap.add_argument("--fov", help="field of view HxV in degrees, e.g. 60x40")
    ap.add_argument("--length", type=float, help="trial length (sim s)")
    ap.add_argument("--initial-objects", type=int)
    ap.add_argument("--strategy", choices=strategy_registry.values(),
                    help="a registered gaze strategy (gaze_common.strategy_registry), or oracle: the "
                         "task's upper bound (ground-truth beliefs)")
    ap.add_argument("--decision-time-mode", choices=DECISION_TIME_MODES,
                    help="how a gaze decision costs task time (default free)")
    ap.add_argument("--decision-time", type=float, help="s charged per decision in mode fixed (0.65)")
    ap.add_argument("--search", choices=SEARCHES, help="table search: raster (the paper's) or map")
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES,
                    help="the plane the camera casts its estimates onto (default table)")
    ap.add_argument("--graph-timeout", type=positive_float, default=60.0, help="wall s to wait for the graph")
    ap.add_argument("--json", action="store_true", help="print the result row as one JSON line")
    ap.add_argument("--check", action="store_true", help="only validate the conditions and exit")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        base = {}
        if args.config:
            with open(args.config) as f:
                base = yaml.safe_load(f) or {}
            if not isinstance(base, dict):
                raise ValueError(f"{args.config}: expected a mapping of conditions")
        conditions = make_conditions(base, seed=args.seed, threshold=args.threshold,
                                     noise_factor=args.noise, fov=args.fov,
                                     trial_length=args.length,
                                     initial_objects=args.initial_objects, strategy=args.strategy,
                                     decision_time_mode=args.decision_time_mode,
                                     decision_time_s=args.decision_time, search=args.search,
                                     depth_plane=args.depth_plane)
    except (OSError, ValueError, yaml.YAMLError) as err:
        print(f"run_trial: {err}", file=sys.stderr)
        return 2
    if args.check:
        return 0
    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gaze_experiments.trial_client import TrialClient, TrialError, score_row

    rclpy.init()
    client = TrialClient()
    executor = SingleThreadedExecutor()
    executor.add_node(client)
    try:
        client.wait_for_graph(timeout=args.graph_timeout)
        h, v = conditions.fov_deg
        print(f"trial: strategy {conditions.strategy}, search {conditions.search}, "
              f"seed {conditions.seed}, threshold "
              f"{conditions.threshold * 100:g} cm, noise {conditions.noise_factor:g}, FoV {h:g}x{v:g} deg, "
              f"{conditions.trial_length:g} s, depth plane {conditions.depth_plane}", file=sys.stderr)
        t0 = time.monotonic()
        _, score = client.run(conditions, progress=lambda s: print(
            f"  t = {s.elapsed:5.0f} s: {s.placed_correct} placed", file=sys.stderr))
        row = score_row(conditions, score, time.monotonic() - t0)
    except TrialError as err:
        print(f"run_trial: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        client.destroy_node()
        rclpy.try_shutdown()
    print(f"score: {row['placed_correct']} objects correctly placed in {row['sim_s']:g} s "
          f"({row['placed_wrong']} wrong, {row['dropped']} dropped, {row['fixations']} fixations; "
          f"{row['wall_s']:g} s wall, {row['real_time_factor']:g}x real time)")
    print(f"trial digest: {row['digest']}")
    if row["hold_timeouts"]:
        print(f"run_trial: {row['hold_timeouts']} lockstep hold(s) timed out: a node did not answer; "
              f"this trial's result depends on timing", file=sys.stderr)
    if args.json:
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
