#!/usr/bin/env python3
"""The colour segmenter against the labels segmenter on fresh fixations of the simulator.

Per seed, a 300 s stretch of the task world (gaze_sim.world, the paper's conditions:
60 x 40 deg, k = 1, the table plane; objects spawn as in a trial): each arm carries
its side's objects to its container with the true positions (moveToObject,
graspObject, moveToContainer, releaseObject, moveToTable: held objects pass over the
containers), while the gaze fixates a new point every ``--every`` s of sim time (an
entity's true centre plus a few centimetres, or a point of the table, at random). At
every fixation both segmenters see the same frame: the labels segmenter (the
simulator's mask: the truth of which entity is where) and the colour segmenter (the
RGB image, the hands' grasp points, its own association; no memory runs: a grasped
object's track is the robot's (the colour id the object was last seen under, as the
executive asks for it) and is retired when the hand lets the object go into a
container, as the memory removes a placed entity). A colour detection matches
the labels detection of its kind with the nearest image centroid within 5 px (each
used once). Prints JSON lines {"name", "value", "unit"} on stdout:

  colour.recall.full / .all          matched labels detections / labels detections
                                     (full: neither cut, occluded nor behind, >= 12 px)
  colour.precision.all               matched colour detections / colour detections
  colour.centroid_px.full_mean / .all_mean / .all_p95   |colour - labels| image centroid
  colour.estimate_mm.full_mean / .all_mean / .all_p95   |colour - labels| table estimate
  colour.identity_switches_per_trial a true entity matched under another colour id than the last time
  colour.ghosts_per_trial            colour entities that are no true entity's usual id (its most frequent)
  colour.frames                      frames compared

The seeds (default 4000-4005) are none the observation model was calibrated on.

    tools/run python bench/colour_bench.py [--seeds 4000,4001,...] [--length 300] [--every 1.0]
                                           [--table-render mesh]
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import sys
from collections import Counter

import numpy as np
from scipy.optimize import linear_sum_assignment

from gaze_common.observation_model import ObservationModel
from gaze_common.vocabulary import KIND_OBJECT, SIDES
from gaze_sim.table_fill import DEFAULT_TABLE_RENDER, TABLE_RENDERS
from gaze_sim.world import GRASP_Z, PLANE_Z, TABLE_Z, TableWorld
from perception.core import Frame, Perception, table_detections

MATCH_PX = 5.0
#: a held object's centre below the hand's grasp point (the grasp holds it that far below its top)
GRASP_DROP = np.array([0.0, 0.0, GRASP_Z - PLANE_Z[KIND_OBJECT]])
PLAN = ("moveToObject", "graspObject", "moveToContainer", "releaseObject", "moveToTable")


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def full(d):
    return not (d.cut_by_border or d.occluded or d.behind_entity) and d.pixel_count >= 12


def match(truth, found):
    """[(i_truth, j_found)] by image centroid within MATCH_PX, kinds equal, jointly."""
    if not truth or not found:
        return []
    cost = np.full((len(truth), len(found)), 1e6)
    for i, a in enumerate(truth):
        for j, b in enumerate(found):
            if a.kind == b.kind:
                px = np.hypot(a.centroid_px[0] - b.centroid_px[0], a.centroid_px[1] - b.centroid_px[1])
                if px <= MATCH_PX:
                    cost[i, j] = px
    rows, cols = linear_sum_assignment(cost)
    return [(i, j) for i, j in zip(rows, cols) if cost[i, j] <= MATCH_PX]


class Arms:
    """Each arm carries its side's free objects to its container, with true positions."""

    def __init__(self, w):
        self.w, self.plan = w, {s: [] for s in SIDES}

    def drive(self):
        w = self.w
        for side in SIDES:
            if w.arm_busy(side):
                continue
            if not self.plan[side]:
                free = [e for e in w.objects() if e.side == side and not e.held_by]
                if not free:
                    continue
                self.plan[side] = [(o, free[0].entity_id) for o in PLAN]
            option, ent = self.plan[side].pop(0)
            target, eid = None, 0
            if option in ("moveToObject", "graspObject"):
                if not w.entities[ent].alive:
                    self.plan[side] = []
                    continue
                target, eid = w.true_xyz(ent), ent
            elif option == "moveToContainer":
                cont = next(e for e in w.containers() if e.side == side)
                target, eid = w.true_xyz(cont.entity_id), cont.entity_id
            if not w.start_option(side, option, target, eid).accepted:
                self.plan[side] = []


def looks(w, rng, length, every):
    """Drive the arms (Arms) and the gaze for ``length`` sim s, yielding at each fixation
    reached: a look every ``every`` s, at a random entity (0.7) or table point (0.3)."""
    arms = Arms(w)
    next_look = 0.0
    while w.t < length:
        arms.drive()
        w.step(1)
        if w.t < next_look or not w.gaze_motion_done:
            continue
        ents = [e for e in w.entities.values() if e.alive]
        if rng.random() < 0.7 and ents:
            p = w.true_xyz(ents[rng.integers(len(ents))].entity_id)[:2] + rng.normal(0, 0.03, 2)
        else:
            p = [rng.uniform(0.18, 0.34), rng.uniform(-0.32, 0.32)]
        if not w.look_at([p[0], p[1], TABLE_Z]).accepted:
            continue
        w.run_until(lambda: w.gaze_motion_done, 3.0)
        next_look = w.t + every
        yield


def explain(w, frame, truth, found, pairs, held, last_id, assoc=None, grasped=None):
    """--events: each unmatched colour detection, each missed full view and each identity
    switch of the frame, with what the world knows of it, on stderr."""
    got = {j for _, j in pairs}
    hit = {i for i, _ in pairs}
    held_ids = set(held.values())
    for j, b in enumerate(found):
        if j in got:
            continue
        near = min(((np.hypot(a.centroid_px[0] - b.centroid_px[0], a.centroid_px[1] - b.centroid_px[1]), a)
                    for a in frame.detections if a.kind == b.kind), default=(np.inf, None), key=lambda x: x[0])
        why = ("no entity of its kind" if near[1] is None
               else f"nearest labels entity {near[1].entity_id} at {near[0]:.1f} px"
               + (" (held)" if near[1].entity_id in held_ids else ""))
        print(f"[events] t {w.t:.1f} false: colour id {b.entity_id} kind {b.kind} {b.pixel_count} px "
              f"cut {b.cut_by_border} behind {b.behind_entity} occl {b.occluded}: {why}; held {held}",
              file=sys.stderr)
    for i, a in enumerate(truth):
        if i not in hit and full(a):
            print(f"[events] t {w.t:.1f} missed full view: entity {a.entity_id} kind {a.kind} {a.pixel_count} px "
                  f"at {np.round(w.true_xyz(a.entity_id), 3).tolist()}; held {held}", file=sys.stderr)
    for i, j in pairs:
        a, b = truth[i], found[j]
        if a.entity_id in last_id and last_id[a.entity_id] != b.entity_id:
            print(f"[events] t {w.t:.1f} switch: entity {a.entity_id} kind {a.kind} was colour {last_id[a.entity_id]}"
                  f" now {b.entity_id}; {b.pixel_count} px cut {a.cut_by_border} behind {a.behind_entity} "
                  f"occl {a.occluded}, at {np.round(w.true_xyz(a.entity_id), 3).tolist()}; held {held}",
                  file=sys.stderr)
            if assoc is not None:
                old = assoc.tracks.get(last_id[a.entity_id])
                print(f"[events]    track {last_id[a.entity_id]}: "
                      + (f"at {np.round(old.mean, 3).tolist()} seen {old.t}" if old else "gone")
                      + f"; assoc held {sorted(assoc.held)}; grasped {grasped}", file=sys.stderr)


def run_seed(seed, length, every, model, stats, events=False, table_render=DEFAULT_TABLE_RENDER):
    rng = np.random.default_rng(seed + 7)
    colour = Perception(segmenter="colour")
    with TableWorld(observation_model=model, table_render=table_render) as w:
        w.reset(seed=seed)
        colour.start_trial(seed, "table", 1.0, w.conditions.lens_k1, observation_model=model)
        last_id, seen_as, switches, seen_ids, grasped = {}, {}, 0, set(), {}
        for _ in looks(w, rng, length, every):
            frame = w.capture(with_noise=False)
            held = {s: e for s, e in w.held().items() if e}
            # the robot's part: it grasps an object by the id it knows it as (the executive's
            # request: the colour id it was last seen under), and that belief leaves the table
            # when the hand lets it go (placed, as the memory removes it; a drop keeps it)
            for side in SIDES:
                was, now = grasped.get(side), held.get(side)
                if was is not None and was[0] != now:
                    colour.associator.released(was[1], placed=not w.entities[was[0]].alive)
                    grasped.pop(side)
                if now and side not in grasped:
                    grasped[side] = (now, last_id.get(now, 0))
                    colour.associator.grasped(grasped[side][1])
            truth = table_detections(frame.detections, held.values())
            f = Frame(frame.t, frame.intrinsics, frame.camera_position, frame.camera_rotation, frame.fixation_point,
                      rgb=frame.rgb)
            # a hand releasing its object: the object falls from its point (the robot knows it releases)
            releasing = [s for s in SIDES if not held.get(s) and w.arm_busy(s) and w.arms[s].option == "releaseObject"]
            found = colour.detect(f, held=list(held.values()),
                                  held_points=[w.grasp_point(s) - GRASP_DROP for s in held],
                                  released_points=[w.grasp_point(s) - GRASP_DROP for s in releasing])
            pairs = match(truth, found)
            if events:
                for i, j in pairs:
                    if found[j].entity_id not in seen_ids:
                        print(f"[events] t {w.t:.1f} new colour id {found[j].entity_id} for entity "
                              f"{truth[i].entity_id} (last {last_id.get(truth[i].entity_id)}) "
                              f"{found[j].pixel_count} px cut {found[j].cut_by_border} behind "
                              f"{found[j].behind_entity} occl {found[j].occluded}", file=sys.stderr)
                seen_ids.update(d.entity_id for d in found)
                explain(w, frame, truth, found, pairs, held, last_id, colour.associator, grasped)
            stats["frames"] += 1
            stats["labels_all"] += len(truth)
            stats["labels_full"] += sum(full(d) for d in truth)
            stats["colour_all"] += len(found)
            stats["matched_all"] += len(pairs)
            for i, j in pairs:
                a, b = truth[i], found[j]
                px = float(np.hypot(a.centroid_px[0] - b.centroid_px[0], a.centroid_px[1] - b.centroid_px[1]))
                mm = float(np.hypot(*(a.estimate_xy - b.estimate_xy))) * 1000
                stats["px_all"].append(px)
                stats["mm_all"].append(mm)
                if full(a):
                    stats["matched_full"] += 1
                    stats["px_full"].append(px)
                    stats["mm_full"].append(mm)
                if a.entity_id in last_id and last_id[a.entity_id] != b.entity_id:
                    switches += 1
                last_id[a.entity_id] = b.entity_id
                seen_as.setdefault(a.entity_id, Counter())[b.entity_id] += 1
        # a colour id that is no true entity's usual one (its most frequent) is an entity the
        # memory would hold that is not there, or a second belief of one that is
        usual = {c.most_common(1)[0][0] for c in seen_as.values()}
        ghosts = len(set(colour.associator.tracks) - usual)
        stats["switches"].append(switches)
        stats["ghosts"].append(ghosts)
        print(f"[colour_bench] seed {seed}: {stats['frames']} frames so far, {switches} identity switches, "
              f"{ghosts} ghosts, {w.score.correct} placed", file=sys.stderr, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="4000,4001,4002,4003,4004,4005")
    ap.add_argument("--length", type=float, default=300.0)
    ap.add_argument("--every", type=float, default=1.0, help="sim s between the end of a look and the next")
    ap.add_argument("--events", action="store_true",
                    help="on stderr: each false detection, missed full view and identity switch, with its cause")
    ap.add_argument("--table-render", choices=TABLE_RENDERS, default=DEFAULT_TABLE_RENDER,
                    help="how the eye camera draws the table (gaze_sim.table_fill)")
    args = ap.parse_args(argv)
    model = ObservationModel.load(depth_plane="table")
    stats = {k: 0 for k in ("frames", "labels_all", "labels_full", "colour_all", "matched_all", "matched_full")}
    stats.update({k: [] for k in ("px_all", "px_full", "mm_all", "mm_full", "switches", "ghosts")})
    for seed in (int(s) for s in args.seeds.split(",")):
        run_seed(seed, args.length, args.every, model, stats, args.events, args.table_render)
    s = stats
    emit("colour.frames", s["frames"], "frames")
    emit("colour.recall.full", round(s["matched_full"] / max(s["labels_full"], 1), 4), "fraction")
    emit("colour.recall.all", round(s["matched_all"] / max(s["labels_all"], 1), 4), "fraction")
    emit("colour.precision.all", round(s["matched_all"] / max(s["colour_all"], 1), 4), "fraction")
    for what, unit in (("px", "px"), ("mm", "mm")):
        name = "centroid_px" if what == "px" else "estimate_mm"
        emit(f"colour.{name}.full_mean", round(float(np.mean(s[f"{what}_full"])), 3), unit)
        emit(f"colour.{name}.all_mean", round(float(np.mean(s[f"{what}_all"])), 3), unit)
        emit(f"colour.{name}.all_p95", round(float(np.percentile(s[f"{what}_all"], 95)), 3), unit)
    emit("colour.identity_switches_per_trial", round(float(np.mean(s["switches"])), 2), "per 300 s trial"
         if args.length == 300 else f"per {args.length:.0f} s")
    emit("colour.ghosts_per_trial", round(float(np.mean(s["ghosts"])), 2), "per 300 s trial"
         if args.length == 300 else f"per {args.length:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
