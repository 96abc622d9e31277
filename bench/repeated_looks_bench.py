#!/usr/bin/env python3
"""Belief error after repeated looks from one pose and from many poses, per kind, at k = 1.

At k = 1 the simulator adds no noise to the table-plane estimate: its error is the
rendering error, a deterministic function of the camera pose and the entity's place.
The visual memory's observation model treats successive errors as independent draws of
the cell's Gaussian (paper Sec. 2.2), so N looks from one pose shrink the belief by
about sqrt(N) around one biased point, while looks from many poses average the biases.
The model's cell means correct the bias only as far as they fit the entity's shape:
this bench measures it on the ROS-free simulator (gaze_sim.world) and the memory core
(visual_memory.memory) at the paper's defaults (60 x 40 deg FoV, default lens), for
objects and for the two containers:

* ``same_pose``: the eye fixates the entity's true centre ``--looks`` times;
* ``many_poses``: ``--looks`` fixations at uniform random points of the entity's half of
  the table, keeping only frames that see it whole.

Each entity's detections alone go into a fresh memory (500 particles, looks 0.3 s apart:
no diffusion). ``--model PATH`` compares another model file (e.g. one without the
containers' own calibration, from git history). Printed as JSON lines
{"name", "value", "unit"}:

  looks.repeat_max_diff_mm                 largest difference between two frames of one pose
  looks.<kind>.<mode>.err_mean_mm / .err_median_mm / .err_max_mm
                                           |belief mean - truth| after the last look
  looks.<kind>.<mode>.within_5mm / .within_10mm   share of entities within a 0.5 / 1.0 cm target
  looks.<kind>.<mode>.belief_sd_mm         mean sqrt(trace(cov) / 2) of the beliefs
  looks.<kind>.<mode>.n                    entities

    tools/run python bench/repeated_looks_bench.py [--seeds 6] [--objects 4] [--looks 10] [--model PATH]
                                                   [--depth-plane table|mid_height]
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
for pkg in ("gaze_sim", "visual_memory", "gaze_common"):
    sys.path.insert(0, os.path.join(HERE, "..", "src", pkg))

from gaze_common.cli_types import condition, positive_int  # noqa: E402
from gaze_common.observation_model import ObservationModel  # noqa: E402
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, DEPTH_PLANES, KIND_CONTAINER, KIND_OBJECT  # noqa: E402
from gaze_sim.world import TABLE_X, TABLE_Z, TableWorld  # noqa: E402
from visual_memory.memory import VisualMemory  # noqa: E402

MODES = ("same_pose", "many_poses")
KINDS = {KIND_OBJECT: "object", KIND_CONTAINER: "container"}


def look(world, point):
    """Fixate ``point``; the frame's (camera position, fixation, detections), or None."""
    if not world.look_at(np.array(point, dtype=float)).accepted:
        return None
    world.run_until(lambda: world.gaze_motion_done, 2.0)
    frame = world.capture()
    return frame.camera_position, frame.fixation_point, frame.detections


def belief_after(model, frames, eid, seed):
    mem = VisualMemory(model, n_particles=500, seed=seed)
    for i, (cam, fix, d) in enumerate(frames):
        mem.observe(0.3 * i, cam, fix, [(d.entity_id, d.kind, d.estimate_xy, d.cut_by_border, d.occluded)])
    return mem.summary(eid)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=positive_int, default=6)
    ap.add_argument("--objects", type=condition("initial_objects"), default=4)
    ap.add_argument("--looks", type=positive_int, default=10)
    ap.add_argument("--model", default=None, help="observation model file (default: the plane's shipped one)")
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES, default=DEFAULT_DEPTH_PLANE,
                    help="the plane the camera casts onto (default %(default)s)")
    return ap.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    model = ObservationModel.load(a.model, depth_plane=None if a.model else a.depth_plane)
    if model.depth_plane not in (None, a.depth_plane):
        print(f"repeated_looks_bench: error: {a.model} is a model of the {model.depth_plane} plane, "
              f"not {a.depth_plane}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(0)
    out = {(kind, m): {"err": [], "sd": []} for kind in KINDS.values() for m in MODES}
    repeat_diff = 0.0
    with TableWorld() as w:
        for seed in range(a.seeds):
            w.reset(seed=seed, initial_objects=a.objects, depth_plane=a.depth_plane)
            for ent in w.objects() + w.containers():
                eid, kind = ent.entity_id, KINDS[ent.kind]
                truth = np.asarray(w.true_xyz(eid), dtype=float)
                frames = {m: [] for m in MODES}
                for _ in range(a.looks):
                    r = look(w, [truth[0], truth[1], TABLE_Z])
                    d = r and next((x for x in r[2] if x.entity_id == eid), None)
                    if d is not None and not d.cut_by_border and not d.occluded:
                        frames["same_pose"].append((r[0], r[1], d))
                # any side effect of moving the eye away and back shows here as a difference
                est = [f[2].estimate_xy for f in frames["same_pose"]]
                if len(est) > 1:
                    repeat_diff = max(repeat_diff, float(np.max(np.ptp(np.array(est), axis=0))))
                tries = 0
                while len(frames["many_poses"]) < a.looks and tries < 20 * a.looks:
                    tries += 1
                    y = rng.uniform(0.0, 0.35) * np.sign(truth[1])
                    r = look(w, [rng.uniform(*TABLE_X), y, TABLE_Z])
                    d = r and next((x for x in r[2] if x.entity_id == eid), None)
                    if d is not None and not d.cut_by_border and not d.occluded:
                        frames["many_poses"].append((r[0], r[1], d))
                for m in MODES:
                    if len(frames[m]) < a.looks:
                        continue
                    s = belief_after(model, frames[m], eid, seed)
                    out[kind, m]["err"].append(float(np.hypot(*(s.mean - truth[:2]))))
                    out[kind, m]["sd"].append(float(np.sqrt(np.trace(s.cov) / 2)))
    rows = [("looks.repeat_max_diff_mm", repeat_diff * 1000, "mm")]
    for (kind, m), got in out.items():
        e = np.array(got["err"])
        if not e.size:
            continue
        rows += [(f"looks.{kind}.{m}.err_mean_mm", e.mean() * 1000, "mm"),
                 (f"looks.{kind}.{m}.err_median_mm", np.median(e) * 1000, "mm"),
                 (f"looks.{kind}.{m}.err_max_mm", e.max() * 1000, "mm"),
                 (f"looks.{kind}.{m}.within_5mm", np.mean(e <= 0.005), "fraction"),
                 (f"looks.{kind}.{m}.within_10mm", np.mean(e <= 0.010), "fraction"),
                 (f"looks.{kind}.{m}.belief_sd_mm", np.mean(got["sd"]) * 1000, "mm"),
                 (f"looks.{kind}.{m}.n", e.size, "entities")]
    for name, value, unit in rows:
        print(json.dumps({"name": name, "value": round(float(value), 3), "unit": unit}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
