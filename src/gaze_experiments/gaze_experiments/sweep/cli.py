"""The sweep's command line (see the package docstring for what a sweep is)."""
import argparse
import itertools
import os
import sys
from pathlib import Path

from gaze_common import strategy_registry
from gaze_common.cli_types import condition, float_in, int_in, list_of, nonnegative_float, positive_int
from gaze_common.vocabulary import EXECUTORS, ORACLE, PAPER_STRATEGIES
from gaze_experiments.conditions import add_condition_flags, crossed_flags, make_conditions
from gaze_experiments.provenance import RunLog
from gaze_experiments.sweep.domains import MAX_DOMAIN
from gaze_experiments.sweep.graph_options import GraphOptions
from gaze_experiments.sweep.local import available_cores
from gaze_experiments.sweep.plan import build_plan
from gaze_experiments.sweep.results import read_results
from gaze_experiments.sweep.runner import BACKENDS, HOLD_TIMEOUT, run_sweep

# The simulator's ranges of the parameters --rtf and --hold-timeout set (gaze_sim.sim_node
# PARAMS: real_time_factor, hold_timeout_s): a value outside would be refused by every
# worker's simulator, after the sweep has started.
RTF_RANGE = (0.0, 1000.0)
HOLD_TIMEOUT_RANGE = (0.05, 600.0)
domain_id = int_in(0, MAX_DOMAIN)
# A comma list that names nothing would cross to no condition: a sweep of no trials.
name_list = list_of(str)


def conditions_from_args(args):
    if args.conditions:
        import yaml
        with open(args.conditions) as f:
            data = yaml.safe_load(f)
        if isinstance(data, dict):
            data = data.get("conditions", [data])
        if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
            raise ValueError(f"{args.conditions}: expected a list of condition mappings")
        base = data
    else:
        base = [{}]
    # the list flags' values crossed, in table order; the one-value flags set in every condition
    overrides, ones = crossed_flags(args)     # the values checked by make_conditions below
    out = []
    keys = list(overrides)
    for b in base:
        for combo in itertools.product(*(overrides[k] for k in keys)):
            m = dict(b)
            m.update(zip(keys, combo))
            m.update(ones)
            out.append(make_conditions(m))
    return out


def parse_args(argv):
    from gaze_experiments import sweep
    ap = argparse.ArgumentParser(prog="sweep", description=sweep.__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="results CSV (one row per finished trial)")
    ap.add_argument("--resume", action="store_true", help="continue the CSV, skipping finished trials")
    ap.add_argument("--jobs", type=positive_int, default=None,
                    help=f"graphs in parallel (default: local, the cores available ({available_cores()}); "
                         f"ray, the cluster's CPUs)")
    ap.add_argument("--trials", type=positive_int, default=1, help="trials per condition and strategy")
    ap.add_argument("--base-seed", type=condition("seed"), default=1000, help="trial i uses seed base_seed + i")
    ap.add_argument("--strategies", type=name_list, default=",".join(PAPER_STRATEGIES),
                    help=f"comma-separated, of the registered {', '.join(strategy_registry.names())} "
                         f"(gaze_common.strategy_registry) and {ORACLE} (default: the paper's three); "
                         f"{ORACLE} is the task's upper bound (round-robin gaze on --perception "
                         "ground_truth), not a gaze strategy")
    # a flag per condition of gaze_common.condition_table that the sweep takes (--threshold,
    # --noise, --fov, --length, ...); the ranges are make_conditions' to check (main: exit 2
    # with the reason)
    add_condition_flags(ap, sweep=True)
    ap.add_argument("--conditions", help="YAML list of condition mappings (crossed with the lists above)")
    ap.add_argument("--rtf", type=float_in(*RTF_RANGE), default=0.0,
                    help="simulator real-time factor cap (0: unbounded)")
    ap.add_argument("--free-running", action="store_true", help="turn the lockstep clock off")
    ap.add_argument("--logs", help="folder of the node logs (default: next to --out)")
    ap.add_argument("--domain-base", type=domain_id, help="first ROS domain of the workers (default: $ROS_DOMAIN_ID)")
    ap.add_argument("--hold-timeout", type=float_in(*HOLD_TIMEOUT_RANGE), default=HOLD_TIMEOUT,
                    help="wall s the lockstep clock waits for a node's answer (simulator hold_timeout_s)")
    ap.add_argument("--max-attempts", type=positive_int, default=3)
    ap.add_argument("--progress-every", type=nonnegative_float, default=10.0,
                    help="wall s between progress lines (0: on every pass of the driver loop)")
    add_backend_args(ap)
    return ap.parse_args(argv)


def add_backend_args(ap):
    """--backend, --address, --ray-temp-dir, --executor, --compose, --lean (shared with fig3)."""
    ap.add_argument("--backend", choices=BACKENDS, default="local",
                    help="local: worker graphs on this machine; ray: one Ray actor per graph, on a "
                         "local loopback-only Ray instance or the cluster at --address")
    ap.add_argument("--address", help="ray: the cluster's GCS address (HOST:PORT of `ray start --head`); "
                                      "default: start a Ray instance on 127.0.0.1 for this sweep")
    ap.add_argument("--ray-temp-dir", help="ray, local instance: its session folder (default: a new "
                                           "temporary folder, removed at the end)")
    ap.add_argument("--executor", choices=EXECUTORS, default="single",
                    help="the nodes' rclpy executor: single (SingleThreadedExecutor) or events "
                         "(EventsExecutor: less CPU per message, the same trial digests)")
    ap.add_argument("--compose", action="store_true",
                    help="each worker runs its five nodes in one process on one executor "
                         "(gaze_experiments graph: less CPU per trial, the same trial digests)")
    ap.add_argument("--lean", action="store_true",
                    help="each graph publishes only what its nodes read: no periodic beliefs, arm "
                         "statuses or ground truth, /clock every 0.1 s (less CPU per trial, the same "
                         "trial digests; a viewer sees beliefs at decision points only)")
    ap.add_argument("--perception-node", action="store_true",
                    help="detection by the perception node beside the simulator (perception_mode:=node, "
                         "labels segmenter) instead of inside it: the same trial digests, more CPU per trial")
    ap.add_argument("--params-file", action="append", default=[], metavar="FILE",
                    help="a ROS parameter file every node of the graphs gets after its own (repeatable), "
                         "e.g. /gaze_arbiter: ros__parameters: reward_timed.gaze_time_s: 0.5; it changes "
                         "the trials and the rows do not record it: use another --out")


def graph_options(args):
    """The GraphOptions of the parsed --executor, --compose, --lean and --params-file."""
    files = tuple(getattr(args, "params_file", None) or ())    # a bench's parser may not have it
    for f in files:
        if not os.path.isfile(f):
            raise ValueError(f"--params-file {f}: no such file")
    return GraphOptions(executor=args.executor, compose=args.compose, lean=args.lean, params_files=files,
                        perception_node=bool(getattr(args, "perception_node", False)))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    try:
        strategies = args.strategies
        bad = [s for s in strategies if s not in strategy_registry.values()]
        if bad:
            raise ValueError(f"unknown strategies {bad}; registered: {', '.join(strategy_registry.values())}")
        plan = build_plan(conditions_from_args(args), strategies, args.trials, args.base_seed)
        read_results(args.out)        # a file that is no results file: refused before a run is logged
        # provenance: a line per run in runs.csv beside --out (gaze_experiments.provenance)
        with RunLog(Path(args.out).resolve().parent, " ".join(["sweep", *argv]),
                    lambda: len(read_results(args.out).rows)) as log:
            log.code = run_sweep(plan, args.out, jobs=args.jobs, resume=args.resume, rtf=args.rtf,
                                 lockstep=not args.free_running, logdir=args.logs, domain_base=args.domain_base,
                                 max_attempts=args.max_attempts, progress_every=args.progress_every,
                                 hold_timeout=args.hold_timeout, backend=args.backend, address=args.address,
                                 ray_temp_dir=args.ray_temp_dir, options=graph_options(args))
        return log.code
    except (OSError, ValueError) as err:
        print(f"sweep: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:
        print(f"sweep: {err}", file=sys.stderr)
        return 1
