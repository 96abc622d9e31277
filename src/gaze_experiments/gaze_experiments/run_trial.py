"""run_trial: run one trial on a running graph and print its score.

    run_trial [--config conditions.yaml] [--seed N] [--threshold M] [--noise K]
              [--fov HxV] [--length S] [--initial-objects N] [--strategy NAME]
              [--search raster|map] [--depth-plane table|mid_height] [--duration-cv C]
              [--diffusion-law periodic|single] [--diffusion-after S] [--diffusion-interval S]
              [--diffusion-sigma M] [--json]

(every condition of gaze_common.condition_table that has a flag; --help lists them all)

The graph (gaze_sim, visual_memory, gaze_arbiter, two arm executives) must be
running; tools/trial starts it, runs this and stops it again.
"""
import argparse
import json
import sys
import time

import yaml

from gaze_common.cli_types import positive_float
from gaze_common.condition_table import away_parts
from gaze_common.ros_env import ensure_localhost
from gaze_experiments.conditions import add_condition_flags, flag_values, make_conditions


def parse_args(argv):
    # The conditions' ranges are make_conditions' to check (main: exit 2 with the reason).
    ap = argparse.ArgumentParser(prog="run_trial", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML file of conditions (keys as below, fov as 60x40)")
    add_condition_flags(ap)      # a flag per condition of gaze_common.condition_table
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
        conditions = make_conditions(base, **flag_values(args))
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
              f"{conditions.trial_length:g} s, depth plane {conditions.depth_plane}"
              + "".join(f", {part}" for part in away_parts(conditions)), file=sys.stderr)
        t0 = time.monotonic()
        accepted, score = client.run(conditions, progress=lambda s: print(
            f"  t = {s.elapsed:5.0f} s: {s.placed_correct} placed", file=sys.stderr))
        row = score_row(conditions, score, time.monotonic() - t0, client.decisions.get(accepted.trial_id),
                        arm_latencies=client.arm_latencies.get(accepted.trial_id))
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
    if row.get("decision_latency_max", "") != "":
        print(f"latencies: gaze {row['gaze_latency_max']:g} s, arm {row['arm_response_latency_max']:g} s at most "
              f"(sim s from a fixation reached to the next fixation started, from a decision point to the "
              f"option answering it); perception "
              f"{row['perception_latency_max'] or 0:g} s, decision {row['decision_latency_max']:g} s at most "
              f"(wall s from a decision point to its beliefs and to the answer); {row['late_decisions']} "
              "decisions on the latest inputs")
    if row["hold_timeouts"]:
        print(f"run_trial: {row['hold_timeouts']} lockstep hold(s) timed out: a node did not answer; "
              f"this trial's result depends on timing", file=sys.stderr)
    if args.json:
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
