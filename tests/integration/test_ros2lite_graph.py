"""ros2lite on the real five-node graph: discovery that sees the whole graph
every time, --spin-time honoured, node info, and the param verbs on the nodes' own
parameter services (set/get round trip, a read-only parameter refused, dump)."""
import os
import time

import pytest
import yaml

from procs import GRAPH, Graph, ros2lite, ros2lite_many

pytestmark = pytest.mark.graph

NODES = sorted(f"/{n}" for n in GRAPH)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from gaze_common.ros_env import ensure_localhost
    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    g = Graph(tmp_path_factory.mktemp("ros2lite_graph"))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"_test_ros2lite_probe_{os.getpid()}", context=context)  # hidden
    node.executor_for_test = SingleThreadedExecutor(context=context)
    node.executor_for_test.add_node(node)
    try:
        g.wait_visible(node, timeout=60.0)
        yield g
    finally:
        node.executor_for_test.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        codes = g.stop()
        assert all(c == 0 for c in codes.values()), (codes, g.outputs())


def test_node_list_sees_all_five_nodes_twenty_times(graph):
    """Twenty runs, five at a time (each one's participant joins the graph the others
    are discovering, which makes it harder): every run lists exactly the graph. With
    --spin-time 2: at the default 0.5 s a loaded CI machine once listed four of the five
    (a participant not yet heard of at all leaves no trace to wait for)."""
    seen, warnings = [], []
    t0 = time.monotonic()
    for _ in range(4):
        for r in ros2lite_many([["node", "list", "--spin-time", 2]] * 5):
            assert r.returncode == 0, r.stderr
            seen.append(r.stdout.split())
            warnings += [line for line in r.stderr.splitlines() if "WARNING" in line]
    counts = [len(s) for s in seen]
    print(f"node list, 20 runs in {time.monotonic() - t0:.1f} s: {counts} nodes; {warnings}")
    assert all(s == NODES for s in seen), seen


def test_spin_time_is_a_lower_bound(graph):
    t0 = time.monotonic()
    r = ros2lite("node", "list", "--spin-time", 4)
    took = time.monotonic() - t0
    assert r.returncode == 0 and r.stdout.split() == NODES, r
    assert took >= 4.0, f"--spin-time 4 returned after {took:.2f} s"
    t0 = time.monotonic()
    r = ros2lite("topic", "info", "/right_arm/status", "-v", "--spin-time", 4)
    took = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert took >= 4.0, f"topic info --spin-time 4 returned after {took:.2f} s"
    # every endpoint with its node: the executive publishes, the arbiter and the sim listen
    assert "_NODE_NAME_UNKNOWN_" not in r.stdout
    assert "Publisher count: 1\n  /right_arm_executive" in r.stdout, r.stdout
    assert "/gaze_arbiter" in r.stdout and "/gaze_sim" in r.stdout, r.stdout


def test_node_info_lists_a_nodes_interfaces(graph):
    # A new participant learns a loaded graph's endpoints in bursts, and a node's service
    # endpoints can come more than the 0.3 s settle after its topics (seen once in CI: no
    # service servers listed). As with ros2, a longer --spin-time is the user's answer.
    r = ros2lite("node", "info", "/gaze_sim", "--spin-time", 3)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "/gaze_sim"
    section = {}
    current = None
    for line in lines[1:]:
        if line.startswith("  ") and not line.startswith("    "):
            current = line.strip().rstrip(":")
            section[current] = []
        elif current:
            section[current].append(line.strip())
    assert "/joint_states: sensor_msgs/msg/JointState" in section["Publishers"]
    assert "/gaze_sim/reset_trial: gaze_interfaces/srv/ResetTrial" in section["Service Servers"]
    assert "/right_arm/status: gaze_interfaces/msg/ArmStatus" in section["Subscribers"]
    missing = ros2lite("node", "info", "/no_such_node", "--timeout", 0.5)
    assert missing.returncode == 1 and "not found" in missing.stderr


def test_param_verbs_round_trip_and_refuse_read_only(graph):
    listed, before, described, dumped = ros2lite_many([
        ["param", "list", "/gaze_arbiter"], ["param", "get", "/gaze_arbiter", "n_imagined"],
        ["param", "describe", "/gaze_arbiter", "n_imagined", "search"],
        ["param", "dump", "/gaze_arbiter"]])
    assert listed.returncode == 0, listed.stderr
    assert "  n_imagined" in listed.stdout.splitlines() and listed.stdout.startswith("/gaze_arbiter:")
    assert before.stdout.strip() == "Integer value is: 20", before
    assert described.returncode == 0, described.stderr
    n_part, z_part = described.stdout.split("Parameter name: search")
    assert "Min value: 1" in n_part and "Max value: 1000" in n_part and "Read only" not in n_part
    assert "Read only: true" in z_part and "Description: table search (trial conditions override it)" in z_part
    dump = yaml.safe_load(dumped.stdout)
    assert dump["/gaze_arbiter"]["ros__parameters"]["n_imagined"] == 20
    assert dump["/gaze_arbiter"]["ros__parameters"]["strategy"] == "reward"

    set_ok = ros2lite("param", "set", "/gaze_arbiter", "n_imagined", 7)
    assert set_ok.returncode == 0 and set_ok.stdout.strip() == "Set parameter successful", set_ok
    after, read_only, bad, unknown = ros2lite_many([
        ["param", "get", "/gaze_arbiter", "n_imagined"],
        ["param", "set", "/gaze_arbiter", "search", "map"],
        ["param", "set", "/gaze_arbiter", "n_imagined", 0],
        ["param", "get", "/gaze_arbiter", "n_imaginedd"]])
    assert after.stdout.strip() == "Integer value is: 7", after
    assert read_only.returncode == 1 and "read-only" in read_only.stderr and "search" in read_only.stderr
    assert bad.returncode == 1 and "n_imagined" in bad.stderr, bad.stderr
    assert unknown.returncode == 1 and "not declared" in unknown.stderr and "n_imagined" in unknown.stderr
    again = ros2lite("param", "get", "/gaze_arbiter", "n_imagined", "--hide-type")
    assert again.stdout.strip() == "7"          # the refused 0 changed nothing
