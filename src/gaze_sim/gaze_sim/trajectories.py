"""Minimum-jerk interpolation (Flash & Hogan), the profile iCub's controllers use.

Both the arms and the gaze move joints along straight lines in joint space with the
min-jerk time law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5: zero velocity and
acceleration at both ends, so consecutive segments join smoothly.
"""
from __future__ import annotations

import numpy as np


def min_jerk_profile(tau):
    """Fraction of the way s(tau) for normalised time tau (clipped to [0, 1])."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def min_jerk_rate(tau):
    """ds/dtau of the profile (multiply by 1/T for a velocity)."""
    tau = np.clip(tau, 0.0, 1.0)
    return 30.0 * tau ** 2 * (1.0 - tau) ** 2


def min_jerk(q0, q1, duration: float, t):
    """Positions at time(s) ``t`` from ``q0`` to ``q1`` in ``duration`` seconds.

    ``q0``/``q1`` are (J,) arrays; scalar ``t`` gives (J,), a (T,) array gives (T, J).
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    if duration <= 0.0:
        s = np.ones_like(np.asarray(t, dtype=float))
    else:
        s = min_jerk_profile(np.asarray(t, dtype=float) / duration)
    return q0 + np.multiply.outer(s, q1 - q0)


class MinJerkSegment:
    """One min-jerk move between two joint vectors, started at ``t0`` (sim time)."""

    __slots__ = ("q0", "q1", "dq", "t0", "duration")

    def __init__(self, q0, q1, t0: float, duration: float):
        self.q0 = np.asarray(q0, dtype=float).copy()
        self.q1 = np.asarray(q1, dtype=float).copy()
        self.dq = self.q1 - self.q0
        self.t0 = float(t0)
        self.duration = float(duration)

    def progress(self, t: float) -> float:
        """s(tau) in [0, 1] at a scalar time: the fraction of the joint-space line done."""
        if self.duration <= 0.0:
            return 1.0
        tau = (t - self.t0) / self.duration
        if tau <= 0.0:
            return 0.0
        if tau >= 1.0:
            return 1.0
        return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))

    def at(self, t):
        """Positions at scalar t (fast path, called every physics step) or at an array of times."""
        if np.ndim(t) == 0:
            return self.q0 + self.progress(float(t)) * self.dq
        return min_jerk(self.q0, self.q1, self.duration, np.asarray(t, dtype=float) - self.t0)

    def velocity(self, t: float) -> np.ndarray:
        if self.duration <= 0.0:
            return np.zeros_like(self.q0)
        return (self.q1 - self.q0) * (min_jerk_rate((t - self.t0) / self.duration) / self.duration)

    def done(self, t: float) -> bool:
        return t >= self.t0 + self.duration - 1e-9

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration
