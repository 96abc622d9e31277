#!/usr/bin/env python3
"""ros2lite's exit beside a live peer: rounds of five concurrent list verbs (the batch
tests/integration/test_graph_cli.py runs), each round timed, and the stacks of any CLI
process still alive 6 s after its round started (gdb, every thread), into ``--out``.

This is the reproduction of Fast DDS 2.14's deadlock at a participant's deletion
(rmw_fastrtps destroy_participant -> DomainParticipant::set_listener spinning while a
receive thread is stuck in MyRTPSParticipantListener::onWriterDiscovery): before
graph_cli.Graph.close left the participant to its lease, 3 of 220 rounds hung. Prints
JSON lines {"name", "value", "unit"}:

  cli_teardown.rounds          rounds run
  cli_teardown.hangs           CLI processes alive 6 s into their round (goal 0)
  cli_teardown.round_s.median  wall s of a round (five CLIs, started together)
  cli_teardown.round_s.max

    ROS_DOMAIN_ID=94 unshare -n bash -c 'ip link set lo up; exec tools/run python bench/cli_teardown.py --seconds 480'
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gaze_common.ros_env import ensure_localhost

ROOT = Path(os.environ["GAZE_ROOT"])
CLI = ROOT / "install" / "lib" / "gaze_common" / "ros2lite"
PEER = ROOT / "tests" / "integration" / "peers" / "cli_peer.py"
VERBS = (["node", "list"], ["node", "list", "--all"], ["topic", "list", "-t"], ["topic", "list"],
         ["service", "list", "-t"])
HUNG_AFTER_S = 6.0


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit}), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=300.0, help="how long to run rounds")
    ap.add_argument("--out", type=Path, default=None,
                    help="folder for the stacks of hung processes (default: a temporary one, kept "
                         "only if something hung)")
    args = ap.parse_args()
    if args.seconds <= 0:
        ap.error("--seconds must be > 0")
    out = args.out or Path(tempfile.mkdtemp(prefix="cli_teardown."))
    out.mkdir(parents=True, exist_ok=True)
    gdb = shutil.which("gdb")

    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    tag = f"t{os.getpid()}"
    peer_log = open(out / "cli_peer.log", "w")
    peer = subprocess.Popen([sys.executable, str(PEER), "20.0", tag], stdout=peer_log,
                            stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = rclpy.create_node(f"_cli_teardown_probe_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    rounds, hangs, times = 0, 0, []
    try:
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            procs = [subprocess.Popen([str(CLI), *v], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                     for v in VERBS]
            t0 = time.monotonic()
            dumped = set()
            while any(p.poll() is None for p in procs):
                executor.spin_once(timeout_sec=0.05)     # a live participant beside them, as a test's
                if time.monotonic() - t0 < HUNG_AFTER_S:
                    continue
                for p, verb in zip(procs, VERBS):
                    if p.poll() is None and p.pid not in dumped:
                        dumped.add(p.pid)
                        hangs += 1
                        where = out / f"stacks_{p.pid}.txt"
                        if gdb:
                            bt = subprocess.run([gdb, "-p", str(p.pid), "-batch", "-ex", "thread apply all bt"],
                                                capture_output=True, text=True, timeout=120)
                            where.write_text(bt.stdout + bt.stderr)
                        print(f"[cli_teardown] round {rounds}: {' '.join(verb)} (pid {p.pid}) still alive "
                              f"after {HUNG_AFTER_S:g} s; stacks: {where if gdb else 'no gdb'}",
                              file=sys.stderr, flush=True)
            times.append(time.monotonic() - t0)
            rounds += 1
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)
        peer.send_signal(signal.SIGINT)
        try:
            peer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            peer.kill()
            peer.wait()
        peer_log.close()
    emit("cli_teardown.rounds", rounds, "rounds")
    emit("cli_teardown.hangs", hangs, "processes")
    if times:
        emit("cli_teardown.round_s.median", statistics.median(times), "s")
        emit("cli_teardown.round_s.max", max(times), "s")
    if hangs == 0 and args.out is None:
        shutil.rmtree(out)


if __name__ == "__main__":
    main()
