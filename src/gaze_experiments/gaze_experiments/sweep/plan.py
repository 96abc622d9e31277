"""The sweep's plan: which trials, in which order (plain Python, no ROS).

Trial i of a condition uses seed ``base_seed + i`` under every strategy, so strategies
are compared on the same seeds. Trials run in the order trial index, condition,
strategy: an interrupted sweep has its first trials of every cell, not all trials of
its first cells.
"""
import math
from dataclasses import dataclass

from gaze_common.vocabulary import PAPER_STRATEGIES
from gaze_experiments.conditions import Conditions, make_conditions
from gaze_experiments.sweep.results import trial_key


@dataclass(frozen=True)
class TrialSpec:
    key: str
    index: int                  # trial i of its condition: seed = base_seed + i
    base_seed: int
    conditions: Conditions


def build_plan(conditions, strategies=PAPER_STRATEGIES, trials=1, base_seed=1000):
    """Trials of every condition x strategy, trial index outermost, duplicates merged.

    ``conditions`` are Conditions (their seed and strategy are replaced) or mappings
    for make_conditions. The same (conditions, seed) under two panels is one trial."""
    conds = [c if isinstance(c, Conditions) else make_conditions(c) for c in conditions]
    plan, seen = [], set()
    for i in range(trials):
        for c in conds:
            for s in strategies:
                spec_c = make_conditions(c.as_dict(), seed=base_seed + i, strategy=s)
                key = trial_key(spec_c)
                if key in seen:
                    continue
                seen.add(key)
                plan.append(TrialSpec(key, i, base_seed, spec_c))
    return plan


def fmt_duration(s):
    if s is None or not math.isfinite(s):
        return "?"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{(s % 3600) // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


def describe(c):
    h, v = c.fov_deg
    return (f"{c.strategy}{'' if c.search == 'raster' else ' search ' + c.search} seed {c.seed} "
            f"thr {c.threshold * 100:g} cm k {c.noise_factor:g} "
            f"FoV {h:g}x{v:g} plane {c.depth_plane}")
