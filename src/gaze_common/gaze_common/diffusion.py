"""The diffusion law of the visual memory: when an unseen entity's belief spreads, and by how much.

The paper (Nunez-Varela et al., SAB 2012, Sec. 2.2, "Visual Analysis"): "an entity not
seen for more than 1.5 s gets zero-mean Gaussian noise of 1.0 cm standard deviation added
to its estimate". It does not say whether that happens once or again while the entity
stays unseen, so the law is a trial condition (gaze_common.condition_table:
``diffusion_law``, ``diffusion_after_s``, ``diffusion_interval_s``, ``diffusion_sigma_m``),
announced with the trial, and this one class is what the visual memory
(visual_memory.memory.VisualMemory.diffuse) applies and what the timing-aware strategy
(gaze_controller.strategies.TimedRewardStrategy) predicts with, so the two cannot disagree:

* ``periodic`` (the default, this project's reading until the law was a condition):
  event j = 1, 2, ... falls at last_seen + after_s + (j - 1) * interval_s; after n events
  each coordinate has gained variance n * sigma_m^2.
* ``single`` (the literal reading): one event at last_seen + after_s, none after; the
  belief gains sigma_m^2 once per time it leaves view. ``interval_s`` is not used.

An event "falls at" a time T in the sense of "more than after_s": it is due at every
t > T. A full view resets last_seen (the count starts again). ROS-free and numpy-only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the laws (condition_table: diffusion_law's choices), today's first
LAWS = ("periodic", "single")


@dataclass(frozen=True)
class DiffusionLaw:
    """One trial's diffusion law; defaults are the paper's 1.5 s and 1 cm, periodic."""

    after_s: float = 1.5        # delay: unseen for more than this, the first event
    interval_s: float = 1.5     # periodic: the time between events after the first
    sigma_m: float = 0.01       # std dev (m) per coordinate of one event's noise
    law: str = "periodic"

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"diffusion_law must be one of {', '.join(LAWS)}, got {self.law!r}")
        for name in ("after_s", "interval_s", "sigma_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"diffusion {name} must be a finite number >= 0, got {v!r}")
        if not self.interval_s > 0:
            raise ValueError(f"diffusion interval_s must be > 0, got {self.interval_s!r}")

    @classmethod
    def of(cls, conditions) -> "DiffusionLaw":
        """The law of trial conditions ``conditions``: a mapping of the condition names
        (gaze_common.convert.conditions_of_msg of a TrialConditions message) or an object
        with them as attributes (gaze_experiments.conditions.Conditions)."""
        get = conditions.__getitem__ if isinstance(conditions, dict) else lambda k: getattr(conditions, k)
        return cls(float(get("diffusion_after_s")), float(get("diffusion_interval_s")),
                   float(get("diffusion_sigma_m")), str(get("diffusion_law")))

    def events(self, last_seen, t):
        """The number of events due by time ``t`` for an entity last seen at ``last_seen``
        (arrays broadcast; int64)."""
        late = np.asarray(t, dtype=float) - np.asarray(last_seen, dtype=float) - self.after_s
        if self.law == "single":
            return (late > 0).astype(np.int64)
        return np.where(late > 0, np.ceil(late / self.interval_s), 0).astype(np.int64)

    def event_time(self, last_seen, j):
        """The time event ``j`` (1, 2, ...; single: only 1) falls at."""
        if self.law == "single" and j != 1:
            raise ValueError(f"the single law has one event, not event {j}")
        return last_seen + self.after_s + (j - 1) * self.interval_s

    def variance(self, last_seen, t):
        """The variance (m^2, per coordinate) the events due by ``t`` add to a belief last
        seen at ``last_seen``: events * sigma_m^2 (independent zero-mean Gaussian draws)."""
        return self.events(last_seen, t) * self.sigma_m ** 2
