"""The graph's five nodes composed in one process, on one executor.

    ros2run gaze_experiments graph [--node-args NODE 'ROS ARGS']... --ros-args [ROS ARGS]

gaze_sim, visual_memory, gaze_arbiter, right_arm_executive and left_arm_executive, the
nodes a sweep worker otherwise starts as five processes, built in one process and spun
by one executor (the composition of ros2/examples' ``composition``, by hand: rclpy has
no component container). The nodes are the same classes with the same parameters,
topics and services; ``ros2 node list`` shows the same five names. What changes is the
cost: one DDS participant instead of five, one executor's wake-ups, no process switch
per message. rclpy has no intra-process path, so every message is still serialised,
and the five nodes share one interpreter (one core).

The ROS arguments after ``--ros-args`` reach every node (parameter files, which key
their values by node name, and ``-p executor:=events``, which all of them declare). A
node's own arguments (``--node-args gaze_sim '-p autostart:=false'``) reach that node
only (rclpy's per-node ``cli_args``; they take precedence over the global ones). The
two executives always get their names and arms (``-r __node:=right_arm_executive -p
arm:=right``, and left), as when they run as processes of their own.
"""
import argparse
import importlib
import shlex
import sys

# name, module, class, the node's own ROS arguments (as the sweep starts its processes)
NODES = (
    ("gaze_sim", "gaze_sim.sim_node", "SimNode", ()),
    ("visual_memory", "visual_memory.memory_node", "VisualMemoryNode", ()),
    ("gaze_arbiter", "gaze_controller.arbiter_node", "GazeArbiterNode", ()),
    ("right_arm_executive", "arm_executive.executive_node", "ArmExecutiveNode",
     ("-r", "__node:=right_arm_executive", "-p", "arm:=right")),
    ("left_arm_executive", "arm_executive.executive_node", "ArmExecutiveNode",
     ("-r", "__node:=left_arm_executive", "-p", "arm:=left")),
)
#: with --perception-node: the perception node beside them (gaze_sim's perception_mode node)
PERCEPTION = ("perception", "perception.perception_node", "PerceptionNode", ())
NAMES = tuple(n for n, *_ in NODES)


def parse_args(argv):
    """The non-ROS arguments: {node name: its own ROS arguments}."""
    ap = argparse.ArgumentParser(prog="graph", description=__doc__.split("\n\n")[0])
    ap.add_argument("--node-args", nargs=2, action="append", default=[], metavar=("NODE", "ARGS"),
                    help="ROS arguments for one node only, one string (shell words), "
                         f"e.g. --node-args gaze_sim '-p autostart:=false'; NODE: {', '.join(NAMES)}")
    ap.add_argument("--perception-node", action="store_true",
                    help="also compose the perception node (give gaze_sim -p perception_mode:=node)")
    ns = ap.parse_args(argv)
    own = {n: [] for n in NAMES + ((PERCEPTION[0],) if ns.perception_node else ())}
    for name, words in ns.node_args:
        if name not in own:
            ap.error(f"--node-args: unknown node {name!r}; the graph's nodes: {', '.join(own)}")
        own[name] += shlex.split(words)
    return own


def make_nodes(own):
    """Build the five nodes in graph order (the simulator first, as a worker starts them)."""
    from gaze_common.rosnode import close_nodes
    nodes = []
    try:
        for name, module, cls, fixed in NODES + ((PERCEPTION,) if PERCEPTION[0] in own else ()):
            factory = getattr(importlib.import_module(module), cls)
            args = [*fixed, *own.get(name, ())]
            nodes.append(factory(cli_args=["--ros-args", *args]) if args else factory())
    except BaseException:
        close_nodes(reversed(nodes))     # a refused parameter: close the ones already built
        raise
    return nodes


def main(args=None):
    from rclpy.utilities import remove_ros_args

    from gaze_common.rosnode import run_node
    argv = list(sys.argv if args is None else args)
    own = parse_args(remove_ros_args(argv)[1:])
    # The nodes' modules (numpy, pybullet) load before run_node: a gated start
    # (gaze_common.start_gate) waits for its gate with them loaded.
    from gaze_common import early_stop
    try:
        for _, module, _, _ in NODES + ((PERCEPTION,) if PERCEPTION[0] in own else ()):
            importlib.import_module(module)
    except BaseException:
        if early_stop.requested():   # a SIGINT while they loaded (early_stop.entry's rule)
            return 0
        raise
    return run_node(lambda: make_nodes(own), argv)


if __name__ == "__main__":
    raise SystemExit(main())
