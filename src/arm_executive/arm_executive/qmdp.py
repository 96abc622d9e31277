"""Physical action selection by Q-MDP over particle beliefs (paper eq. 1), ROS-free.
Eq. 1 itself is gaze_common.option_value, shared with the gaze arbiter.

For one arm in discrete state s, with Q row ``Q(s, .)`` and option o whose target
entity e has particles g in G with weights w(g)::

    V^o = sum_g wbar(g) * cost(g, o),   wbar = w / sum(w)
    cost(g, o) = Q(s, o)            if ||hand_target - g|| <= threshold
               = min_o' Q(s, o')    otherwise (the option is predicted to fail)
    o* = argmax_o V^o

The paper writes ``(1/|G|) sum_g weight(g) cost(g, o)``; with weights normalised to
mean 1 (sum |G|) that is the same as the normalised sum used here, which also works
for weights in any scale. Because cost takes only two values, eq. 1 is

    V^o = minQ + (Q(s, o) - minQ) * P_within,  P_within = sum of wbar(g) within threshold

i.e. Q(s, o) discounted by the belief's probability that the option succeeds. The
hand target is where the controller would send the hand: the belief's weighted mean
unless the caller supplies another point (e.g. the current hand position for
graspObject). Options whose target is known exactly (moveToTable: table centre) or
which have none (releaseObject) get ``V^o = Q(s, o)``. ``minQ`` and the argmax run
over the admissible options only; inadmissible options get ``-inf``.
"""
from __future__ import annotations

from typing import Iterable, Optional, Sequence, Tuple

import numpy as np

from arm_executive.smdp import MOVE_TO_OBJECT, N_OPTIONS
from gaze_common import option_value as eq1
from gaze_common.option_value import normalised_weights, weighted_mean, within_threshold_mass

# eq. 1's pieces live in gaze_common.option_value, which the gaze arbiter calls too
__all__ = ["choose_object_target", "normalised_weights", "on_side", "option_values", "weighted_mean",
           "within_threshold_mass"]


def option_values(q_row, particles_by_option: Sequence, weights_by_option=None,
                  hand_targets=None, threshold: float = 0.01,
                  admissible=None) -> Tuple[np.ndarray, int, float]:
    """Eq. 1 for every option of one arm: ``(V (5,), argmax option, max V)``.

    ``q_row``: (5,) Q(s, .), NaN allowed for inadmissible options.
    ``particles_by_option``: 5 entries, each an (N, 2) particle array of the option's
    target entity, or None when the target is known exactly / absent (V^o = Q(s, o)).
    ``weights_by_option``: 5 entries of (N,) weights or None (uniform); or None.
    ``hand_targets``: 5 entries of (2,) points or None (weighted mean); or None.
    ``threshold``: reach/grasp sensitivity in metres (success iff offset <= it).
    ``admissible``: (5,) bool; default: where ``q_row`` is finite.
    Ties in the argmax go to the lowest option index (design order). With no
    admissible option, returns all -inf, -1, -inf.
    """
    q, adm = eq1.admissible(q_row, admissible)
    values = np.full(N_OPTIONS, -np.inf)
    if not adm.any():
        return values, -1, -np.inf
    q_min = eq1.min_q(q, adm)
    for o in np.flatnonzero(adm):
        particles = particles_by_option[o] if particles_by_option is not None else None
        if particles is None:
            values[o] = q[o]
            continue
        w = weights_by_option[o] if weights_by_option is not None else None
        target = hand_targets[o] if hand_targets is not None else None
        if target is None:
            target = weighted_mean(particles, w)
        values[o] = eq1.value(q[o], q_min, within_threshold_mass(particles, w, target, threshold))
    best = int(np.argmax(values))
    return values, best, float(values[best])


def on_side(side: str, xy) -> np.ndarray:
    """Whether points belong to an arm's side (REP-103: right owns y < 0, left y > 0)."""
    y = np.asarray(xy, dtype=float).reshape(-1, 2)[:, 1]
    if side == "right":
        return y < 0.0
    if side == "left":
        return y > 0.0
    raise ValueError(f"side must be 'right' or 'left', got {side!r}")


def choose_object_target(q_row, objects: Iterable, threshold: float,
                         admissible=None, hand_xy=None, side: Optional[str] = None,
                         option: int = MOVE_TO_OBJECT,
                         tie_tolerance: float = 1e-9) -> Tuple[int, float]:
    """Pick the object an arm should reach: highest eq.-1 value of ``option``.

    ``objects``: iterable of ``(entity_id, particles (N,2), weights (N,) or None)``.
    ``side``: keep only objects whose belief mean is on that arm's side.
    Every candidate uses the same Q(s, o) and minQ, so this picks the object the
    belief says is most likely within the threshold of its own mean, i.e. the one the
    reach is most likely to succeed on. Ties (within ``tie_tolerance``): the object
    nearest to ``hand_xy`` if given, then the lowest entity id (deterministic).
    Returns ``(entity_id, V^o)``, or ``(0, -inf)`` when there is no candidate or the
    option is not admissible.
    """
    q, adm = eq1.admissible(q_row, admissible)
    if not adm[option]:
        return 0, -np.inf
    q_min = eq1.min_q(q, adm)
    best = None   # (value, -distance, -id) compared lexicographically with tolerance
    for entity_id, particles, weights in objects:
        mean = weighted_mean(particles, weights)
        if side is not None and not on_side(side, mean)[0]:
            continue
        value = eq1.value(q[option], q_min, within_threshold_mass(particles, weights, mean, threshold))
        dist = 0.0 if hand_xy is None else float(
            np.hypot(*(mean - np.asarray(hand_xy, dtype=float))))
        cand = (value, dist, int(entity_id))
        if best is None or cand[0] > best[0] + tie_tolerance or (
                abs(cand[0] - best[0]) <= tie_tolerance and cand[1:] < best[1:]):
            best = cand
    if best is None:
        return 0, -np.inf
    return best[2], float(best[0])
