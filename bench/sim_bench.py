#!/usr/bin/env python3
"""Speed and option timing of the ROS-free simulator (gaze_sim) at paper defaults.

Runs one trial of ``--sim-time`` seconds: 60 x 40 deg FoV, both arms executing options
back to back (ground-truth targets: this measures the simulator, not a policy), one
fixation about every second with one camera frame once the gaze motion is done.
Prints one JSON line per figure on stdout; everything else goes to stderr.

    .venv/bin/python bench/sim_bench.py [--sim-time 60] [--seed 0] [--table-render mesh]
    .venv/bin/python bench/sim_bench.py --write-eye-png docs/eye_camera.png
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "gaze_sim"))

from gaze_common.cli_types import condition, positive_float  # noqa: E402
from gaze_sim.options import OPTIONS  # noqa: E402
from gaze_sim.table_fill import DEFAULT_TABLE_RENDER, TABLE_RENDERS  # noqa: E402
from gaze_sim.world import SIDES, TABLE_Z, TableWorld, TrialConditions  # noqa: E402


class ScriptedArm:
    """Pick the nearest object of its side, put it into its container, repeat."""

    def __init__(self, world: TableWorld, side: str):
        self.w, self.side, self.plan = world, side, []

    def next_option(self):
        w, side = self.w, self.side
        if not self.plan:
            held = w.held()[side]
            cont = next(e.entity_id for e in w.containers() if e.side == side)
            if held:
                self.plan = [("moveToContainer", cont), ("releaseObject", 0)]
            else:
                hand = w.grasp_point(side)[:2]
                mine = [e.entity_id for e in w.objects() if not e.held_by and e.side == side]
                if mine:
                    ent = min(mine, key=lambda i: np.hypot(*(w.true_xyz(i)[:2] - hand)))
                    self.plan = [("moveToObject", ent), ("graspObject", ent),
                                 ("moveToContainer", cont), ("releaseObject", 0), ("moveToTable", 0)]
                else:
                    self.plan = [("moveToTable", 0)]
        option, ent = self.plan.pop(0)
        target = w.true_xyz(ent) if ent else None
        res = w.start_option(side, option, target, ent)
        if not res.accepted:
            self.plan = []
            res = w.start_option(side, "moveToTable")
        return res

    def on_outcome(self, outcome):
        if not outcome.success:
            self.plan = []


def write_eye_png(path: str) -> None:
    import cv2
    with TableWorld() as w:
        w.reset(TrialConditions(seed=0, initial_objects=6))
        w.look_at([0.27, -0.20, TABLE_Z])           # right half: objects and the right container
        w.run_until(lambda: w.gaze_motion_done, 2.0)
        frame = w.capture()
        cv2.imwrite(path, cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
    print(f"wrote {path}", file=sys.stderr)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim-time", type=condition("trial_length"), default=60.0, help="trial length (sim s)")
    ap.add_argument("--seed", type=condition("seed"), default=0)
    ap.add_argument("--fixation-period", type=positive_float, default=1.0)
    ap.add_argument("--dt", type=positive_float, default=1.0 / 120.0, help="physics step (s)")
    ap.add_argument("--write-eye-png", metavar="PATH")
    ap.add_argument("--table-render", choices=TABLE_RENDERS, default=DEFAULT_TABLE_RENDER,
                    help="how the eye camera draws the table (gaze_sim.table_fill)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.write_eye_png:
        write_eye_png(args.write_eye_png)
        return 0

    t_wall0 = time.perf_counter()
    w = TableWorld(dt=args.dt, table_render=args.table_render)
    setup_s = time.perf_counter() - t_wall0
    w.reset(TrialConditions(seed=args.seed, trial_length=args.sim_time, initial_objects=6))
    rng = np.random.default_rng(args.seed)
    arms = {s: ScriptedArm(w, s) for s in SIDES}
    durations = {o: [] for o in OPTIONS}
    step_wall = cam_wall = ctl_wall = 0.0
    next_fix, want_frame = 0.0, False
    steps0 = w.steps
    while not w.trial_over:
        c0 = time.perf_counter()
        for s in SIDES:
            if not w.arm_busy(s):
                arms[s].next_option()
        if w.t >= next_fix:
            next_fix += args.fixation_period
            ents = list(w.true_positions().items())
            _, xyz = ents[int(rng.integers(len(ents)))]
            want_frame = w.look_at(xyz).accepted
        c1 = time.perf_counter()
        if want_frame and w.gaze_motion_done:
            w.capture()
            want_frame = False
        c2 = time.perf_counter()
        for ev in w.step():
            if ev.kind == "option_done":
                durations[ev.outcome.option].append(ev.outcome.duration)
                arms[ev.side].on_outcome(ev.outcome)
        c3 = time.perf_counter()
        ctl_wall += c1 - c0
        cam_wall += c2 - c1
        step_wall += c3 - c2
    total = step_wall + cam_wall + ctl_wall
    steps = w.steps - steps0
    figures = [
        ("sim.real_time_factor", w.t / total, "x"),
        ("sim.real_time_factor_no_camera", w.t / (step_wall + ctl_wall), "x"),
        ("sim.steps_per_s", steps / step_wall, "1/s"),
        ("sim.camera_frames_per_s", w.frames / cam_wall if cam_wall else 0.0, "1/s"),
        ("sim.camera_frames", w.frames, "count"),
        ("sim.setup_s", setup_s, "s"),
        ("sim.dt", w.dt, "s"),
        ("sim.correct_placements", w.score.correct, "count"),
    ]
    for o in OPTIONS:
        figures.append((f"sim.option_s.{o}", float(np.mean(durations[o])) if durations[o] else float("nan"), "s"))
        figures.append((f"sim.option_n.{o}", len(durations[o]), "count"))
    for name, value, unit in figures:
        value = float(value)
        value = round(value, 4) if np.isfinite(value) else None     # JSON has no NaN
        print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)
    print(f"score {w.score}", file=sys.stderr)
    w.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
