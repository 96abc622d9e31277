#!/usr/bin/env python3
"""How precise one look is, per depth plane: the error left after the observation model's
cell mean, and how often a belief made from one fresh look holds the truth near its mean.

Held-out views on the real simulator (gaze_sim.world, the real camera pipeline, 60 x 40
deg, k = 1): a calibration run (gaze_offline.calibrate, the shipped design on a coarser
fixation grid) with a seed other than the shipped models', so every fixation point
(an oculomotor state none of the models was fitted on) and every object position is
new. The same fixations and layouts serve both planes; only the cast differs. For each
plane its own shipped model (gaze_common/data/observation_model_<plane>.json):

  perception.<plane>.residual_mean_mm.<group> / .residual_p90_mm.<group>
        |estimate - truth - mean of the model's cell at the truth|, objects, mean and
        90th percentile; group in_line (the true position within +-2 cm of the
        fixation's line of sight, lateral bin 4), lateral (every other lateral bin: left
        or right of the fixation) and all
  perception.<plane>.raw_mean_mm.all            |estimate - truth|, no model
  perception.<plane>.p_within_one_look.<thr_mm> (5, 10): the fraction of single fresh
        looks whose belief (a new visual_memory.VisualMemory entity initialised from that
        one detection with the plane's model, 500 particles) has the truth within thr_mm
        of its weighted mean
  perception.<plane>.container.<same names>     the containers (their own sub-model)
  perception.<plane>.n.<kind>, perception.calibration_s

Prints one JSON line per figure on stdout; everything else goes to stderr.

    tools/run python bench/perception_bench.py [--seed 1001] [--fix-nx 7] [--fix-ny 12]
                                               [--planes table,mid_height] [--table-render mesh]
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

from gaze_common.cli_types import nonnegative_int, positive_int
from gaze_common.observation_model import ObservationModel
from gaze_common.vocabulary import DEPTH_PLANES, KIND_CONTAINER, KIND_OBJECT
from gaze_offline.calibrate import CalibrationDesign, run_calibration
from gaze_sim.table_fill import DEFAULT_TABLE_RENDER, TABLE_RENDERS
from gaze_sim.world import TableWorld
from visual_memory.memory import Detections, VisualMemory

THRESHOLDS_MM = (5, 10)
IN_LINE_BIN = 4


def emit(name: str, value, unit: str) -> None:
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def one_look_beliefs(model, s, n_particles=500, seed=0):
    """(N, 2) weighted belief means, each from a new entity initialised from one detection
    (one memory per frame, every detection of the frame its own entity)."""
    means = np.zeros_like(s.true_xy)
    frames = np.stack([s.fixation, s.frame], axis=1)
    _, frame_of = np.unique(frames, axis=0, return_inverse=True)
    frame_of = frame_of.reshape(-1)
    for f in np.unique(frame_of):
        rows = np.flatnonzero(frame_of == f)
        mem = VisualMemory(model, n_particles=n_particles, seed=seed + int(f))
        ids = np.arange(1, len(rows) + 1, dtype=float)
        det = Detections(ids, np.asarray(s.kind[rows], float), s.estimate_xy[rows],
                         np.zeros(len(rows), bool))
        report = mem.observe(0.0, s.camera_xyz[rows[0]], s.fixation_xyz[rows[0]], det)
        if report.rejected or len(report.added) != len(rows):
            raise RuntimeError(f"one-look beliefs: {report.rejected or 'not every detection was added'}")
        for j, r in enumerate(rows):
            means[r] = mem.summary(int(ids[j])).mean
    return means


def figures(plane, kind, model, s, prefix):
    sub = model.for_kind(kind)
    mu = sub.error_mean_cov(s.camera_xyz, s.fixation_xyz, s.true_xy)[0]
    err = s.estimate_xy - s.true_xy
    resid = np.hypot(*(err - mu).T) * 1000
    lat = ObservationModel.split_index(sub.cell_index(s.camera_xyz, s.fixation_xyz, s.true_xy))[2]
    groups = (("in_line", lat == IN_LINE_BIN), ("lateral", lat != IN_LINE_BIN), ("all", np.ones(len(s), bool)))
    for group, sel in groups:
        if not sel.any():
            continue
        emit(f"{prefix}.residual_mean_mm.{group}", round(float(resid[sel].mean()), 2), "mm")
        emit(f"{prefix}.residual_p90_mm.{group}", round(float(np.percentile(resid[sel], 90)), 2), "mm")
    emit(f"{prefix}.raw_mean_mm.all", round(float(np.hypot(*err.T).mean() * 1000), 2), "mm")
    means = one_look_beliefs(model, s)
    dist = np.hypot(*(means - s.true_xy).T) * 1000
    for thr in THRESHOLDS_MM:
        emit(f"{prefix}.p_within_one_look.{thr}", round(float(np.mean(dist <= thr)), 4), "fraction")
    emit(f"perception.{plane}.n.{'object' if kind == KIND_OBJECT else 'container'}", len(s), "looks")


class _Looks:
    """Calibration samples of one kind with the kind as a column."""

    def __init__(self, samples, kind):
        s = samples.select(~samples.cut_by_border)
        for k in s.FIELDS:
            setattr(self, k, getattr(s, k))
        self.kind = np.full(len(s), kind)

    def __len__(self):
        return len(self.true_xy)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=nonnegative_int, default=1001, help="must differ from the shipped models' seed")
    ap.add_argument("--fix-nx", type=positive_int, default=7)
    ap.add_argument("--fix-ny", type=positive_int, default=12)
    ap.add_argument("--planes", default=",".join(DEPTH_PLANES))
    ap.add_argument("--table-render", choices=TABLE_RENDERS, default=DEFAULT_TABLE_RENDER,
                    help="how the eye camera draws the table (gaze_sim.table_fill)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    planes = [p for p in args.planes.split(",") if p]
    bad = [p for p in planes if p not in DEPTH_PLANES]
    if bad:
        print(f"unknown depth planes {bad}; known: {', '.join(DEPTH_PLANES)}", file=sys.stderr)
        return 2
    models = {p: ObservationModel.load(depth_plane=p) for p in planes}
    if any(m.meta.get("seed") == args.seed for m in models.values()):
        print(f"bench seed {args.seed} is a shipped model's seed: pick another", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    with TableWorld(table_render=args.table_render) as world:
        for plane, model in models.items():
            cal = model.meta["calibration"]
            design = CalibrationDesign(**{k: tuple(v) if isinstance(v, list) else v
                                          for k, v in cal["design"].items()})
            design = replace(design, fix_nx=args.fix_nx, fix_ny=args.fix_ny)
            for kind in (KIND_OBJECT, KIND_CONTAINER):
                samples, report = run_calibration(args.seed, design, world=world, kind=kind, depth_plane=plane)
                looks = _Looks(samples, kind)
                print(f"[perception_bench] {plane}, {'objects' if kind == KIND_OBJECT else 'containers'}: "
                      f"{report.fixations_run} fixations, {len(looks)} views in {report.seconds:.0f} s",
                      file=sys.stderr)
                prefix = f"perception.{plane}" + ("" if kind == KIND_OBJECT else ".container")
                figures(plane, kind, model, looks, prefix)
    emit("perception.calibration_s", round(time.perf_counter() - t0, 1), "s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
