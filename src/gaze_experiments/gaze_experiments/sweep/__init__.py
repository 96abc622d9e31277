"""sweep: run conditions x strategies x trials on graphs of the real nodes, crash-safe and resumable.

    sweep --out results.csv [--resume] [--jobs N] [--trials N] [--base-seed S]
          [--strategies reward,random,round_robin] [--search raster,map] [--threshold 0.005,0.01]
          [--noise 1,1.5] [--fov 60x40,40x30] [--length 300] [--initial-objects 4]
          [--decision-time-mode free,fixed] [--decision-time-s 0.65]
          [--conditions FILE.yaml] [--rtf X] [--free-running] [--logs DIR]
          [--domain-base N] [--max-attempts 3] [--progress-every 10]
          [--backend local|ray] [--address HOST:PORT] [--ray-temp-dir DIR]
          [--executor single|events] [--compose] [--lean]

Conditions are the Cartesian product of the lists given (or the mappings listed in
``--conditions``, each like run_trial's YAML). Trial i of a condition uses seed
``base_seed + i`` under every strategy, so strategies are compared on the same
seeds. Trials run in the order trial index, condition, strategy: an interrupted
sweep has its first trials of every cell, not all trials of its first cells.

Workers. A worker is one graph (gaze_sim, visual_memory, gaze_arbiter, right and
left arm_executive: five processes started as tools/trial starts them) plus one
small client process, the worker agent, which starts the graph, holds the rclpy
trial client and runs the trials it is sent. Each worker has a ROS domain of its
own on its machine, claimed and checked empty before use. With ``--backend local``
(the default) the agents are subprocesses of this one; with ``--backend ray`` each
agent belongs to a Ray actor, placed by Ray on any node of the cluster at
``--address`` (or of a Ray instance this command starts on 127.0.0.1): DDS stays on
each machine's loopback, only trial requests and result rows cross Ray.

Crash safety. Only this process writes the results: one CSV row per finished trial,
written the moment it finishes with a single write and fsync. A SIGKILL loses at
most the trials running, never a finished row; ``--resume`` skips the finished rows.
A trial whose worker (agent, node, Ray actor or Ray node) dies is run again.

Modules: ``results`` (the results file), ``plan`` (trials and their order),
``domains`` (ROS domain claims per machine), ``runner`` (the driver loop),
``local`` (agent subprocesses), ``agent`` (the graph and its rclpy trial client: the
only module here that uses rclpy), ``ray_backend`` (Ray actors), ``cli``.
"""
from gaze_experiments.sweep.cli import conditions_from_args, main, parse_args  # noqa: F401
from gaze_experiments.sweep.local import LocalPool, Worker, available_cores  # noqa: F401
from gaze_experiments.sweep.plan import TrialSpec, build_plan, describe, fmt_duration  # noqa: F401
from gaze_experiments.sweep.results import (  # noqa: F401
    BEFORE_THE_COLUMN,
    COLUMNS,
    COLUMNS_V1,
    COLUMNS_V2,
    COLUMNS_V3,
    COLUMNS_V4,
    ResultsFile,
    ResultsState,
    encode_row,
    read_results,
    trial_key,
    typed_row,
)
from gaze_experiments.sweep.runner import HOLD_TIMEOUT, Sweep, run_sweep  # noqa: F401
