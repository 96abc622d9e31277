"""Bags of a real trial: `tools/trial --length 30 --bag OUT` records every
topic with ros2lite; the bag is read back by an independent reader (the mcap library
with mcap_ros2's decoder, which parses the ros2msg schemas and the CDR itself) with the
per-topic counts the recorder reported; `bag info` says the same; `bag play` publishes
the messages again, /clock included. While that trial runs, a second tools/trial in
the same domain is refused, naming the domain, and the first one is not disturbed."""
import os
import re
import signal
import subprocess
import time

import pytest

from procs import CLI, ROOT, ros2lite, spin_until
from test_sweep import Watch, _domain

pytestmark = [pytest.mark.graph, pytest.mark.slow]

TRIAL = ROOT / "tools" / "trial"
LENGTH = 30.0


def _trial(args, tmp_path, name, domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    out, err = tmp_path / f"{name}.out", tmp_path / f"{name}.err"
    with open(out, "wb") as o, open(err, "wb") as e:
        p = subprocess.Popen([str(TRIAL), *args], stdout=o, stderr=e, env=env, cwd=str(tmp_path),
                             start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    return p, out, err


@pytest.fixture(scope="module")
def trial_bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bag")
    domain = _domain(121)
    bag = tmp / "trial_bag"
    # at most 2x real time: the first trial runs at least 15 s wall, so the second (refused in
    # about 2 s) meets it under way however fast the machine; asserted below, not assumed
    p, out, err = _trial(["--length", str(LENGTH), "--bag", str(bag), "--seed", "2", "--rtf", "2"],
                         tmp, "first", domain)
    watch = Watch(p.pid)
    second = None
    try:
        deadline = time.monotonic() + 120
        while "trial: strategy" not in err.read_text() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert p.poll() is None, err.read_text()
        second = _trial(["--length", "5"], tmp, "second", domain)
        try:
            second_rc = second[0].wait(timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the second trial ran on for 120 s:\n{second[2].read_text()}\n"
                        f"first trial:\n{err.read_text()}")
        first_ran_on = p.poll() is None
        rc = p.wait(timeout=600)
        assert not watch.wait_gone(15), "tools/trial left processes"
    finally:
        watch.stop()
        watch.kill_leftovers()
        if second is not None and second[0].poll() is None:
            second[0].kill()
            second[0].wait()
    assert rc == 0, err.read_text()
    return dict(bag=bag, out=out.read_text(), err=err.read_text(), domain=domain,
                second=(second_rc, second[1].read_text(), second[2].read_text()), first_ran_on=first_ran_on)


def _reported_counts(text):
    m = re.search(r"^Recorded (\d+) messages on (\d+) topics to (\S+)$", text, re.M)
    assert m, text
    counts = dict((t, int(n)) for t, n in re.findall(r"^  (/\S+): (\d+) \(", text, re.M))
    assert sum(counts.values()) == int(m.group(1)) and len(counts) == int(m.group(2))
    return counts, m.group(3)


def test_a_second_trial_in_a_busy_domain_is_refused(trial_bag):
    rc, out, err = trial_bag["second"]
    assert trial_bag["first_ran_on"], "the first trial ended before the second was done: nothing was tested"
    assert rc == 3, (out, err)
    assert f"ROS domain {trial_bag['domain']}" in err and "/gaze_sim already runs" in err, err
    assert "score:" not in out
    # The first trial was not disturbed: it ran to its end with its own score.
    assert re.search(rf"^score: \d+ objects correctly placed in {LENGTH:g} s", trial_bag["out"], re.M)


def test_the_bag_reads_back_with_the_counts_the_recorder_reported(trial_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    counts, path = _reported_counts(trial_bag["out"])
    assert os.path.samefile(path, trial_bag["bag"] / "trial_bag_0.mcap")
    assert (trial_bag["bag"] / "metadata.yaml").is_file()
    for topic in ("/clock", "/score", "/trial/conditions", "/gaze/decision", "/camera/image_raw",
                  "/visual_memory/beliefs", "/right_arm/status", "/joint_states"):
        assert counts.get(topic, 0) > 0, (topic, counts)
    read, schemas, last = {}, {}, {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=True):
            read[channel.topic] = read.get(channel.topic, 0) + 1
            schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
            last[channel.topic] = decoded
    assert read == {t: n for t, n in counts.items() if n}, (read, counts)
    assert schemas["/score"] == ("gaze_interfaces/msg/Score", "ros2msg", "cdr")
    assert schemas["/clock"][0] == "rosgraph_msgs/msg/Clock"
    score = last["/score"]
    assert not score.running and score.elapsed == pytest.approx(LENGTH, abs=0.06)
    assert last["/clock"].clock.sec + last["/clock"].clock.nanosec * 1e-9 == pytest.approx(LENGTH, abs=0.06)
    assert last["/trial/conditions"].seed == 2
    assert len(last["/joint_states"].name) == len(last["/joint_states"].position) == 23


def test_bag_info_prints_the_same_counts(trial_bag):
    counts, _ = _reported_counts(trial_bag["out"])
    r = ros2lite("bag", "info", trial_bag["bag"])
    assert r.returncode == 0, r.stderr
    info = dict((t, int(n)) for t, n in re.findall(r"Topic: (\S+)\s+\| Type: \S+ \| Count: (\d+)", r.stdout))
    assert info == counts, (info, counts)
    assert f"Messages:          {sum(counts.values())}" in r.stdout


def test_bag_play_publishes_the_recorded_messages_with_their_clock(trial_bag, ros_node):
    from gaze_interfaces.msg import Score
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    counts, _ = _reported_counts(trial_bag["out"])
    scores, clocks = [], []
    latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros_node.create_subscription(Score, "/score", scores.append, latched)
    ros_node.create_subscription(Clock, "/clock", clocks.append, QoSProfile(depth=1000))
    play = subprocess.Popen([str(CLI), "bag", "play", str(trial_bag["bag"]), "--topics", "/score",
                             "/clock", "-r", "20", "--delay", "1.0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert spin_until(ros_node, lambda: play.poll() is not None, 120), "bag play did not end"
        spin_until(ros_node, lambda: len(clocks) >= counts["/clock"], 5.0)
    finally:
        if play.poll() is None:
            play.kill()
        out, err = play.communicate(timeout=10)
    assert play.returncode == 0, err
    assert f"  /clock: {counts['/clock']}" in out and f"  /score: {counts['/score']}" in out, out
    assert len(clocks) == counts["/clock"] and len(scores) == counts["/score"], (len(clocks), len(scores))
    sim = [c.clock.sec + c.clock.nanosec * 1e-9 for c in clocks]
    assert sim == sorted(sim) and sim[-1] == pytest.approx(LENGTH, abs=0.06)
    assert not scores[-1].running and scores[-1].elapsed == pytest.approx(LENGTH, abs=0.06)
