#!/usr/bin/env python3
"""Estimate errors of full and partial views (cut by the image border, occluded), per kind.

The ROS-free simulator (gaze_sim.world) at paper defaults (60 x 40 deg FoV, k = 1, no
extra noise): for each seed a table of ``--objects`` objects, fixations on a grid over
the table and on both containers, then the same fixations with one object held where a
hand carries it (over the near edge of its side's container, at hover height). Each
detection's table-plane error |estimate - truth| is sorted into full / cut (by the image
border) / occluded (by the held object) / behind_entity (a nearer entity on the table
hides part of it), the first that applies (the camera's flags), and printed as JSON
lines {"name", "value", "unit"}:

  partial.<kind>.<view>.mean_mm / .max_mm / .n      the camera's estimate (partial views:
                                                    the silhouette fit, camera.detect)
  partial.<kind>.<view>.centroid_mean_mm / _max_mm  the mask centroid instead
  partial.<kind>.<view>.residual_mean_mm / .centroid_residual_mean_mm
                      |estimate - truth - the model's cell mean|: the error the visual
                      memory is left with once the calibrated bias is taken off

These are the numbers behind the camera's silhouette fit of partial views and the
visual memory's rules for them (memory.py, "Partial views").

    tools/run python bench/partial_views_bench.py [--seeds 6] [--objects 6] [--depth-plane table|mid_height]
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import sys

import numpy as np

for _pkg in ("gaze_sim", "gaze_common"):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", _pkg))

from gaze_common.cli_types import int_in, positive_int  # noqa: E402
from gaze_common.observation_model import ObservationModel  # noqa: E402
from gaze_common.vocabulary import (  # noqa: E402
    DEFAULT_DEPTH_PLANE,
    DEPTH_PLANES,
    KIND_CONTAINER,  # noqa: E402
    condition_range,
)
from gaze_sim._bullet import pb  # noqa: E402
from gaze_sim.camera import detect  # noqa: E402
from gaze_sim.world import CONTAINER_XY, HOVER_Z, OUTLINES, TABLE_Z, TableWorld, cast_plane_z  # noqa: E402

VIEWS = ("full", "cut", "occluded", "behind_entity")


def fixations():
    grid = [(x, y, TABLE_Z) for x in (0.22, 0.30, 0.38) for y in (-0.25, -0.12, 0.0, 0.12, 0.25)]
    return grid + [(xy[0], xy[1], TABLE_Z) for xy in CONTAINER_XY.values()]


def collect(world, model, errors, held=0):
    """Errors (camera estimate, centroid) by kind and view at every fixation; ``held``: the
    entity in a hand (not counted)."""
    body_entity = world._body_entity            # noqa: SLF001 (a bench of the world's internals)
    hand = [world.entities[held].body] if held else []
    for fix in fixations():
        if not world.look_at(np.array(fix)).accepted:
            continue
        world.run_until(lambda: world.gaze_motion_done, 2.0)
        pos, rot = world.camera_pose()
        _, seg, depth = world.camera.render(world.client, pos, rot, world.table_box)
        args = (seg, body_entity, world.camera.intrinsics, pos, rot, world.conditions.lens_k1, depth)
        cast_z = cast_plane_z(world.conditions.depth_plane)
        fitted = {d.entity_id: d for d in detect(*args, occluders=hand, shapes=OUTLINES, cast_z=cast_z)[0]}
        centroid = {d.entity_id: d for d in detect(*args, occluders=hand, cast_z=cast_z)[0]}
        for eid, d in fitted.items():
            if eid == held:
                continue   # in the hand: no table entity (sim_node does not publish it)
            kind = "container" if d.kind == KIND_CONTAINER else "object"
            view = ("cut" if d.cut_by_border else "occluded" if d.occluded
                    else "behind_entity" if d.behind_entity else "full")
            truth = world.true_xyz(eid)[:2]
            mu = model.for_kind(d.kind).error_mean_cov(pos, np.array(fix), truth[None])[0][0]
            errors.setdefault((kind, view), []).append(
                [float(np.hypot(*(e - truth - b))) for b in (0.0, mu)
                 for e in (d.estimate_xy, centroid[eid].estimate_xy)])


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=positive_int, default=6)
    # at least one: each seed's first object is the one held
    ap.add_argument("--objects", type=int_in(1, condition_range("initial_objects")[1]), default=6)
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES, default=DEFAULT_DEPTH_PLANE,
                    help="the plane the camera casts onto, and its model (default %(default)s)")
    return ap.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    model = ObservationModel.load(depth_plane=a.depth_plane)
    errors = {}
    with TableWorld() as w:
        for seed in range(a.seeds):
            w.reset(seed=seed, initial_objects=a.objects, depth_plane=a.depth_plane)
            collect(w, model, errors)
            held = w.objects()[0]
            side = "right" if w.true_xyz(held.entity_id)[1] < 0 else "left"
            cxy = CONTAINER_XY[side]
            pb.resetBasePositionAndOrientation(held.body, [cxy[0] - 0.03, cxy[1], HOVER_Z - 0.03],
                                               [0, 0, 0, 1], physicsClientId=w.client)
            w.arms[side].held = held.entity_id     # as if grasped: the camera knows it is in the hand
            collect(w, model, errors, held=held.entity_id)
            w.arms[side].held = 0
    for kind in ("object", "container"):
        for view in VIEWS:
            e = np.array(errors.get((kind, view), [])).reshape(-1, 4) * 1000
            nan = float("nan")
            for stat, value, unit in (("mean_mm", e[:, 0].mean() if len(e) else nan, "mm"),
                                      ("max_mm", e[:, 0].max() if len(e) else nan, "mm"),
                                      ("centroid_mean_mm", e[:, 1].mean() if len(e) else nan, "mm"),
                                      ("centroid_max_mm", e[:, 1].max() if len(e) else nan, "mm"),
                                      ("residual_mean_mm", e[:, 2].mean() if len(e) else nan, "mm"),
                                      ("centroid_residual_mean_mm", e[:, 3].mean() if len(e) else nan, "mm"),
                                      ("n", len(e), "detections")):
                print(json.dumps({"name": f"partial.{kind}.{view}.{stat}",
                                  "value": round(float(value), 2), "unit": unit}))


if __name__ == "__main__":
    main()
