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
  cpu.<proc>.<category>_s       that process's CPU s split by py-spy's samples (samples of
                                a category / all samples of the process, times its CPU s)
  cpu.all.<category>_s          the same summed over the five nodes
  cpu.sim.wall.<part>_s         the simulator's own wall split (physics, camera, held, other)

Categories (a sample goes to the first that matches, innermost frame first):
  physics       pybullet stepping (World.step)
  render        the camera's frame (Camera.render: pybullet's TinyRenderer)
  perception    the rest of gaze_sim/camera.py: detection and completion of partial views
  sim_other     the rest of the simulator's own Python (world, options, gaze, sim node)
  ser_msg       building/reading message objects and (de)serialising them: generated
                message modules, gaze_common.msgconv, rclpy publish/take
  ros_exec      rclpy's executor, timers, services, clock, graph (the rest of rclpy)
  dds           native DDS / rmw / rcl code not under one of the above
  science       the cores: visual_memory, gaze_controller, arm_executive, observation model
  other         anything else (interpreter start-up, imports, numpy outside our frames)

    tools/run python bench/trial_cpu.py [--length 300] [--seed 0] [--strategy reward]
                                        [--domain D] [--rate 97] [--keep DIR]

py-spy needs ptrace rights on the nodes (root, or kernel.yama.ptrace_scope 0). Its
own cost is not in the nodes' CPU time, but on a 2-core machine it competes with the
graph for the cores: the CPU seconds are the trustworthy figures, the wall time less so.
"""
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gaze_experiments.conditions import STRATEGIES, make_conditions
from gaze_experiments.sweep import Worker
from graph_bench import cpu_s, emit, wait_event

CATEGORIES = ("physics", "render", "perception", "sim_other", "ser_msg", "ros_exec", "dds", "science",
              "other")
SCIENCE = re.compile(r"/(visual_memory/(memory|resampling)|gaze_controller/(strategies|search)|"
                     r"arm_executive/(executive|qmdp|smdp)|gaze_common/observation_model)\.py")
SIM_OWN = re.compile(r"/gaze_sim/[a-z_]+\.py")
MSG = re.compile(r"(/msg/_[a-z0-9_]+\.py|/srv/_[a-z0-9_]+\.py|gaze_common/(msgconv|convert)\.py|"
                 r"rclpy/(publisher|serialization)\.py|convert_(from|to)_py|fastcdr|serialize|"
                 r"_take|take_(message|request|response)|__init__ \(.*/msg/)")
RCLPY = re.compile(r"/rclpy/")
NATIVE_DDS = re.compile(r"(eprosima|fastrtps|fastdds|rmw_|rcl_|rcutils|rclpy::)")


def classify(frames):
    """The category of one sample: ``frames`` from innermost to outermost, 'func (file:line)'."""
    for f in frames:
        if "World.step" in f or (" step (" in f and "/gaze_sim/world.py" in f):
            return "physics"
        if "/gaze_sim/camera.py" in f:
            return "render" if f.startswith("render ") else "perception"
        if MSG.search(f):
            return "ser_msg"
        if SCIENCE.search(f):
            return "science"
        if SIM_OWN.search(f):
            return "sim_other"
        if RCLPY.search(f):
            return "ros_exec"
    if any(NATIVE_DDS.search(f) for f in frames):
        return "dds"
    return "other"


def read_folded(path):
    """py-spy's raw output: 'frame;frame;...;leaf count' lines (outermost frame first)."""
    counts = collections.Counter()
    if not Path(path).is_file():
        return counts
    for line in Path(path).read_text(errors="replace").splitlines():
        stack, _, n = line.rpartition(" ")
        if not stack or not n.isdigit():
            continue
        counts[classify(stack.split(";")[::-1])] += int(n)
    return counts


def sim_wall_split(log):
    """The simulator's 'wall W s = physics P + camera C + held for decisions H + other O' line."""
    m = None
    for m in re.finditer(r"wall ([\d.]+) s = physics ([\d.]+) \+ camera ([\d.]+) \+ held for decisions "
                         r"([\d.]+) \+ other (-?[\d.]+)", Path(log).read_text(errors="replace")):
        pass
    if m is None:
        return None
    return dict(zip(("total", "physics", "camera", "held", "other"), map(float, m.groups())))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--length", type=float, default=300.0, help="trial length (sim s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--strategy", default="reward", choices=STRATEGIES)
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0") or 0))
    ap.add_argument("--rate", type=int, default=97, help="py-spy samples per second per process")
    ap.add_argument("--no-profile", action="store_true", help="CPU times only, no py-spy")
    ap.add_argument("--keep", help="keep the node logs and py-spy's raw profiles here")
    args = ap.parse_args(argv)
    pyspy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    logdir = args.keep or tempfile.mkdtemp(prefix="trial-cpu-")
    Path(logdir).mkdir(parents=True, exist_ok=True)
    conditions = make_conditions(seed=args.seed, strategy=args.strategy, trial_length=args.length)
    worker = Worker(0, args.domain, logdir, rtf=0.0, lockstep=True)
    spies = {}
    try:
        ready = wait_event(worker, {"ready", "busy"}, 180.0)
        if ready["ev"] == "busy":
            raise RuntimeError(f"ROS domain {args.domain}: {ready.get('reason')}; pass --domain")
        procs = {name: psutil.Process(pid) for name, pid in ready["pids"].items()}
        procs["trial_client"] = psutil.Process(worker.pid)
        if not args.no_profile:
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
        t0 = time.monotonic()
        worker.send({"op": "trial", "key": "bench", "conditions": conditions.as_dict()})
        result = wait_event(worker, {"result", "error"}, 120.0 + 20.0 * args.length)
        wall = time.monotonic() - t0
        after = {n: cpu_s(p) for n, p in procs.items()}
        for spy, _ in spies.values():
            spy.send_signal(signal.SIGINT)
        for spy, _ in spies.values():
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
            if spy.poll() is None:
                spy.kill()
                spy.wait()
        worker.stop()
    split = sim_wall_split(Path(worker.logdir) / "gaze_sim.log")
    emit("cpu.trial_wall_s", round(wall, 2), "s")
    emit("cpu.real_time_factor", round(row["sim_s"] / wall, 3), "sim s / wall s")
    total = 0.0
    all_cat = collections.Counter()
    for name in procs:
        used = after[name] - before[name]
        total += used
        emit(f"cpu.{name}.cpu_s", round(used, 2), "s")
        if name in spies:
            counts = read_folded(spies[name][1])
            n = sum(counts.values())
            for cat in CATEGORIES:
                share = used * counts.get(cat, 0) / n if n else 0.0
                all_cat[cat] += share
                emit(f"cpu.{name}.{cat}_s", round(share, 2), "s")
            emit(f"cpu.{name}.samples", n, "samples")
    emit("cpu.total_s", round(total, 2), "s")
    emit("cpu.cores", round(total / wall, 3), "cores")
    for cat in CATEGORIES:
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
