#!/usr/bin/env python3
"""Validation of the shipped observation model on fresh held-out samples.

Runs a small calibration on the real simulator (gaze_offline.calibrate, the same design
as the shipped run but a coarser fixation grid) with a seed different from the
shipped model's, so every fixation point and object position is new: none of these
samples was used to fit the shipped model. Then scores the shipped model of
``--depth-plane`` (gaze_common/data/observation_model_<plane>.json) on them:

- obsmodel.coverage95: fraction of samples inside their cell's 95 % ellipse
  (goal 0.90-0.98; 0.95 if calibrated);
- obsmodel.loglik_gain: mean log-likelihood of the 405 cells minus that of one
  global Gaussian fitted on the same training samples as the cells (its parameters
  are stored in the model file, fit.baseline_global_gaussian), nats per sample
  (must be > 0);
- obsmodel.coverage95_{right,inline,left}: the same for objects right of, in line
  with and left of the fixation point (lateral bins 0-3, 4, 5-8);
- obsmodel.cells_with_data, obsmodel.n_samples: of the shipped model (cells fitted
  from >= min_samples samples; its training samples);
- obsmodel.calibration_s / obsmodel.n_heldout: wall time and sample count of this
  bench's calibration run; obsmodel.shipped_calibration_s: the shipped run's, as
  recorded in the file.

Prints one JSON line per figure on stdout; everything else goes to stderr.

    .venv/bin/python bench/obsmodel_bench.py [--seed 1001] [--fix-nx 6] [--fix-ny 10]
                                             [--depth-plane table|mid_height]
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import sys
from dataclasses import replace

import numpy as np

_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
for _pkg in ("gaze_sim", "gaze_common", "gaze_offline"):
    sys.path.insert(0, os.path.join(_ROOT, "src", _pkg))

from gaze_common.cli_types import nonnegative_int, positive_int  # noqa: E402
from gaze_common.observation_model import CHI2_2_95, GlobalGaussian, ObservationModel, loglik_gain  # noqa: E402
from gaze_common.vocabulary import DEFAULT_DEPTH_PLANE, DEPTH_PLANES  # noqa: E402
from gaze_offline.calibrate import CalibrationDesign, run_calibration  # noqa: E402


def emit(name: str, value, unit: str) -> None:
    print(json.dumps({"name": name, "value": value, "unit": unit}), flush=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=nonnegative_int, default=1001, help="must differ from the shipped model's seed")
    ap.add_argument("--fix-nx", type=positive_int, default=6)
    ap.add_argument("--fix-ny", type=positive_int, default=10)
    ap.add_argument("--model", default=None, help="model file (default: the plane's shipped one)")
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES, default=DEFAULT_DEPTH_PLANE)
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)

    model = ObservationModel.load(args.model, depth_plane=None if args.model else args.depth_plane)
    if model.depth_plane not in (None, args.depth_plane):
        print(f"{args.model} is a model of the {model.depth_plane} plane, not {args.depth_plane}", file=sys.stderr)
        return 2
    if model.meta.get("seed") == args.seed:
        print(f"bench seed {args.seed} is the shipped model's seed: pick another", file=sys.stderr)
        return 2
    cal = model.meta.get("calibration", {})
    base = model.meta.get("baseline_global_gaussian")
    if base is None:
        print("the model file has no fit.baseline_global_gaussian: regenerate it with "
              "gaze_offline.calibrate", file=sys.stderr)
        return 2
    baseline = GlobalGaussian(base["mean"], base["cov"])
    shipped = dict(cal.get("design", {}))
    design = CalibrationDesign(**{k: tuple(v) if isinstance(v, list) else v for k, v in shipped.items()})
    design = replace(design, fix_nx=args.fix_nx, fix_ny=args.fix_ny)

    samples, report = run_calibration(args.seed, design, depth_plane=args.depth_plane)
    held = samples.select(~samples.cut_by_border).as_dict()   # every sample is new: all held out
    n = len(held["true_xy"])
    print(f"[obsmodel_bench] seed {args.seed}: {report.fixations_run} fixations, {report.frames} frames, "
          f"{n} samples in {report.seconds:.1f} s", file=sys.stderr)

    maha2 = model.mahalanobis2(held)
    lat = ObservationModel.split_index(model.cell_index(held["camera_xyz"], held["fixation_xyz"],
                                                        held["true_xy"]))[2]
    emit("obsmodel.coverage95", round(float(np.mean(maha2 <= CHI2_2_95)), 4), "fraction")
    emit("obsmodel.loglik_gain", round(loglik_gain(model, baseline, held), 4), "nats/sample")
    for name, sel in (("right", lat < 4), ("inline", lat == 4), ("left", lat > 4)):
        emit(f"obsmodel.coverage95_{name}", round(float(np.mean(maha2[sel] <= CHI2_2_95)), 4), "fraction")
    emit("obsmodel.baseline_coverage95", round(baseline.coverage95(held), 4), "fraction")
    emit("obsmodel.cells_with_data", int(np.sum(model.fills == "data")), "cells")
    emit("obsmodel.n_samples", int(model.meta.get("n_samples") or model.counts.sum()), "samples")
    emit("obsmodel.calibration_s", round(report.seconds, 1), "s")
    emit("obsmodel.n_heldout", n, "samples")
    if "seconds" in cal:
        emit("obsmodel.shipped_calibration_s", cal["seconds"], "s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
