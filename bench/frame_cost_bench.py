#!/usr/bin/env python3
"""What one frame's Python costs in the simulator, in-process, on recorded frames: the
camera's own work after pybullet's render (gaze_sim.camera.EyeCamera.render's conversion
of pybullet's buffers, the table fill, the label image and what TableWorld.capture makes
of them) and the ``labels`` segmenter's detection (perception.core.Perception.detect).

``record`` drives a TableWorld as colour_bench does (the arms carry objects, a look
every ``--every`` s) and saves, per look, what pybullet's getCameraImage returned, the
camera pose and the world's held entities; ``time`` replays those very buffers through
``TableWorld.capture`` (getCameraImage and the pose stubbed with the recorded ones) and
``Perception.detect``, so two checkouts can be timed on the same frames, and writes what
they produced (``--dump``: the label image, and every Detection field) for a bit-for-bit
comparison (``compare``).

  frame.camera_ms     capture(detections=False) per frame, the render stubbed (ms)
  frame.detect_ms     Perception.detect per frame, labels segmenter (ms)

each the mean over the frames of a frame's least main-thread CPU time of ``--repeat``
runs (the machine's other work inflates some runs, never shortens one)
  frame.frames, frame.detections

    tools/run python bench/frame_cost_bench.py record --out F.pkl [--seeds 4000,4001] [--length 60]
    tools/run python bench/frame_cost_bench.py time F.pkl [--repeat 5] [--dump D.pkl]
    tools/run python bench/frame_cost_bench.py compare A.pkl B.pkl
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import pickle
import sys
import time

import numpy as np
import pybullet

from colour_bench import looks
from gaze_sim.world import TableWorld
from perception.core import Frame

#: conditions of the recorded trials, by index (cycled over the seeds): both depth planes
CONDITIONS = ({"depth_plane": "table"}, {"depth_plane": "mid_height"})


def emit(name, value, unit):
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def record(args):
    frames = []
    real = pybullet.getCameraImage
    last = {}

    def keep(*a, **kw):
        out = real(*a, **kw)
        last["raw"] = tuple(np.array(x, copy=True) if isinstance(x, np.ndarray) else x for x in out)
        return out

    pybullet.getCameraImage = keep
    try:
        for i, seed in enumerate(int(s) for s in args.seeds.split(",")):
            cond = CONDITIONS[i % len(CONDITIONS)]
            with TableWorld() as w:
                w.reset(seed=seed, **cond)
                for _ in looks(w, np.random.default_rng(seed + 7), args.length, args.every):
                    pose = w.camera_pose()
                    w.capture(with_noise=False)
                    frames.append({"seed": seed, "cond": cond, "t": w.t, "raw": last["raw"], "pose": pose,
                                   "fix": w.fixation_point, "held": [e for e in w.held().values() if e],
                                   "bodies": dict(w._body_entity)})
                print(f"[frame_cost] seed {seed} {cond}: {len(frames)} frames so far", file=sys.stderr)
    finally:
        pybullet.getCameraImage = real
    with open(args.out, "wb") as f:
        pickle.dump(frames, f)
    emit("frame.frames", len(frames), "frames")


def replay(args):
    with open(args.frames, "rb") as f:
        frames = pickle.load(f)
    real = pybullet.getCameraImage
    cam_s, det_s, out, n_det = 0.0, 0.0, [], 0
    try:
        by_trial = {}
        for fr in frames:
            by_trial.setdefault((fr["seed"], tuple(sorted(fr["cond"].items()))), []).append(fr)
        for (seed, cond), trial in by_trial.items():
            with TableWorld() as w:
                w.reset(seed=seed, **dict(cond))
                for fr in trial:
                    w.camera_pose = lambda fr=fr: fr["pose"]
                    w._body_entity = fr["bodies"]          # the entities of that moment
                    # getCameraImage returns fresh arrays: copies made before the clock starts
                    raws = [tuple(np.array(x, copy=True) if isinstance(x, np.ndarray) else x for x in fr["raw"])
                            for _ in range(args.repeat)]
                    pybullet.getCameraImage = lambda *a, raws=raws, **kw: raws.pop()
                    best = np.inf
                    for _ in range(args.repeat):
                        t0 = time.thread_time()
                        cf = w.capture(detections=False)
                        best = min(best, time.thread_time() - t0)
                    cam_s += best
                    codes = w._label_codes(sorted(w._body_entity))
                    frame = Frame(fr["t"], cf.intrinsics, cf.camera_position, cf.camera_rotation, fr["fix"],
                                  rgb=cf.rgb, labels=cf.labels, depth=cf.depth)
                    best = np.inf
                    for _ in range(args.repeat):
                        t0 = time.thread_time()
                        dets = w.perception.detect(frame, held=fr["held"], known=codes, with_noise=False)
                        best = min(best, time.thread_time() - t0)
                    det_s += best
                    n_det += len(dets)
                    out.append({"labels": cf.labels, "depth": cf.depth, "rgb": cf.rgb,
                                "dets": [tuple(_bits(getattr(d, k)) for k in d.__dataclass_fields__)
                                         for d in dets]})
    finally:
        pybullet.getCameraImage = real
    n = len(frames)
    emit("frame.frames", len(frames), "frames")
    emit("frame.detections", n_det, "detections")
    emit("frame.camera_ms", round(1000 * cam_s / n, 3), "ms")
    emit("frame.detect_ms", round(1000 * det_s / n, 3), "ms")
    if args.dump:
        with open(args.dump, "wb") as f:
            pickle.dump(out, f)


def _bits(v):
    """A value as exact, comparable bits: floats by their hex, arrays by dtype and bytes."""
    if isinstance(v, np.ndarray):
        return (v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, float):
        return float.hex(v)
    if isinstance(v, tuple):
        return tuple(_bits(x) for x in v)
    return v


def compare(args):
    with open(args.a, "rb") as f:
        a = pickle.load(f)
    with open(args.b, "rb") as f:
        b = pickle.load(f)
    same = len(a) == len(b)
    differ = 0
    for x, y in zip(a, b):
        ok = (x["dets"] == y["dets"] and all(np.array_equal(x[k], y[k]) and x[k].dtype == y[k].dtype
                                             for k in ("labels", "depth", "rgb")))
        differ += not ok
    emit("frame.compare.frames", len(a), "frames")
    emit("frame.compare.differ", differ + (0 if same else abs(len(a) - len(b))), "frames")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("--out", required=True)
    r.add_argument("--seeds", default="4000,4001")
    r.add_argument("--length", type=float, default=60.0)
    r.add_argument("--every", type=float, default=0.5)
    t = sub.add_parser("time")
    t.add_argument("frames")
    t.add_argument("--repeat", type=int, default=5)
    t.add_argument("--dump")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args(argv)
    {"record": record, "time": replay, "compare": compare}[args.cmd](args)


if __name__ == "__main__":
    main()
