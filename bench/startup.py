#!/usr/bin/env python3
"""Start-up cost of the graph's processes, which the integration suite pays hundreds of times.

For each node executable (installed, as ``ros2 run`` starts it) it starts the process
``--repeat`` times on this ROS domain, measures the wall seconds from the spawn until a probe
node sees the node in the graph, then stops it with SIGINT. Also times one uncached scan of
the strategy registry (gaze_common.strategy_registry), which every node that checks a
``strategy`` parameter does at its start. Prints JSON lines {"name", "value", "unit"}:

  startup.registry_scan_s           one scan of the venv's distributions for the group
  startup.<exe>.visible_s.median    spawn to visible in the graph, median over the repeats
  startup.<exe>.visible_s.max       the same, the slowest

With ``--worker`` it measures a sweep worker instead (gaze_experiments.sweep.local.Worker:
the agent and its graph, as a sweep starts them), ``--repeat`` times per setting,
alternating the settings (the baseline's five processes on SingleThreadedExecutor, and
the composed lean graph on EventsExecutor):

  startup.worker.<setting>.ready_s.median / .max   spawn to the agent's "ready" (its domain
                                                   looked into, the graph up and matched)
  startup.worker.<setting>.stop_s.median           "quit" to the agent's exit, graph stopped

Run it loopback-only, on a domain of its own:

    ROS_DOMAIN_ID=93 unshare -n bash -c 'ip link set lo up; exec tools/run python bench/startup.py'
    ROS_DOMAIN_ID=93 unshare -n bash -c 'ip link set lo up; exec tools/run python bench/startup.py --worker'
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time

from gaze_common import strategy_registry
from gaze_common.ros_env import ensure_localhost

ROOT = os.environ["GAZE_ROOT"]
NODES = {  # exe: (package, node name, ros args)
    "sim": ("gaze_sim", "gaze_sim", ["-p", "autostart:=false"]),
    "visual_memory": ("visual_memory", "visual_memory", []),
    "gaze_arbiter": ("gaze_controller", "gaze_arbiter", []),
    "arm_executive": ("arm_executive", "right_arm_executive",
                      ["-r", "__node:=right_arm_executive", "-p", "arm:=right"]),
}


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit}), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--worker", action="store_true", help="time a sweep worker's start and stop instead")
    ap.add_argument("--domain-base", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "93") or 93),
                    help="--worker: the workers' ROS domain")
    args = ap.parse_args()
    if args.worker:
        return workers(args.repeat, args.domain_base)

    t = time.perf_counter()
    strategy_registry._entries.cache_clear()
    strategy_registry.names()
    emit("startup.registry_scan_s", time.perf_counter() - t, "s")

    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    probe = rclpy.create_node(f"_startup_probe_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    try:
        for exe, (package, node_name, ros_args) in NODES.items():
            times = []
            for _ in range(args.repeat):
                cmd = [os.path.join(ROOT, "install", "lib", package, exe), "--ros-args", *ros_args]
                t0 = time.monotonic()
                proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                try:
                    while node_name not in {n for n, _ in probe.get_node_names_and_namespaces()}:
                        if proc.poll() is not None or time.monotonic() - t0 > 60:
                            sys.exit(f"{exe} exited ({proc.returncode}) or was not seen within 60 s")
                        executor.spin_once(timeout_sec=0.005)
                    times.append(time.monotonic() - t0)
                finally:
                    proc.send_signal(signal.SIGINT)
                    proc.wait(timeout=30)
                # the next start must not be seen early by the stale graph entry
                while node_name in {n for n, _ in probe.get_node_names_and_namespaces()}:
                    executor.spin_once(timeout_sec=0.01)
            emit(f"startup.{exe}.visible_s.median", statistics.median(times), "s")
            emit(f"startup.{exe}.visible_s.max", max(times), "s")
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown()


def workers(repeat, domain):
    import select
    import tempfile

    from gaze_experiments.sweep.graph_options import GraphOptions
    from gaze_experiments.sweep.local import Worker
    settings = {"baseline": GraphOptions(),
                "composed_events_lean": GraphOptions(executor="events", compose=True, lean=True)}
    ready = {k: [] for k in settings}
    stop = {k: [] for k in settings}
    with tempfile.TemporaryDirectory(prefix="startup-worker-") as logdir:
        for i in range(repeat):
            for name, options in settings.items():
                t0 = time.monotonic()
                w = Worker(i, domain, logdir, 0.0, True, options=options)
                try:
                    while not w.ready:
                        if w.dead or time.monotonic() - t0 > 120:
                            sys.exit(f"worker of {name} not ready ({w.dead}); see {logdir}")
                        select.select([w], [], [], 0.5)
                        for ev in w.read_events():
                            if ev.get("ev") == "ready":
                                w.ready = True
                            elif ev.get("ev") == "busy":
                                sys.exit(f"domain {domain} is busy: {ev.get('reason')}")
                    ready[name].append(time.monotonic() - t0)
                finally:
                    t1 = time.monotonic()
                    w.stop()
                    stop[name].append(time.monotonic() - t1)
    for name in settings:
        emit(f"startup.worker.{name}.ready_s.median", statistics.median(ready[name]), "s")
        emit(f"startup.worker.{name}.ready_s.max", max(ready[name]), "s")
        emit(f"startup.worker.{name}.stop_s.median", statistics.median(stop[name]), "s")


if __name__ == "__main__":
    main()
