"""Option-duration variability: each execution's duration about the paper's mean.

The paper gives each option's *average* completion time, "obtained by executing all
options in sequence for 60 minutes" (Sec. 2, "Modelling the task": moveToObject 2.65 s,
moveToTable 2.95 s, moveToContainer 3.25 s, graspObject 2.87 s, releaseObject 1.0 s), so
the real controllers' durations vary about those means; by how much it does not say. The
trial condition ``duration_cv`` (gaze_common.condition_table) is that variability, as a
coefficient of variation c = sd / mean:

* c = 0 (the default): every execution lasts exactly the mean, and nothing is drawn (a
  trial is the one it was before the condition existed);
* c > 0: each execution's duration is drawn from a gamma distribution of shape
  1 / c^2 and scale mean * c^2, whose mean is exactly the paper's mean and whose sd is
  exactly c * mean. Gamma because it is positive (a duration cannot be negative, a normal
  law can), has exactly those two moments for every c in (0, 1], and is the exponential
  law at c = 1 (a memoryless duration: the widest spread of the range); for c < 1 its
  shape exceeds 1, so its density vanishes at 0 (no near-instant option) and is
  right-skewed like a completion time (a lognormal would do as well; gamma is the simplest
  with an exact mean and sd).

Each arm draws from a stream of its own (:func:`duration_stream`), keyed by the trial's
seed and the arm, in the order of that arm's executions: the n-th option the arm starts
gets the n-th draw, so the same seed gives the same trial in lockstep whatever the other
arm does. The simulator scales every phase of the option by drawn / mean (gaze_sim.options),
so the option takes the drawn time; the executives and the gaze arbiter still predict the
means (as a robot would: it knows its options' average durations, not the next one's).
ROS-free, numpy only.
"""
from __future__ import annotations

import math

import numpy as np

#: the spawn key of the duration streams under a trial's seed: the world's own streams are
#: children 0 (spawning) and 1 (the camera's extra noise) of SeedSequence(seed)
DURATION_STREAM = 2


def duration_stream(seed: int, arm_index: int) -> np.random.Generator:
    """The generator of arm ``arm_index``'s (gaze_common.vocabulary.SIDES order) durations
    in the trial of ``seed``: a stream of its own, independent of the world's others."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(DURATION_STREAM, int(arm_index))))


def check_cv(cv: float) -> float:
    cv = float(cv)
    if not (math.isfinite(cv) and 0.0 <= cv <= 1.0):
        raise ValueError(f"duration_cv must be in [0, 1], got {cv!r}")
    return cv


def draw_duration(mean: float, cv: float, rng: np.random.Generator | None) -> float:
    """One execution's duration (s): exactly ``mean`` at ``cv`` 0 (``rng`` is not touched:
    it may be None), else a gamma draw of that mean and sd ``cv * mean`` (module doc)."""
    cv = check_cv(cv)
    if cv == 0.0:
        return float(mean)
    shape = 1.0 / (cv * cv)
    return float(rng.gamma(shape, float(mean) * cv * cv))


class DurationDraws:
    """One arm's durations in one trial: :meth:`factor` per option execution."""

    def __init__(self, cv: float = 0.0, rng: np.random.Generator | None = None):
        self.cv = check_cv(cv)
        if self.cv > 0.0 and rng is None:
            raise ValueError("duration_cv > 0 needs a generator")
        self.rng = rng
        self.draws = 0                   # executions drawn so far (0 at cv 0)

    def duration(self, mean: float) -> float:
        """This execution's duration of an option of mean ``mean`` (s)."""
        if self.cv == 0.0:
            return float(mean)
        self.draws += 1
        return draw_duration(mean, self.cv, self.rng)

    def factor(self, mean: float) -> float:
        """drawn / mean: what every phase of the option is scaled by (exactly 1.0 at cv 0)."""
        if self.cv == 0.0:
            return 1.0
        return self.duration(mean) / float(mean)
