#!/usr/bin/env python3
"""Time to discover every object of a scene: the map search against the raster, per FoV.

Built on the real world core without ROS: the simulator's TableWorld (pybullet, the eye
camera, the gaze controller), the visual memory's VisualMemory, and the arbiter's two
searches exactly as the arbiter node builds them (gaze_controller: TableSearch for
``raster``, DiscoveryMap + MapSearch for ``map``, both through
``GazeStrategy.search_decision``). Without ROS, because the question is the search
alone: the same scenes, the same camera and memory, no arm moving and no DDS or
scheduling in the way, so every run of a seed is the same and a few hundred fixations
take seconds; what the search does to the task score is the sweep's question (docs/results/search.md).

Fixed scenes: a world reset with ``--objects`` objects (seed s for scene s, the world's
own spawn rules) and no further spawns, so "all objects" is a fixed set; the map's prior
is told the same (no periodic spawn). From the reset pose (the table centre, as a trial
starts) the eye fixates what the search says, waits for the motion to end, captures,
and the frame goes into the memory and the map; an object counts as discovered once the
memory holds it. The time is sim time at the frame that completes the set; a scene not
complete after ``--limit`` s counts ``--limit`` (and shows in ``.incomplete``).
Spawning scenes (the situation of an idle arm in a trial): the same seeds, no object at
the start, one new object every ``--spawn-period`` s for ``--spawn-length`` s and half a
period more to find the last one (the map's prior knows the period); the latency is the
time from an object's appearance to its discovery. Both arms are idle (nothing is
known) and price a find by their learnt Q-tables, as in a trial.

Printed as JSON lines {"name", "value", "unit"}, ``<m>`` = raster | map, ``<fov>`` =
60x40 | 25x20:

  search.<m>.<fov>.time_to_all_s          mean over the scenes (s of sim time)
  search.<m>.<fov>.time_to_all_s.median   / .max
  search.<m>.<fov>.fixations_to_all       mean fixations until the last object was seen
  search.<m>.<fov>.incomplete             scenes with an object still unseen at --limit
  search.<m>.<fov>.scenes                 scenes run
  search.<m>.<fov>.spawn_latency_s        spawning scenes: mean s from appearance to discovery
                                          (an object never found counts until the scene's end)
  search.<m>.<fov>.spawn_latency_s.max    / .spawn_unfound (objects never found) / .spawned

    tools/run python bench/search_bench.py [--scenes 6] [--objects 4] [--limit 120]
                                           [--spawn-period 15] [--spawn-length 120]
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
for pkg in ("gaze_sim", "visual_memory", "gaze_common", "gaze_controller", "arm_executive"):
    sys.path.insert(0, os.path.join(HERE, "..", "src", pkg))

from arm_executive import smdp  # noqa: E402
from arm_executive.executive import ArmExecutiveCore, default_policy_path  # noqa: E402
from arm_executive.qlearning import QTable  # noqa: E402
from gaze_common.cli_types import int_in, nonnegative_float, positive_float, positive_int  # noqa: E402
from gaze_common.observation_model import ObservationModel  # noqa: E402
from gaze_common.vocabulary import KIND_OBJECT, condition_range  # noqa: E402
from gaze_controller.discovery import DiscoveryMap, MapSearch, SpawnPrior  # noqa: E402
from gaze_controller.search import TableGeometry, TableSearch, make_in_view  # noqa: E402
from gaze_controller.strategies import ArmStatus, GazeContext, RewardBasedStrategy  # noqa: E402
from gaze_sim.world import OBJECT_HEIGHT, SPAWN_ABS_Y, SPAWN_X, TABLE_X, TABLE_Y, TABLE_Z, TableWorld  # noqa: E402
from visual_memory.memory import VisualMemory  # noqa: E402

FOVS = ((60.0, 40.0), (25.0, 20.0))
METHODS = ("raster", "map")
TABLE = TableGeometry(((TABLE_X[0] + TABLE_X[1]) / 2, (TABLE_Y[0] + TABLE_Y[1]) / 2),
                      (TABLE_X[1] - TABLE_X[0], TABLE_Y[1] - TABLE_Y[0]), TABLE_Z)
NO_SPAWN_S = 1e6


def idle_arms():
    """Both arms as a trial starts: outsideTable, hand empty, nothing known (terminal)."""
    s = smdp.encode(smdp.OUTSIDE_TABLE, smdp.HAND_EMPTY, smdp.TABLE_EMPTY)
    arms = []
    for side in ("right", "left"):
        core = ArmExecutiveCore(side, QTable.load(default_policy_path(side)))
        arms.append(ArmStatus(side, s, np.full(5, np.nan), [0] * 5, object_value=core.object_value(s)))
    return arms


def run_scene(world, model, method, fov, seed, n_objects, limit, arms, spawn_period=NO_SPAWN_S):
    """Search one scene until ``limit`` s or, without spawns, until every object is known.

    Returns ({object id: (appeared at, discovered at or None)}, fixations, sim s at the end).
    """
    world.reset(seed=seed, initial_objects=n_objects, fov_horizontal=math.radians(fov[0]),
                fov_vertical=math.radians(fov[1]), spawn_period=spawn_period)
    memory = VisualMemory(model, seed=seed)
    cam0, _ = world.camera_pose()
    if method == "raster":
        search, dmap = TableSearch(TABLE, make_in_view(cam0, *fov, table_z=TABLE_Z)), None
    else:
        prior = SpawnPrior(SPAWN_X, SPAWN_ABS_Y, period_s=spawn_period)
        dmap = DiscoveryMap(TABLE, prior, plane_z=TABLE_Z + OBJECT_HEIGHT / 2, fov_deg=fov)
        dmap.reset(n_objects, 0.0)
        search = MapSearch(dmap)
        search.set_camera(cam0)
    strategy = RewardBasedStrategy(search=search, seed=seed)
    found, fixations = {}, 0
    while True:
        frame = world.capture()
        fix = frame.fixation_point
        memory.observe(world.t, frame.camera_position, fix,
                       [(d.entity_id, d.kind, d.estimate_xy, d.cut_by_border, d.occluded)
                        for d in frame.detections])
        if dmap is not None:
            dmap.observe(frame.camera_position, fix, world.t, known_objects=len(found))
        for e in memory.ids():
            if memory.entity(e).kind == KIND_OBJECT and e not in found:
                found[e] = world.t
        appeared = {ev.entity_id: ev.t for ev in world.events if ev.kind == "spawn"}
        if world.t >= limit or (spawn_period >= NO_SPAWN_S and set(appeared) <= set(found)):
            return {e: (t0, found.get(e)) for e, t0 in appeared.items()}, fixations, world.t
        context = GazeContext(beliefs=[], arms=arms, camera_xyz=frame.camera_position,
                              fixation_xyz=fix, table_z=TABLE_Z)
        target = strategy.search_decision(context).fixation_xyz
        fixations += 1
        if not world.look_at(np.asarray(target, dtype=float)).accepted:
            # as the arbiter does: a refused point is never asked for again (map), and the
            # eye looks at the table centre instead
            if dmap is not None:
                search.unreachable(target)
            world.look_at(np.array([TABLE.centre_xy[0], TABLE.centre_xy[1], TABLE_Z]))
        world.run_until(lambda: world.gaze_motion_done, 3.0)
        if dmap is not None:
            dmap.advance(world.t, known_objects=len(found))


def fixed_scene_figures(results, limit):
    """time_to_all figures of fixed scenes (run_scene results without spawns)."""
    times, fixes, incomplete = [], [], 0
    for objs, n_fix, _t_end in results:
        done = all(t is not None for _, t in objs.values())
        incomplete += not done
        times.append(max(t for _, t in objs.values()) if done else limit)
        fixes.append(n_fix)
    t = np.array(times)
    return [(".time_to_all_s", t.mean(), "s"), (".time_to_all_s.median", np.median(t), "s"),
            (".time_to_all_s.max", t.max(), "s"), (".fixations_to_all", np.mean(fixes), "fixations"),
            (".incomplete", incomplete, "scenes"), (".scenes", len(results), "scenes")]


def spawn_figures(results):
    """Latency from an object's appearance to its discovery (unfound: to the end, counted)."""
    lat, unfound = [], 0
    for objs, _, t_end in results:
        for t0, t in objs.values():
            lat.append((t if t is not None else t_end) - t0)
            unfound += t is None
    lat = np.array(lat)
    return [(".spawn_latency_s", lat.mean(), "s"), (".spawn_latency_s.max", lat.max(), "s"),
            (".spawn_unfound", unfound, "objects"), (".spawned", len(lat), "objects")]


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=positive_int, default=6, help="scenes (seeds 0..N-1)")
    # at least one: a fixed scene of none has no time to find them all
    ap.add_argument("--objects", type=int_in(1, condition_range("initial_objects")[1]), default=4)
    ap.add_argument("--limit", type=positive_float, default=120.0, help="sim s before a scene counts as incomplete")
    ap.add_argument("--spawn-period", type=nonnegative_float, default=15.0,
                    help="the spawning scenes: a new object every so many sim s (0: none)")
    ap.add_argument("--spawn-length", type=positive_float, default=120.0,
                    help="sim s of spawning; the scene runs half a period more, so the last one can be found")
    return ap.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    model = ObservationModel.load()
    arms = idle_arms()
    rows = []
    with TableWorld() as world:
        for fov in FOVS:
            label = f"{fov[0]:g}x{fov[1]:g}"
            for method in METHODS:
                p = f"search.{method}.{label}"
                res = [run_scene(world, model, method, fov, s, a.objects, a.limit, arms)
                       for s in range(a.scenes)]
                rows += [(p + n, v, u) for n, v, u in fixed_scene_figures(res, a.limit)]
                if a.spawn_period > 0:
                    end = a.spawn_length + a.spawn_period / 2
                    res = [run_scene(world, model, method, fov, s, 0, end, arms, a.spawn_period)
                           for s in range(a.scenes)]
                    rows += [(p + n, v, u) for n, v, u in spawn_figures(res)]
    for name, value, unit in rows:
        print(json.dumps({"name": name, "value": round(float(value), 3), "unit": unit}))


if __name__ == "__main__":
    main()
