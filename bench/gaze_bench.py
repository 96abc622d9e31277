#!/usr/bin/env python3
"""Decision time of the gaze strategies (paper: reward-based took 0.65 s on average).

Prints JSON lines {"name", "value", "unit"} on stdout: for every gaze strategy, the
median and p95 decision time at 10 entities x 200 particles x 20 imagined observations
(2 arms, each targeting one object and its container, one of them running an option
that ends 0.5-3 s from now, beliefs last seen 0-3 s ago, FoV 60 x 40 deg):
``gaze.<strategy>.decision_ms.median`` / ``.p95`` (goal: median < 5 ms each, moonshot
< 1 ms); and for the paper's model (reward) the same at several sizes
(``gaze.decision_ms.median.e<E>_p<P>_o<O>``). Diagnostics (which observation model was used) go to stderr.

``--rounds R`` repeats the whole measurement R times and reports the median over the rounds
of each figure (each round's figures on stderr). ``--clock thread`` times each decision by
its thread's CPU time instead of the wall clock (``decision_time_s``): a machine busy with
other work inflates wall times far more than CPU times. ``--strategies a,b`` limits the
per-strategy figures (and, without ``reward``, skips the sizes).

``--against-tree PATH`` also measures another checkout's strategies, say today's code in a
worktree, beside this one in the same run: both run the same scenes in two worker
processes (this script, each with its checkout's ``src`` first on the path), which take
turns every 20 decisions so that both see the same load; each figure is then printed for
this tree as above, for the other as ``<name>.against``, and their ratio as
``gaze.<strategy>.speedup`` (the other tree's median over this one's; per round, median over
the rounds).

    tools/run python bench/gaze_bench.py --against-tree ../wt-ref --rounds 5 --clock thread

``--exp-float32`` turns on the strategies' ``exp_float32`` option (CHANGED ARITHMETIC, off by
default and in every trial: eq. 3's posterior weights by a float32 exp()), to measure it.

Observation model: gaze_common's ObservationModel, loaded from the shipped file if
present, else fitted on synthetic calibration samples drawn from gaze_common's
SyntheticIsotropicModel.
"""
import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: whose strategies to time: this checkout's, or (a worker of --against-tree) another's
_TREE = sys.argv[sys.argv.index("--worker") + 1] if "--worker" in sys.argv[:-1] else _ROOT
for _pkg in ("gaze_common", "gaze_controller", "arm_executive"):
    _p = os.path.join(_TREE, "src", _pkg)
    if _p not in sys.path:
        sys.path.insert(0, _p)
if "--worker" in sys.argv[:-1]:     # the tree's plugin example too (its entry point names the module)
    sys.path.insert(0, os.path.join(_TREE, "examples", "gaze_strategy_example"))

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


CHUNK = 20          # decisions per scene, and per turn of the two trees' workers


def decision_times(strategy, model, in_view, n_entities, n_particles, n_omega, decisions,
                   seed=0, clock="wall"):
    """Yields the decision times (ms) scene by scene (CHUNK decisions each): by
    ``decision_time_s`` (wall) or by the thread's CPU time (``clock="thread"``)."""
    rng = np.random.default_rng(seed)
    times = []
    for d in range(decisions):
        if d % CHUNK == 0:
            if times:
                yield times
                times = []
            beliefs, arms = scene(rng, n_entities, n_particles)
        c = GazeContext(beliefs=beliefs, arms=arms, camera_xyz=CAMERA,
                        fixation_xyz=np.array([0.3, 0.0, 0.0]), model=model, k=1.0,
                        n_imagined=n_omega, rng=rng, in_view=in_view, table_z=TABLE.z, now=NOW)
        if clock == "thread":
            t0 = time.thread_time()
            strategy.decide(c)
            times.append((time.thread_time() - t0) * 1e3)
        else:
            times.append(strategy.decide(c).decision_time_s * 1e3)
    if times:
        yield times


def time_strategy(strategy, model, in_view, n_entities, n_particles, n_omega, decisions,
                  seed=0, clock="wall"):
    times = [t for chunk in decision_times(strategy, model, in_view, n_entities, n_particles,
                                           n_omega, decisions, seed, clock) for t in chunk]
    return float(np.median(times)), float(np.percentile(times, 95))


def emit(name, value, unit="ms"):
    print(json.dumps({"name": name, "value": round(value, 4), "unit": unit}), flush=True)


SIZES = [(3, 100, 10, 200), (5, 200, 20, 200), (10, 200, 20, 400), (10, 500, 20, 100),
         (20, 200, 20, 100), (10, 200, 50, 100)]


def jobs(strategies):
    """(key, strategy name, (entities, particles, omegas), decisions) of one round."""
    out = []
    if "reward" in strategies:
        out += [(f"e{e}_p{p}_o{o}", "reward", (e, p, o), n) for e, p, o, n in SIZES]
    out += [(name, name, (10, 200, 20), 400) for name in strategies]
    return out


class _Runner:
    """Runs jobs in this process: each a fresh strategy, 10 warm-up decisions, then its
    decisions chunk by chunk."""

    def __init__(self, clock, exp_float32=False):
        self.clock = clock
        self.exp_float32 = exp_float32
        self.model = observation_model()
        self.in_view = make_in_view(CAMERA, 60.0, 40.0, TABLE.z)
        self.search = TableSearch(TABLE, self.in_view)
        self.live = {}

    def start(self, key, name, size, decisions):
        cls = RewardBasedStrategy if name == "reward" and key != name else strategy_registry.load(name)
        strategy = cls(search=self.search, seed=1)
        if self.exp_float32 and hasattr(strategy, "exp_float32"):
            strategy.exp_float32 = True           # the changed-arithmetic option
        time_strategy(strategy, self.model, self.in_view, *size, 10, clock=self.clock)     # warm-up
        self.live[key] = decision_times(strategy, self.model, self.in_view, *size, decisions,
                                        clock=self.clock)

    def next(self, key):
        """The next chunk of times of job ``key``, [] when it is done."""
        chunk = next(self.live[key], [])
        if not chunk:
            del self.live[key]
        return chunk


class _Worker:
    """A runner in a subprocess (this script with --worker TREE): the same protocol over pipes."""

    def __init__(self, tree, clock, exp_float32=False):
        self.proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--clock", clock]
                                     + (["--exp-float32"] if exp_float32 else [])
                                     + ["--worker", os.path.abspath(tree)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def _ask(self, msg):
        self.proc.stdin.write(json.dumps(msg) + "\n")
        self.proc.stdin.flush()
        got = json.loads(self.proc.stdout.readline() or '{"error": "worker exited"}')
        if "error" in got:
            raise RuntimeError(got["error"])
        return got

    def start(self, key, name, size, decisions):
        self._ask({"start": [key, name, list(size), decisions]})

    def next(self, key):
        return self._ask({"next": key})["times"]

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def serve(clock, exp_float32=False):
    """--worker: answer the runner protocol on stdin/stdout, one JSON line each."""
    runner = _Runner(clock, exp_float32)
    for line in sys.stdin:
        msg = json.loads(line)
        try:
            if "start" in msg:
                runner.start(*msg["start"])
                out = {"ok": True}
            else:
                out = {"times": runner.next(msg["next"])}
        except Exception as err:         # reported to the runner, which names the job
            out = {"error": f"{err.__class__.__name__}: {err}"}
        print(json.dumps(out), flush=True)


def run_round(runners, round_jobs):
    """{tree: {key: [times]}}: every job on every runner, taking turns chunk by chunk
    (the first runner starts odd chunks, the second even ones)."""
    out = {tree: {} for tree in runners}
    for key, name, size, decisions in round_jobs:
        live = []
        for tree, runner in runners.items():
            try:
                runner.start(key, name, size, decisions)
                live.append(tree)
                out[tree][key] = []
            except RuntimeError as err:
                print(f"[gaze_bench] {tree}: {key} not run ({err})", file=sys.stderr)
        turn = 0
        while live:
            order = live if turn % 2 == 0 else live[::-1]
            for tree in list(order):
                chunk = runners[tree].next(key)
                if chunk:
                    out[tree][key] += chunk
                else:
                    live.remove(tree)
            turn += 1
    return out


def figures(times_by_key, suffix=""):
    """{figure name: value} of one tree's round."""
    out = {}
    for key, times in times_by_key.items():
        if not times:
            continue
        med, p95 = float(np.median(times)), float(np.percentile(times, 95))
        if key.startswith("e") and "_p" in key:                 # a size of the paper's model
            out[f"gaze.decision_ms.median.{key}{suffix}"] = med
            out[f"gaze.decision_ms.p95.{key}{suffix}"] = p95
            if key == "e10_p200_o20":
                out[f"gaze.decision_ms.median{suffix}"] = med
                out[f"gaze.decision_ms.p95{suffix}"] = p95
        else:
            out[f"gaze.{key}.decision_ms.median{suffix}"] = med
            out[f"gaze.{key}.decision_ms.p95{suffix}"] = p95
    return out


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=1, help="measurements to take the median of (default 1)")
    ap.add_argument("--clock", choices=("wall", "thread"), default="wall",
                    help="time decisions by the wall clock (default) or the thread's CPU time")
    ap.add_argument("--strategies", help="comma-separated strategies to time (default: every registered one)")
    ap.add_argument("--against-tree", metavar="PATH",
                    help="another checkout whose strategies to time beside this one's, taking turns")
    ap.add_argument("--exp-float32", action="store_true",
                    help="CHANGED ARITHMETIC: the strategies' exp_float32 option on (in both trees, where "
                         "they have it); off by default, as in every trial")
    ap.add_argument("--worker", metavar="TREE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error("--rounds must be >= 1")
    if args.against_tree and not os.path.isdir(os.path.join(args.against_tree, "src", "gaze_controller")):
        ap.error(f"--against-tree {args.against_tree}: no src/gaze_controller there")
    return args


def main(argv=None):
    args = parse_args(argv)
    if args.worker:
        return serve(args.clock, args.exp_float32)
    names = strategy_registry.names()      # every registered strategy, at its constructor's defaults
    if args.strategies:
        wanted = [n.strip() for n in args.strategies.split(",") if n.strip()]
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise SystemExit(f"gaze_bench: unknown strategies {unknown} (registered: {', '.join(names)})")
        names = [n for n in names if n in wanted]
    if args.against_tree:
        runners = {"this": _Worker(_ROOT, args.clock, args.exp_float32),
                   "against": _Worker(args.against_tree, args.clock, args.exp_float32)}
    else:
        runners = {"this": _Runner(args.clock, args.exp_float32)}
    t0 = time.perf_counter()
    rounds = []
    for r in range(args.rounds):
        got = run_round(runners, jobs(names))
        fig = figures(got["this"])
        if args.against_tree:
            fig.update(figures(got["against"], ".against"))
            for key in got["this"]:
                if got["this"][key] and got["against"].get(key):
                    ratio = float(np.median(got["against"][key]) / np.median(got["this"][key]))
                    fig[f"gaze.{key}.speedup" if not key.startswith("e") or "_p" not in key
                        else f"gaze.speedup.{key}"] = ratio
        rounds.append(fig)
        if args.rounds > 1:
            print(f"[gaze_bench] round {r + 1}: " + json.dumps({k: round(v, 4) for k, v in fig.items()}),
                  file=sys.stderr)
    for runner in runners.values():
        getattr(runner, "close", lambda: None)()
    for name in rounds[0]:
        vals = [f[name] for f in rounds if name in f]
        emit(name, float(np.median(vals)), "x" if "speedup" in name else "ms")
    print(f"[gaze_bench] done in {time.perf_counter() - t0:.1f} s ({args.rounds} round(s), "
          f"clock {args.clock}{', against ' + args.against_tree if args.against_tree else ''}"
          f"{', exp_float32 ON (changed arithmetic)' if args.exp_float32 else ''})",
          file=sys.stderr)


if __name__ == "__main__":
    main()
