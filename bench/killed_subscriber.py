#!/usr/bin/env python3
"""What a SIGKILLed subscriber does to the others on one topic, on Fast DDS as the graph
configures it (``--transport udp``: the project's profile) or with its shared-memory
transport added (``--transport shm``: the profile before issue 30).

Three processes of plain rclpy, no gaze node: a publisher of ``--size`` bytes (a Beliefs
message's order) at ``--hz`` on a reliable KEEP_LAST 10 topic, a subscriber that lives
through the run (the survivor), and ``--kills`` victims started one after another, each
SIGKILLed 0-0.3 s after its first sample (the arbiter killed in test_faults). Prints JSON
lines {"name", "value", "unit"} on stdout:

  killed_subscriber.kills                  victims killed
  killed_subscriber.survivor_gaps          times the survivor got nothing for over 1 s
  killed_subscriber.survivor_longest_gap_s
  killed_subscriber.survivor_lost          samples the survivor never got (sequence gaps)
  killed_subscriber.victims_without_data   victims that got no sample within 10 s
  killed_subscriber.slow_publishes         publish() calls that took over 0.2 s

    tools/run unshare -n ... python bench/killed_subscriber.py [--transport shm|udp] [--kills 60]

It runs in ``--domain`` (default $ROS_DOMAIN_ID) and removes the Fast DDS files its victims
leave in /dev/shm.
"""
import argparse
import json
import os
import random
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import time

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)
from gaze_common.cli_types import float_in, int_in, positive_int
from gaze_common.fastdds_shm import fastdds_files, mapped_shm, reap
from gaze_common.ros_env import PROFILE_FILE
from gaze_experiments.sweep.cli import domain_id

SHM_TRANSPORT = """      <transport_descriptor>
        <transport_id>bench_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>"""


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def profile(transport, folder):
    """The project's profile, or it with a shared-memory transport beside its UDP one."""
    text = PROFILE_FILE.read_text()
    if transport == "shm":
        text = text.replace("    </transport_descriptors>", SHM_TRANSPORT, 1)
        text = re.sub(r"(\s*)(</userTransports>)", r"\1  <transport_id>bench_shm</transport_id>\1\2", text, count=1)
    path = os.path.join(folder, f"profile_{transport}.xml")
    with open(path, "w") as f:
        f.write(text)
    return path


def role(name, size, hz):
    """One of the three processes (run as this script with --role)."""
    from gaze_common.ros_env import ensure_localhost
    ensure_localhost()
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    rclpy.init()
    node = Node(f"bench_{name}")
    if name == "pub":
        pub = node.create_publisher(Image, "killed_subscriber", qos)
        msg, seq = Image(), 0
        msg.data = bytes(size)
        try:
            while True:
                msg.header.frame_id = str(seq)
                t = time.monotonic()
                pub.publish(msg)
                if time.monotonic() - t > 0.2:
                    print("slow publish", flush=True)
                seq += 1
                time.sleep(1.0 / hz)
        except KeyboardInterrupt:
            return 0
    last = {"t": time.monotonic(), "seq": -1}

    def on_sample(m):
        now, seq = time.monotonic(), int(m.header.frame_id)
        if last["seq"] < 0:
            print("first", flush=True)
        elif seq > last["seq"] + 1:
            print(f"lost {seq - last['seq'] - 1}", flush=True)
        if last["seq"] >= 0 and now - last["t"] > 1.0:
            print(f"gap {now - last['t']:.3f}", flush=True)
        last.update(t=now, seq=seq)

    node.create_subscription(Image, "killed_subscriber", on_sample, qos)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    return 0


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--transport", choices=("udp", "shm"), default="udp",
                    help="udp: the project's profile; shm: it with Fast DDS's shared-memory transport added")
    ap.add_argument("--kills", type=positive_int, default=60, help="victims killed, one after another")
    ap.add_argument("--size", type=int_in(1, 10_000_000), default=40_000, help="bytes per sample")
    ap.add_argument("--hz", type=float_in(0.0, 1000.0, low_open=True), default=50.0, help="samples per second")
    ap.add_argument("--seed", type=int_in(0, 2**31 - 1), default=1, help="seed of the kill times")
    ap.add_argument("--domain", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "150") or 150))
    ap.add_argument("--role", choices=("pub", "survivor", "victim"), help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    if args.role:
        return role(args.role, args.size, args.hz)
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="killed_subscriber.") as tmp:
        prof = profile(args.transport, tmp)
        env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), FASTRTPS_DEFAULT_PROFILES_FILE=prof,
                   FASTDDS_DEFAULT_PROFILES_FILE=prof)
        me = [sys.executable, os.path.abspath(__file__), "--size", str(args.size), "--hz", str(args.hz)]
        logs = {n: open(os.path.join(tmp, f"{n}.log"), "w+") for n in ("pub", "survivor")}
        procs = [subprocess.Popen(me + ["--role", n], env=env, stdout=logs[n], text=True) for n in ("pub", "survivor")]
        left, without = set(), 0
        try:
            time.sleep(3.0)
            for _ in range(args.kills):
                v = subprocess.Popen(me + ["--role", "victim"], env=env, stdout=subprocess.PIPE, text=True)
                sel = selectors.DefaultSelector()
                sel.register(v.stdout, selectors.EVENT_READ)
                if sel.select(timeout=10.0):
                    v.stdout.readline()
                    time.sleep(rng.uniform(0.0, 0.3))
                else:
                    without += 1
                left |= fastdds_files(mapped_shm(v.pid))
                v.kill()
                v.wait()
                v.stdout.close()
                time.sleep(rng.uniform(0.0, 0.5))
            time.sleep(2.0)
        finally:
            for p in procs:
                p.send_signal(signal.SIGINT)
            for p in procs:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            removed, _ = reap(left, timeout=2.0)
        for f in logs.values():
            f.seek(0)
        said = {n: f.read().split("\n") for n, f in logs.items()}
    gaps = [float(x.split()[1]) for x in said["survivor"] if x.startswith("gap ")]
    emit("killed_subscriber.kills", args.kills, "victims")
    emit("killed_subscriber.survivor_gaps", len(gaps), "gaps over 1 s")
    emit("killed_subscriber.survivor_longest_gap_s", max(gaps, default=0.0), "s")
    emit("killed_subscriber.survivor_lost", sum(int(x.split()[1]) for x in said["survivor"] if x.startswith("lost ")),
         "samples")
    emit("killed_subscriber.victims_without_data", without, "victims")
    emit("killed_subscriber.slow_publishes", sum(1 for x in said["pub"] if x == "slow publish"), "calls")
    print(f"[killed_subscriber] transport {args.transport}; removed {len(removed)} files the victims left in "
          f"/dev/shm", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
