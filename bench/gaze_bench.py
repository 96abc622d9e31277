#!/usr/bin/env python3
"""Decision time of the gaze strategies (paper: reward-based took 0.65 s on average).

Prints JSON lines {"name", "value", "unit"} on stdout: for every gaze strategy, the
median and p95 decision time at 10 entities x 200 particles x 20 imagined observations
(2 arms, each targeting one object and its container, one of them running an option
that ends 0.5-3 s from now, beliefs last seen 0-3 s ago, FoV 60 x 40 deg):
``gaze.<strategy>.decision_ms.median`` / ``.p95`` (goal: median < 5 ms each, moonshot
< 1 ms); and for the paper's model (reward) the same at several sizes
(``gaze.decision_ms.median.e<E>_p<P>_o<O>``). Diagnostics (which observation model was used) go to stderr.

Observation model: gaze_common's ObservationModel, loaded from the shipped file if
present, else fitted on synthetic calibration samples drawn from gaze_common's
SyntheticIsotropicModel.
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import sys
import time

import numpy as np

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ("gaze_common", "gaze_controller", "arm_executive"):
    _p = os.path.join(_ROOT, "src", _pkg)
    if _p not in sys.path:
        sys.path.insert(0, _p)

from gaze_common import strategy_registry  # noqa: E402
from gaze_common.observation_model import ObservationModel  # noqa: E402
from gaze_common.testing import SyntheticIsotropicModel  # noqa: E402
from gaze_common.vocabulary import (  # noqa: E402
    KIND_CONTAINER,
    KIND_OBJECT,
)
from gaze_controller.search import TableGeometry, TableSearch, make_in_view  # noqa: E402
from gaze_controller.strategies import (  # noqa: E402
    ArmStatus,
    EntityBelief,
    GazeContext,
    RewardBasedStrategy,
)

TABLE = TableGeometry(centre_xy=(0.30, 0.0), size_xy=(0.40, 0.80), z=0.0)
CAMERA = np.array([0.0, -0.03, 0.35])
NAN = float("nan")
NOW = 100.0                                       # sim s of the decisions
Q_ROW = np.array([-4.0, -5.0, -5.5, NAN, NAN])   # onTable/empty/objectsOnTable-like


def observation_model():
    try:
        model = ObservationModel.load()
        print(f"[gaze_bench] observation model: shipped file {ObservationModel.default_path()}",
              file=sys.stderr)
        return model
    except Exception as err:
        print(f"[gaze_bench] no shipped observation model ({err.__class__.__name__}); "
              "fitting gaze_common ObservationModel on synthetic samples", file=sys.stderr)
    rng = np.random.default_rng(0)
    n = 20000
    (x0, x1), (y0, y1) = TABLE.bounds
    fix = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), np.zeros(n)])
    true = fix[:, :2] + rng.uniform(-0.2, 0.2, (n, 2))
    cam = np.tile(CAMERA, (n, 1))
    est = SyntheticIsotropicModel().sample(true, cam, fix, rng)
    return ObservationModel.fit({"camera_xyz": cam, "fixation_xyz": fix, "true_xy": true,
                                 "estimate_xy": est}, created_by="gaze_bench synthetic",
                                seed=0)


def scene(rng, n_entities, n_particles):
    """Containers 1 (right) and 2 (left), objects 3.. on both sides, mixed spreads."""
    (x0, x1), (y0, y1) = TABLE.bounds
    beliefs = []
    for i in range(n_entities):
        eid = i + 1
        side = -1.0 if i % 2 == 0 else 1.0
        if i < 2:
            centre, sigma, kind = (0.30, side * 0.3), 0.004, KIND_CONTAINER
        else:
            centre = (rng.uniform(x0 + 0.03, x1 - 0.03), side * rng.uniform(0.03, y1 - 0.03))
            sigma, kind = rng.uniform(0.002, 0.03), KIND_OBJECT
        parts = np.asarray(centre) + sigma * rng.standard_normal((n_particles, 2))
        beliefs.append(EntityBelief(eid, kind, parts, rng.uniform(0.5, 1.5, n_particles)))
    obj_r = next((b.entity_id for b in beliefs[2:] if b.particles[:, 1].mean() < 0), 0)
    obj_l = next((b.entity_id for b in beliefs[2:] if b.particles[:, 1].mean() > 0), 0)
    for b in beliefs:        # for the timing-aware variant: when each was last seen
        b.last_seen = NOW - rng.uniform(0.0, 3.0)
    arms = [ArmStatus("right", 5, Q_ROW, [obj_r, 0, 1, 0, 0], threshold=0.01,
                      decision_time=NOW + rng.uniform(0.5, 3.0)),
            ArmStatus("left", 5, Q_ROW, [obj_l, 0, 2 if n_entities > 1 else 0, 0, 0],
                      threshold=0.01)]
    return beliefs, arms


def time_strategy(strategy, model, in_view, n_entities, n_particles, n_omega, decisions,
                  seed=0):
    rng = np.random.default_rng(seed)
    times = []
    for d in range(decisions):
        if d % 20 == 0:
            beliefs, arms = scene(rng, n_entities, n_particles)
        c = GazeContext(beliefs=beliefs, arms=arms, camera_xyz=CAMERA,
                        fixation_xyz=np.array([0.3, 0.0, 0.0]), model=model, k=1.0,
                        n_imagined=n_omega, rng=rng, in_view=in_view, table_z=TABLE.z, now=NOW)
        times.append(strategy.decide(c).decision_time_s * 1e3)
    return float(np.median(times)), float(np.percentile(times, 95))


def emit(name, value, unit="ms"):
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit}), flush=True)


def main(argv=None):
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    model = observation_model()
    in_view = make_in_view(CAMERA, 60.0, 40.0, TABLE.z)
    search = TableSearch(TABLE, in_view)
    t0 = time.perf_counter()
    sizes = [(3, 100, 10, 200), (5, 200, 20, 200), (10, 200, 20, 400), (10, 500, 20, 100),
             (20, 200, 20, 100), (10, 200, 50, 100)]
    for n_e, n_p, n_o, decisions in sizes:
        strategy = RewardBasedStrategy(search=search, seed=1)
        time_strategy(strategy, model, in_view, n_e, n_p, n_o, 10)        # warm-up
        med, p95 = time_strategy(strategy, model, in_view, n_e, n_p, n_o, decisions)
        tag = f"e{n_e}_p{n_p}_o{n_o}"
        emit(f"gaze.decision_ms.median.{tag}", med)
        emit(f"gaze.decision_ms.p95.{tag}", p95)
        if (n_e, n_p, n_o) == (10, 200, 20):
            emit("gaze.decision_ms.median", med)
            emit("gaze.decision_ms.p95", p95)
    for name in strategy_registry.names():     # every registered strategy, at its constructor's defaults
        strategy = strategy_registry.load(name)(search=search, seed=1)
        time_strategy(strategy, model, in_view, 10, 200, 20, 10)          # warm-up
        med, p95 = time_strategy(strategy, model, in_view, 10, 200, 20, 400)
        emit(f"gaze.{name}.decision_ms.median", med)
        emit(f"gaze.{name}.decision_ms.p95", p95)
    print(f"[gaze_bench] done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
