#!/usr/bin/env python3
"""Estimate errors of full and partial views (cut by the image border, occluded), per kind.

The ROS-free simulator (gaze_sim.world) at paper defaults (60 x 40 deg FoV, k = 1, no
extra noise): for each seed a table of ``--objects`` objects, fixations on a grid over
the table and on both containers, then the same fixations with one object held where a
hand carries it (over the near edge of its side's container, at hover height). Each
detection's table-plane error |estimate - truth| is sorted into full / cut (by the image
border) / occluded (by the held object: the flag the camera sets) / behind_table_entity
(bordering a nearer entity on the table: not flagged), the first that applies, and
printed as JSON lines {"name", "value", "unit"}:

  partial.<kind>.<view>.mean_mm / .max_mm / .n

These are the numbers behind visual_memory's rule for partial views (memory.py,
"Partial views") and the camera's occlusion flag (camera.detect).

    tools/run python bench/partial_views_bench.py [--seeds 6] [--objects 6]
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "gaze_sim"))

from gaze_sim._bullet import pb  # noqa: E402
from gaze_sim.camera import KIND_CONTAINER, detect  # noqa: E402
from gaze_sim.world import CONTAINER_XY, HOVER_Z, TABLE_Z, TableWorld  # noqa: E402

VIEWS = ("full", "cut", "occluded", "behind_table_entity")


def fixations():
    grid = [(x, y, TABLE_Z) for x in (0.22, 0.30, 0.38) for y in (-0.25, -0.12, 0.0, 0.12, 0.25)]
    return grid + [(xy[0], xy[1], TABLE_Z) for xy in CONTAINER_XY.values()]


def collect(world, errors, held=0):
    """Errors by kind and view at every fixation; ``held``: the entity in a hand (not counted)."""
    body_entity = world._body_entity            # noqa: SLF001 (a bench of the world's internals)
    hand = [world.entities[held].body] if held else []
    for fix in fixations():
        if not world.look_at(np.array(fix)).accepted:
            continue
        world.run_until(lambda: world.gaze_motion_done, 2.0)
        pos, rot = world.camera_pose()
        _, seg, depth = world.camera.render(world.client, pos, rot)
        args = (seg, body_entity, world.camera.intrinsics, pos, rot, world.conditions.lens_k1, depth)
        by_hand = {d.entity_id: d for d in detect(*args, occluders=hand)[0]}
        by_any = {d.entity_id: d.occluded for d in detect(*args, occluders=list(body_entity))[0]}
        for eid, d in by_hand.items():
            if eid == held:
                continue   # in the hand: no table entity (sim_node does not publish it)
            kind = "container" if d.kind == KIND_CONTAINER else "object"
            view = ("cut" if d.cut_by_border else "occluded" if d.occluded
                    else "behind_table_entity" if by_any[eid] else "full")
            err = float(np.hypot(*(d.estimate_xy - world.true_xyz(eid)[:2])))
            errors.setdefault((kind, view), []).append(err)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--objects", type=int, default=6)
    a = ap.parse_args(argv)
    errors = {}
    with TableWorld() as w:
        for seed in range(a.seeds):
            w.reset(seed=seed, initial_objects=a.objects)
            collect(w, errors)
            held = w.objects()[0]
            side = "right" if w.true_xyz(held.entity_id)[1] < 0 else "left"
            cxy = CONTAINER_XY[side]
            pb.resetBasePositionAndOrientation(held.body, [cxy[0] - 0.03, cxy[1], HOVER_Z - 0.03],
                                               [0, 0, 0, 1], physicsClientId=w.client)
            w.arms[side].held = held.entity_id     # as if grasped: the camera knows it is in the hand
            collect(w, errors, held=held.entity_id)
            w.arms[side].held = 0
    for kind in ("object", "container"):
        for view in VIEWS:
            e = np.array(errors.get((kind, view), []))
            for stat, value, unit in (("mean_mm", e.mean() * 1000 if e.size else float("nan"), "mm"),
                                      ("max_mm", e.max() * 1000 if e.size else float("nan"), "mm"),
                                      ("n", e.size, "detections")):
                print(json.dumps({"name": f"partial.{kind}.{view}.{stat}",
                                  "value": round(float(value), 2), "unit": unit}))


if __name__ == "__main__":
    main()
