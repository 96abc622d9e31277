#!/usr/bin/env python3
"""Where a trial's CPU goes: one lockstep trial of the five node processes, profiled.

Starts one sweep worker (gaze_sim, visual_memory, gaze_arbiter, two arm executives,
each its own process, plus the worker's trial client) on a ROS domain of its own,
attaches py-spy (sampling profiler, native frames included) to every node, runs one
trial at the paper's default conditions (threshold 1 cm, k 1, FoV 60x40, 300 s,
rtf 0) and prints JSON lines {"name", "value", "unit"} on stdout:

  cpu.<proc>.cpu_s              CPU time of that process over the trial (user + system,
                                /proc via psutil), for the five nodes and the trial client
  cpu.total_s, cpu.trial_wall_s, cpu.cores (total CPU s / trial wall s)
  cpu.<proc>.thread.<t>_s       its CPU s per thread (/proc): main (Python: rclpy, the node),
                                dds.ev / dds.shm / dds.udp / ... (Fast DDS's own threads)
  cpu.<proc>.<category>_s       the main thread's CPU s split by py-spy's active samples
                                (samples of a category / active samples, times that CPU s;
                                a sample blocked in a wait is idle and left out)
  cpu.all.<category>_s          the same summed over the five nodes (and dds_threads)
  cpu.sim.wall.<part>_s         the simulator's own wall split (physics, camera, held, other)

Categories (a sample goes to the first that matches, innermost frame first):
  physics       all under World.step (pybullet's stepping, the scripted arms and gaze)
  render        the camera's frame (Camera.render: pybullet's TinyRenderer)
  perception    the perception package (perception.core: segmentation, detection, completion of
                partial views) and the rest of gaze_sim/camera.py
  sim_other     the rest of the simulator's own Python (world, options, gaze, sim node)
  ser_msg       building/reading message objects and (de)serialising them: generated
                message modules, ros2lite.msgconv, rclpy publish/take
  ros_exec      rclpy's executor, timers, services, clock, graph (the rest of rclpy)
  dds           native DDS / rmw / rcl code on the main thread (writing, taking, waking)
  science       the cores: visual_memory, gaze_controller, arm_executive, observation model
  other         anything else (interpreter start-up, imports, numpy outside our frames)

    tools/run python bench/trial_cpu.py [--length 300] [--seed 0] [--strategy reward]
                                        [--domain D] [--rate 97] [--keep DIR]
                                        [--no-profile | --split-from DIR] [--executor single|events]
                                        [--compose] [--lean] [--params-file FILE]

py-spy needs ptrace rights on the nodes (root, or kernel.yama.ptrace_scope 0). Its
stops (it pauses a process for each sample) inflate the CPU time of the threads it
does not sample (three times the Fast DDS threads' in one run, and idle threads woke),
so the trustworthy figures come from two runs: one with py-spy kept (--keep DIR), then
one without it that splits its own main-thread CPU by those profiles (--split-from DIR).
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import collections
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

from gaze_common import strategy_registry
from gaze_common.cli_types import condition, positive_int
from gaze_common.vocabulary import EXECUTORS
from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import HOLD_TIMEOUT, Worker
from gaze_experiments.sweep.cli import domain_id, graph_options
from graph_bench import cpu_s, emit, wait_event

CATEGORIES = ("physics", "render", "perception", "sim_other", "ser_msg", "ros_exec", "dds", "science",
              "other")
# A sample whose stack is blocked in one of these is idle (py-spy counts a thread waiting
# in native code as active).
IDLE = re.compile(r"^(pthread_cond_(timed)?wait|epoll_wait|__?poll|select|__select|nanosleep|"
                  r"clock_nanosleep|sem_(timed)?wait|lock_PyThread_acquire_lock|"
                  r"eprosima::fastdds::dds::detail::WaitSetImpl::wait) ")
SCIENCE = re.compile(r"\((visual_memory/(memory|resampling)|gaze_controller/(strategies/[a-z_]+|search)|"
                     r"arm_executive/(executive|qmdp|smdp)|gaze_common/observation_model)\.py:")
SIM_OWN = re.compile(r"\(gaze_sim/[a-z_]+\.py:")
MSG = re.compile(r"(/msg/_[a-z0-9_]+\.py:|/srv/_[a-z0-9_]+\.py:|\((ros2lite/msgconv|gaze_common/convert)\.py:|"
                 r"\(rclpy/(publisher|serialization)\.py:|__convert_(from|to)_py|convert_(from|to)_py|"
                 r"_take_subscription|fastcdr|serialize)")
RCLPY = re.compile(r"\(rclpy/")
NATIVE_DDS = re.compile(r"(eprosima|fastrtps|fastdds|rmw_|rcl_|rcutils)")


def is_idle(frames):
    return any(IDLE.match(f) for f in frames[:6])


def classify(frames):
    """The category of one active sample: ``frames`` from innermost to outermost, as py-spy
    names them: 'function (file:line)' for Python, 'symbol (library)' for native code."""
    # The simulator's parts as its own wall split counts them: all under World.step is
    # physics (bullet and the scripted arms and gaze), under EyeCamera.render the frame.
    for f in frames:
        if f.startswith(("TableWorld.step ", "pybullet_stepSimulation ")):
            return "physics"
        if f.startswith(("EyeCamera.render ", "pybullet_getCameraImage ")):
            return "render"
    for f in frames:
        if "(gaze_sim/camera.py:" in f or "(perception/" in f:
            return "perception"
        if MSG.search(f):
            return "ser_msg"
        if NATIVE_DDS.search(f):
            return "dds"
        if SCIENCE.search(f):
            return "science"
        if SIM_OWN.search(f):
            return "sim_other"
        if RCLPY.search(f):
            return "ros_exec"
    return "other"


def thread_cpu(proc):
    """CPU s per thread name of ``proc`` (the main thread as 'main'), from /proc."""
    out = collections.Counter()
    tick = os.sysconf("SC_CLK_TCK")
    for tid in os.listdir(f"/proc/{proc.pid}/task"):
        try:
            name = Path(f"/proc/{proc.pid}/task/{tid}/comm").read_text().strip()
            fields = Path(f"/proc/{proc.pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        # Fast DDS names its threads dds.<kind>.<n>: events, shared-memory and UDP receivers.
        key = "main" if int(tid) == proc.pid else (".".join(name.split(".")[:2]) if name.startswith("dds.")
                                                   else "other_threads")
        out[key] += (int(fields[11]) + int(fields[12])) / tick
    return out


def read_folded(path):
    """Samples per category (and 'idle') of py-spy's raw output: 'frame;...;leaf count' lines."""
    counts = collections.Counter()
    if not Path(path).is_file():
        return counts
    for line in Path(path).read_text(errors="replace").splitlines():
        stack, _, n = line.rpartition(" ")
        if not stack or not n.isdigit():
            continue
        frames = stack.split(";")[::-1]
        counts["idle" if is_idle(frames) else classify(frames)] += int(n)
    return counts


def sim_wall_split(log):
    """The simulator's 'wall W s = physics P + camera C + held for decisions H + other O' line."""
    found = re.findall(r"wall ([\d.]+) s = physics ([\d.]+) \+ camera ([\d.]+) \+ held for decisions "
                       r"([\d.]+) \+ other (-?[\d.]+)", Path(log).read_text(errors="replace"))
    m = found[-1] if found else None
    if m is None:
        return None
    return dict(zip(("total", "physics", "camera", "held", "other"), map(float, m)))


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--length", type=condition("trial_length"), default=300.0, help="trial length (sim s)")
    ap.add_argument("--seed", type=condition("seed"), default=0)
    ap.add_argument("--strategy", default="reward", choices=strategy_registry.values())
    ap.add_argument("--domain", type=domain_id, default=int(os.environ.get("ROS_DOMAIN_ID", "0") or 0))
    ap.add_argument("--rate", type=positive_int, default=97, help="py-spy samples per second per process")
    ap.add_argument("--no-profile", action="store_true", help="CPU times only, no py-spy")
    ap.add_argument("--split-from", help="no py-spy: split each main thread's CPU time by the "
                                         "py-spy profiles an earlier run kept in this folder (--keep): "
                                         "py-spy's stops inflate the threads' CPU times it measures")
    ap.add_argument("--keep", help="keep the node logs and py-spy's raw profiles here")
    ap.add_argument("--executor", choices=EXECUTORS, default="single",
                    help="the nodes' rclpy executor (the sweep's --executor)")
    ap.add_argument("--compose", action="store_true",
                    help="the five nodes in one process (the sweep's --compose)")
    ap.add_argument("--lean", action="store_true",
                    help="only what the graph's nodes read is published (the sweep's --lean)")
    ap.add_argument("--params-file", action="append", default=[], metavar="FILE",
                    help="a ROS parameter file every node gets after its own (the sweep's --params-file), "
                         "e.g. /gaze_sim: ros__parameters: table_render: plane")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    pyspy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    logdir = args.keep or tempfile.mkdtemp(prefix="trial-cpu-")
    Path(logdir).mkdir(parents=True, exist_ok=True)
    conditions = make_conditions(seed=args.seed, strategy=args.strategy, trial_length=args.length)
    # The sweep's hold timeout: py-spy's stops must not release a lockstep hold.
    worker = Worker(0, args.domain, logdir, rtf=0.0, lockstep=True, hold_timeout=HOLD_TIMEOUT,
                    options=graph_options(args))
    spies = {}
    try:
        ready = wait_event(worker, {"ready", "busy"}, 180.0)
        if ready["ev"] == "busy":
            raise RuntimeError(f"ROS domain {args.domain}: {ready.get('reason')}; pass --domain")
        procs = {name: psutil.Process(pid) for name, pid in ready["pids"].items()}
        procs["trial_client"] = psutil.Process(worker.pid)
        if args.split_from:
            spies = {name: (None, Path(args.split_from) / f"{name}.folded") for name in procs
                     if name != "trial_client"}
        elif not args.no_profile:
            for name, p in procs.items():
                if name == "trial_client":
                    continue
                out = Path(logdir) / f"{name}.folded"
                spies[name] = (subprocess.Popen(
                    [pyspy, "record", "--pid", str(p.pid), "--rate", str(args.rate), "--native",
                     "--format", "raw", "--output", str(out)],
                    stdout=subprocess.DEVNULL, stderr=open(Path(logdir) / f"{name}.py-spy.log", "wb")), out)
            time.sleep(2.0)             # py-spy attached before the trial starts
        before = {n: cpu_s(p) for n, p in procs.items()}
        threads_before = {n: thread_cpu(p) for n, p in procs.items()}
        t0 = time.monotonic()
        worker.send({"op": "trial", "key": "bench", "conditions": conditions.as_dict()})
        result = wait_event(worker, {"result", "error"}, 120.0 + 20.0 * args.length)
        wall = time.monotonic() - t0
        after = {n: cpu_s(p) for n, p in procs.items()}
        threads = {n: thread_cpu(p) for n, p in procs.items()}
        for n in threads:
            threads[n].subtract(threads_before[n])
        for spy, _ in spies.values():
            if spy is not None:
                spy.send_signal(signal.SIGINT)
        for spy, _ in spies.values():
            if spy is None:
                continue
            try:
                spy.wait(timeout=30)
            except subprocess.TimeoutExpired:
                spy.kill()
                spy.wait()
        if result["ev"] == "error":
            raise RuntimeError(f"the trial failed: {result.get('reason')}")
        row = result["row"]
    finally:
        for spy, _ in spies.values():
            if spy is not None and spy.poll() is None:
                spy.kill()
                spy.wait()
        worker.stop()
    split = sim_wall_split(Path(worker.logdir) / ("graph.log" if args.compose else "gaze_sim.log"))
    emit("cpu.trial_wall_s", round(wall, 2), "s")
    emit("cpu.real_time_factor", round(row["sim_s"] / wall, 3), "sim s / wall s")
    total = 0.0
    all_cat = collections.Counter()
    for name in procs:
        used = after[name] - before[name]
        total += used
        emit(f"cpu.{name}.cpu_s", round(used, 2), "s")
        for key, v in sorted(threads[name].items()):
            emit(f"cpu.{name}.thread.{key}_s", round(v, 2), "s")
        if name in spies:
            # py-spy samples the Python (main) thread; its active samples split that
            # thread's CPU time, the DDS threads' time is their own.
            counts = read_folded(spies[name][1])
            active = sum(v for k, v in counts.items() if k != "idle")
            main_s = threads[name].get("main", 0.0)
            for cat in CATEGORIES:
                share = main_s * counts.get(cat, 0) / active if active else 0.0
                all_cat[cat] += share
                emit(f"cpu.{name}.{cat}_s", round(share, 2), "s")
            dds_threads = sum(v for k, v in threads[name].items() if k.startswith("dds."))
            all_cat["dds_threads"] += dds_threads
            emit(f"cpu.{name}.samples_active", active, "samples")
            emit(f"cpu.{name}.samples_idle", counts.get("idle", 0), "samples")
    emit("cpu.total_s", round(total, 2), "s")
    emit("cpu.cores", round(total / wall, 3), "cores")
    for cat in (*CATEGORIES, "dds_threads"):
        emit(f"cpu.all.{cat}_s", round(all_cat[cat], 2), "s")
    if split:
        for part, v in split.items():
            emit(f"cpu.sim.wall.{part}_s", v, "s")
    print(f"[trial_cpu] {row['sim_s']:g} sim s in {wall:.1f} s wall; {row['fixations']} fixations, "
          f"{row['options_executed']} options, {row['placed_correct']} placed; logs in {logdir}"
          + ("" if args.keep else " (removed)"), file=sys.stderr)
    if not args.keep:
        shutil.rmtree(logdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
