#!/usr/bin/env python3
"""Update time of the visual memory (visual_memory.memory.VisualMemory.observe).

One ``observe`` = diffusion check, validation, reweighting of every detected entity's
particles by the observation model, gating, and (when ESS falls low) systematic
resampling. Every entity is detected in every frame, with estimates drawn from the
observation model at the true locations, and the fixation moves between frames.
Goal: 20 entities x 500 particles under 1 ms.

Uses the shipped observation model (gaze_common/data/observation_model_table.json) when
present, else fits one on synthetic calibration samples (said on stderr).
Prints one JSON line per figure on stdout; everything else goes to stderr.

    .venv/bin/python bench/memory_bench.py [--repeats 300] [--seed 0]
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

_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
for _pkg in ("gaze_common", "visual_memory"):
    sys.path.insert(0, os.path.join(_ROOT, "src", _pkg))

from gaze_common.cli_types import nonnegative_int, positive_int  # noqa: E402
from gaze_common.observation_model import ObservationModel  # noqa: E402
from gaze_common.testing import synthetic_calibration  # noqa: E402
from visual_memory.memory import Detections, VisualMemory  # noqa: E402

CAMERA = np.array([-0.03, -0.034, 0.40])
SIZES = [(5, 500), (10, 500), (20, 500), (20, 1000), (50, 500)]


def synthetic_model(rng: np.random.Generator, n: int = 40000) -> ObservationModel:
    """A stand-in model: error std grows with the offset lateral to the fixation."""
    return ObservationModel.fit(synthetic_calibration(rng, n, CAMERA),
                                created_by="bench/memory_bench.py synthetic", seed=0)


def load_model(seed: int) -> ObservationModel:
    path = ObservationModel.default_path()
    if path.is_file():
        print(f"[memory_bench] using the shipped observation model {path}", file=sys.stderr)
        return ObservationModel.load(path)
    print(f"[memory_bench] no shipped model at {path}: fitting a synthetic one",
          file=sys.stderr)
    return synthetic_model(np.random.default_rng(seed))


def time_updates(model, n_entities, n_particles, repeats, seed, as_arrays=False):
    """Milliseconds per observe call (after a warm-up), all entities detected."""
    rng = np.random.default_rng(seed)
    vm = VisualMemory(model, n_particles=n_particles, seed=seed)
    true = np.column_stack([rng.uniform(0.23, 0.47, n_entities),
                            rng.uniform(-0.12, 0.12, n_entities)])
    ids = np.arange(1, n_entities + 1)
    kinds = (ids > n_entities - 2).astype(int)            # the last two are containers
    fixations = [np.array([x, y, 0.0]) for x, y in ((0.35, 0.0), (0.30, 0.06),
                                                    (0.40, -0.06), (0.33, -0.03))]
    out = []
    warmup = 20
    for i in range(repeats + warmup):
        fix = fixations[i % len(fixations)]
        est = model.sample(true, CAMERA, fix, rng)
        if as_arrays:
            dets = Detections(ids, kinds, est, np.zeros(n_entities, bool))
        else:
            dets = [(int(j), int(k), e, False) for j, k, e in zip(ids, kinds, est)]
        t0 = time.perf_counter()
        vm.observe(0.05 * i, CAMERA, fix, dets)
        dt = time.perf_counter() - t0
        if i >= warmup:
            out.append(dt * 1e3)
    return np.array(out), vm


def emit(name, value, unit="ms"):
    print(json.dumps({"name": name, "value": round(float(value), 4), "unit": unit}), flush=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=positive_int, default=300)
    ap.add_argument("--seed", type=nonnegative_int, default=0)
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    model = load_model(args.seed)
    for e, p in SIZES:
        ms, vm = time_updates(model, e, p, args.repeats, args.seed)
        emit(f"memory.update_ms.median.{e}x{p}", np.median(ms))
        if (e, p) == (20, 500):
            emit("memory.update_ms.median", np.median(ms))
            emit("memory.update_ms.p95", np.percentile(ms, 95))
            t = []
            for _ in range(100):
                t0 = time.perf_counter()
                vm.summaries()
                t.append((time.perf_counter() - t0) * 1e3)
            emit("memory.summaries_ms.median.20x500", np.median(t))
    ms, _ = time_updates(model, 20, 500, args.repeats, args.seed, as_arrays=True)
    emit("memory.update_ms.median.20x500.arrays", np.median(ms))
    return 0


if __name__ == "__main__":
    sys.exit(main())
