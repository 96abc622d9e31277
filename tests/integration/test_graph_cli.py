"""ros2lite against a live graph: a peer process publishes gaze_interfaces/msg/Score at
20 Hz and serves RemoveEntity and std_srvs Trigger; the installed CLI runs as
subprocesses and must see and use them the way `ros2 ...` would.

Each CLI run costs about a second (most of it creating the DDS participant), so
independent runs go in concurrent batches; the list verbs only show what
discovery found, so their checks poll by re-running until a deadline."""
import os
import re
import time

import pytest
import yaml

from gaze_common.ros_env import ensure_localhost
from procs import CLI, ROOT, Proc, ros2lite, ros2lite_many, start_python

PEER = ROOT / "tests" / "integration" / "peers" / "cli_peer.py"
RATE_HZ = 20.0
# Names unique to this run: a run of another checkout on the same domain cannot mix in.
TAG = f"t{os.getpid()}"
NODE = f"/cli_peer_{TAG}"
TOPIC = f"/cli_{TAG}/score"
REMOVE = f"/cli_{TAG}/remove_entity"
TRIGGER = f"/cli_{TAG}/trigger"
POINT = f"/cli_{TAG}/point"


def ros2lite_until(args, done, timeout=10.0):
    """Run the CLI until ``done(result)``: list verbs only see what discovery found."""
    deadline = time.monotonic() + timeout
    while True:
        result = ros2lite(*args)
        if done(result) or time.monotonic() > deadline:
            return result


def yaml_docs(text):
    """The messages of `topic echo` output: YAML documents each followed by '---'."""
    assert text.endswith("---\n"), text
    return [yaml.safe_load(doc) for doc in text.split("---\n")[:-1]]


@pytest.fixture(scope="module")
def peer(tmp_path_factory):
    """The peer process, up and discovered (polled with an rclpy probe), then stopped."""
    if not CLI.is_file():
        pytest.fail(f"{CLI} not installed: run tools/setup")
    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    proc = start_python(PEER, tmp_path_factory.mktemp("cli"), "cli_peer",
                        args=[str(RATE_HZ), TAG])
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = rclpy.create_node(f"test_cli_probe_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    try:
        def ready():
            services = dict(probe.get_service_names_and_types())
            return (probe.count_publishers(TOPIC) >= 1 and REMOVE in services
                    and TRIGGER in services)
        deadline = time.monotonic() + 15.0
        while not ready() and time.monotonic() < deadline and proc.alive():
            executor.spin_once(timeout_sec=0.02)
        assert ready(), "peer not discovered\n" + proc.output()
        yield proc
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)
        code, _ = proc.stop()
        assert code == 0, proc.output()


@pytest.fixture(scope="module")
def lists(peer):
    """One concurrent batch of the list verbs; a check re-polls if discovery was short."""
    commands = {"nodes": ["node", "list"], "all_nodes": ["node", "list", "--all"],
                "topics_t": ["topic", "list", "-t"], "topics": ["topic", "list"],
                "services_t": ["service", "list", "-t"]}
    return dict(zip(commands, ros2lite_many(list(commands.values())))), commands


def listed(lists, key, done):
    results, commands = lists
    result = results[key]
    if not done(result):
        result = ros2lite_until(commands[key], done)
    assert result.returncode == 0, result.stderr
    return result


def test_node_list_shows_the_peer_and_hides_itself(lists):
    result = listed(lists, "nodes", lambda r: NODE in r.stdout.split())
    assert NODE in result.stdout.split()
    assert not any(n.startswith("/_ros2lite") for n in result.stdout.split())
    everything = listed(lists, "all_nodes", lambda r: NODE in r.stdout.split())
    assert any(n.startswith("/_ros2lite_") for n in everything.stdout.split()), everything.stdout


def test_topic_list_shows_types_with_t(lists):
    typed = listed(lists, "topics_t", lambda r: TOPIC in r.stdout)
    assert f"{TOPIC} [gaze_interfaces/msg/Score]" in typed.stdout.splitlines()
    plain = listed(lists, "topics", lambda r: TOPIC in r.stdout.split())
    assert TOPIC in plain.stdout.splitlines() and "[" not in plain.stdout


def test_service_list_shows_both_services_with_types(lists):
    result = listed(lists, "services_t", lambda r: REMOVE in r.stdout and TRIGGER in r.stdout)
    lines = result.stdout.splitlines()
    assert f"{REMOVE} [gaze_interfaces/srv/RemoveEntity]" in lines
    assert f"{TRIGGER} [std_srvs/srv/Trigger]" in lines


def test_topic_echo_prints_the_custom_messages_as_yaml(peer):
    result = ros2lite("topic", "echo", TOPIC, "-n", 3, "--timeout", 10)
    assert result.returncode == 0, result.stderr
    messages = yaml_docs(result.stdout)
    assert len(messages) == 3
    first = messages[0]
    assert first["trial_id"] == 42 and first["running"] is True
    assert first["trial_length"] == 180.5
    assert first["header"]["frame_id"] == "cli_frame" and first["header"]["stamp"]["sec"] > 0
    counts = [m["placed_correct"] for m in messages]
    assert counts == list(range(counts[0], counts[0] + 3)), counts


def test_topic_hz_measures_the_publisher_rate(peer):
    # 61 messages, a 40-interval window: the last report leaves out the first 20, where a
    # just-matched subscription can get a burst (min 0.000 s; 23.8 Hz once)
    result = ros2lite("topic", "hz", TOPIC, "-n", 61, "-w", 40, "--timeout", 10)
    assert result.returncode == 0, result.stderr
    rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", result.stdout)]
    assert rates, result.stdout
    assert abs(rates[-1] - RATE_HZ) < 0.15 * RATE_HZ, result.stdout
    assert re.search(r"min: [0-9.]+s max: [0-9.]+s std dev: [0-9.]+s window: 40",
                     result.stdout), result.stdout


def _request_response(result):
    assert result.returncode == 0, result.stderr
    request, response = result.stdout.split("\nresponse:\n")
    assert request.startswith("requester: making request:\n"), result.stdout
    return yaml.safe_load(request.split("\n", 1)[1]), yaml.safe_load(response)


def test_service_call_with_yaml_gets_the_response(peer):
    found, unknown, trigger = ros2lite_many([
        ["service", "call", REMOVE, "gaze_interfaces/srv/RemoveEntity", "{entity_id: 7}"],
        ["service", "call", REMOVE, "gaze_interfaces/RemoveEntity", "entity_id: 3"],
        ["service", "call", TRIGGER, "std_srvs/srv/Trigger"]])
    assert _request_response(found) == ({"entity_id": 7}, {"success": True, "reason": "removed 7"})
    assert _request_response(unknown)[1] == {"success": False, "reason": "unknown 3"}
    assert _request_response(trigger) == ({}, {"success": True, "message": "triggered"})


def test_topic_pub_reaches_an_echo(peer, tmp_path):
    echo = Proc([CLI, "topic", "echo", POINT, "geometry_msgs/msg/Point",
                 "-n", "1", "--timeout", "15"], tmp_path, "echo")
    try:
        pub = ros2lite("topic", "pub", POINT, "geometry_msgs/msg/Point",
                       "{x: 1.5, y: -2, z: 1e-3}", "--once", "-w", 1, "--timeout", 10)
        assert pub.returncode == 0, pub.stderr
        echo.popen.wait(timeout=15)
    finally:
        code, _ = echo.stop()
    text = echo.log_path.read_text()
    assert code == 0, text
    assert yaml_docs(text) == [{"x": 1.5, "y": -2.0, "z": 0.001}]


ERROR_CASES = {
    "unknown topic": (["topic", "echo", f"/cli_{TAG}/nothing_here", "-n", 1, "--timeout", 0.5],
                      1, ["not found"]),
    "unknown type": (["topic", "echo", TOPIC, "--type", "gaze_interfaces/msg/Nope", "-n", 1],
                     1, ["'gaze_interfaces/msg/Nope' not found", "has no msg 'Nope'"]),
    "topic type clash": (["topic", "echo", TOPIC, "--type", "std_msgs/msg/String", "-n", 1],
                         1, ["has type gaze_interfaces/msg/Score"]),
    "service absent": (["service", "call", f"/cli_{TAG}/absent", "std_srvs/srv/Trigger",
                        "--timeout", 0.5], 1, ["not available after 0.5 s"]),
    "bad yaml": (["service", "call", REMOVE, "gaze_interfaces/srv/RemoveEntity",
                  "{entity_id: ["], 1, ["bad YAML"]),
    "unknown field": (["service", "call", REMOVE, "gaze_interfaces/srv/RemoveEntity",
                       "{entity: 7}"], 1, ["unknown field 'entity'", "did you mean 'entity_id'"]),
    "wrong value": (["service", "call", REMOVE, "gaze_interfaces/srv/RemoveEntity",
                     "{entity_id: -3}"], 1, ["'entity_id'", "out of range"]),
    "service type clash": (["service", "call", TRIGGER, "gaze_interfaces/srv/RemoveEntity",
                            "--timeout", 5], 1, ["has type std_srvs/srv/Trigger"]),
    "bad verb": (["topic", "frobnicate"], 2, ["invalid choice"]),
    "unknown interface": (["interface", "show", "gaze_interfaces/msg/Nope"], 1, ["not found"]),
}


@pytest.fixture(scope="module")
def error_runs(peer):
    results = ros2lite_many([args for args, _, _ in ERROR_CASES.values()])
    return dict(zip(ERROR_CASES, results))


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_errors_exit_non_zero_with_a_clear_message(error_runs, case):
    _, code, words = ERROR_CASES[case]
    result = error_runs[case]
    assert result.returncode == code, (result.stdout, result.stderr)
    for word in words:
        assert word in result.stderr, result.stderr


def test_interface_show_prints_the_definition():
    result = ros2lite("interface", "show", "gaze_interfaces/srv/ResetTrial")
    assert result.returncode == 0, result.stderr
    request, response = result.stdout.split("\n---\n")
    assert "TrialConditions conditions" in request and "\tuint32 seed" in request
    assert "bool success" in response and "string reason" in response


def test_rate_stats_match_ros2_hz_arithmetic():

    from ros2lite.graph_cli import RateStats

    stats = RateStats(window=3)
    for t in (0.0, 0.1, 0.2, 0.4, 0.5):
        stats.add(t)
    rate, lo, hi, std, n = stats.stats()
    assert n == 3 and lo == pytest.approx(0.1) and hi == pytest.approx(0.2)
    assert rate == pytest.approx(3 / 0.4) and std == pytest.approx(0.04714, abs=1e-5)
    assert RateStats.format(stats.stats()).startswith("average rate: 7.500\n\tmin: 0.100s")
    assert RateStats().stats() is None
