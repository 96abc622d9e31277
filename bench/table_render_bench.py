#!/usr/bin/env python3
"""The eye camera's table drawn as a mesh against the table filled in as a plane
(``table_render``, gaze_sim.table_fill), on the same frames of the task world.

Per seed (default 4000-4005, as bench/colour_bench.py), a stretch of the task world in
which each arm carries its side's objects to its container (colour_bench's Arms) and
the gaze fixates a new point every ``--every`` s (an entity's centre plus a few cm or a
point of the table, as colour_bench). At every fixation the same scene is rendered both
ways, one after the other (interleaved: the machine's load hits both alike): ``mesh``
with the table's box drawn by TinyRenderer, ``plane`` with the table's visual made
transparent and the camera's fill. Prints JSON lines {"name", "value", "unit"}:

  table_render.ms_per_frame.mesh / .plane   mean wall ms of one render (EyeCamera.render)
  table_render.frames                       frames compared
  table_render.label_px_differ.mean / .max  pixels per frame whose body id differs
  table_render.label_px_differ.near_entity  of them, within 2 px of an entity's silhouette
                                            in either render (an object's or container's foot)
  table_render.label_px_differ.table_edge   of the others, within 1 px of the table's own outline
                                            (table against background: a ray grazing its edge)
  table_render.label_px_differ.elsewhere    the rest (a bug of the fill if not 0)
  table_render.frames_with_label_diff       frames with at least one such pixel
  table_render.rgb_px_differ.elsewhere      pixels whose colour differs, away from silhouettes and
                                            the table's outline
  table_render.depth_max_abs.away           max |depth mesh - plane| there

    tools/run python bench/table_render_bench.py [--seeds 4000,...] [--length 300] [--every 1.0]
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import sys
import time

import numpy as np
from scipy.ndimage import binary_dilation

from colour_bench import looks
from gaze_sim._bullet import pb
from gaze_sim.camera import EyeCamera
from gaze_sim.world import TableWorld

TABLE_RGBA = (0.72, 0.56, 0.38)


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def silhouettes(seg, table, width=2):
    """Pixels of an entity (any body but the table) of a render, or within ``width`` px of one."""
    ent = (seg >= 0) & (seg != table)
    return binary_dilation(ent, iterations=width) if ent.any() else ent


def table_outline(seg, table, width=1):
    """Pixels within ``width`` px of the border between the table and the background."""
    tab, empty = seg == table, seg == -1
    return (binary_dilation(tab, iterations=width) & binary_dilation(empty, iterations=width)
            if tab.any() and empty.any() else np.zeros(seg.shape, dtype=bool))


def run_seed(seed, length, every, st):
    rng = np.random.default_rng(seed + 7)
    with TableWorld(table_render="mesh") as w:
        w.reset(seed=seed)
        c = w.conditions
        plane_cam = EyeCamera(c.fov_horizontal, c.fov_vertical, *w.image_size, table_render="plane")
        for _ in looks(w, rng, length, every):
            pos, rot = w.camera_pose()
            t0 = time.perf_counter()
            rgb_m, seg_m, d_m = w.camera.render(w.client, pos, rot)
            t1 = time.perf_counter()
            pb.changeVisualShape(w.table_body, -1, rgbaColor=(*TABLE_RGBA, 0.0), physicsClientId=w.client)
            t2 = time.perf_counter()
            rgb_p, seg_p, d_p = plane_cam.render(w.client, pos, rot, w.table_box)
            t3 = time.perf_counter()
            pb.changeVisualShape(w.table_body, -1, rgbaColor=(*TABLE_RGBA, 1.0), physicsClientId=w.client)
            st["ms_mesh"].append((t1 - t0) * 1e3)
            st["ms_plane"].append((t3 - t2) * 1e3)
            near = silhouettes(seg_m, w.table_body) | silhouettes(seg_p, w.table_body)
            diff = seg_m != seg_p
            st["diff"].append(int(diff.sum()))
            st["near"] += int((diff & near).sum())
            edge = table_outline(seg_m, w.table_body) | table_outline(seg_p, w.table_body)
            st["table_edge"] += int((diff & ~near & edge).sum())
            st["elsewhere"] += int((diff & ~near & ~edge).sum())
            for v, u in zip(*np.nonzero(diff & ~near)):
                print(f"[table_render_bench] seed {seed} t {w.t:.2f}: pixel ({u}, {v}) mesh body {seg_m[v, u]} "
                      f"plane body {seg_p[v, u]}, depth {d_m[v, u]:.7f} / {d_p[v, u]:.7f}", file=sys.stderr)
            st["rgb_elsewhere"] += int(((rgb_m != rgb_p).any(-1) & ~near & ~edge).sum())
            away = ~near & ~edge
            if away.any():
                st["depth_away"] = max(st["depth_away"], float(np.abs(d_m - d_p)[away].max()))
        print(f"[table_render_bench] seed {seed}: {len(st['diff'])} frames so far", file=sys.stderr, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="4000,4001,4002,4003,4004,4005")
    ap.add_argument("--length", type=float, default=300.0)
    ap.add_argument("--every", type=float, default=1.0, help="sim s between the end of a look and the next")
    args = ap.parse_args(argv)
    st = {"ms_mesh": [], "ms_plane": [], "diff": [], "near": 0, "table_edge": 0, "elsewhere": 0, "rgb_elsewhere": 0,
          "depth_away": 0.0}
    for seed in (int(s) for s in args.seeds.split(",")):
        run_seed(seed, args.length, args.every, st)
    emit("table_render.ms_per_frame.mesh", round(float(np.mean(st["ms_mesh"])), 3), "ms")
    emit("table_render.ms_per_frame.plane", round(float(np.mean(st["ms_plane"])), 3), "ms")
    emit("table_render.frames", len(st["diff"]), "frames")
    emit("table_render.label_px_differ.mean", round(float(np.mean(st["diff"])), 3), "px per frame")
    emit("table_render.label_px_differ.max", int(np.max(st["diff"])), "px per frame")
    emit("table_render.label_px_differ.near_entity", st["near"], "px")
    emit("table_render.label_px_differ.table_edge", st["table_edge"], "px")
    emit("table_render.label_px_differ.elsewhere", st["elsewhere"], "px")
    emit("table_render.frames_with_label_diff", int(np.count_nonzero(st["diff"])), "frames")
    emit("table_render.rgb_px_differ.elsewhere", st["rgb_elsewhere"], "px")
    emit("table_render.depth_max_abs.away", st["depth_away"], "depth buffer units")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
