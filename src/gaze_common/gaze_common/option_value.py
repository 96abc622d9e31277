"""Eq. 1 of the paper, the value of a physical option under a belief. ROS-free.

The arm executive decides by it (Q-MDP, arm_executive.qmdp) and the gaze arbiter values
looks by it (eqs. 2-4, gaze_controller.strategies: a look is worth what it adds to an
arm's eq.-1 value), so both call this one module: if they computed eq. 1 apart and
drifted, the arbiter would value looks for an arm that decides otherwise. For one arm
in discrete state s, with Q row ``Q(s, .)`` and option o whose target entity has
particles g in G with weights w(g)::

    V^o = sum_g wbar(g) * cost(g, o),   wbar = w / sum(w)                          (1)
    cost(g, o) = Q(s, o)            if ||hand_target - g|| <= threshold
               = min_o' Q(s, o')    otherwise (the option is predicted to fail)

and, because cost takes only two values,
``V^o = minQ + (Q(s, o) - minQ) * P_within`` with P_within the belief mass within the
threshold of the hand target (:func:`value`, :func:`within_threshold_mass`). ``minQ``
runs over the admissible options only (:func:`admissible`, :func:`min_q`).
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from gaze_common.vocabulary import N_OPTIONS


def admissible(q_row, allowed=None) -> Tuple[np.ndarray, np.ndarray]:
    """``(q (5,), adm (5,) bool)``: the Q row as floats and the options eq. 1 runs over,
    those with a finite Q (NaN marks an inadmissible one) and, if given, ``allowed``."""
    q = np.asarray(q_row, dtype=float).reshape(N_OPTIONS)
    adm = np.isfinite(q)
    if allowed is not None:
        adm &= np.asarray(allowed, dtype=bool).reshape(N_OPTIONS)
    return q, adm


def min_q(q, adm) -> float:
    """min_o' Q(s, o') over the admissible options: what a failed option is worth."""
    return float(q[adm].min())


def value(q_o, q_min, p_within):
    """Eq. 1 in closed form: ``minQ + (Q(s, o) - minQ) * P_within`` (any array shapes
    that broadcast: one option, or every imagined outcome of eq. 3 at once)."""
    return q_min + (q_o - q_min) * p_within


def normalised_weights(weights, n: Optional[int] = None) -> np.ndarray:
    """wbar: weights scaled to sum 1 (uniform when None, all zero or non-finite)."""
    if weights is None:
        return np.full(n, 1.0 / n)
    w = np.asarray(weights, dtype=float)
    total = w.sum()
    if not np.isfinite(total) or total <= 0.0:
        return np.full(w.shape[0], 1.0 / w.shape[0])
    return w / total


def weighted_mean(particles, weights=None) -> np.ndarray:
    """(2,) belief estimate: the weighted mean of the particles (the hand target)."""
    g = np.asarray(particles, dtype=float).reshape(-1, 2)
    return normalised_weights(weights, g.shape[0]) @ g


def within_threshold_mass(particles, weights, hand_target, threshold: float) -> float:
    """P_within: the belief mass of the particles within ``threshold`` of ``hand_target``."""
    g = np.asarray(particles, dtype=float).reshape(-1, 2)
    w = normalised_weights(weights, g.shape[0])
    d2 = ((g - np.asarray(hand_target, dtype=float)) ** 2).sum(axis=1)
    return float(w[d2 <= threshold * threshold].sum())
