"""Eq. 1 (Q-MDP over particles) on hand-made particle sets."""
import numpy as np
import pytest

from arm_executive import qmdp
from arm_executive.smdp import GRASP_OBJECT, MOVE_TO_CONTAINER, MOVE_TO_OBJECT, MOVE_TO_TABLE, RELEASE_OBJECT

THR = 0.01
# onTable/empty/objectsOnTable-like row: moveToObject best, graspObject/release N/A
Q = np.array([-4.0, -5.0, -5.5, np.nan, np.nan])


def gaussian(sigma, n=2000, seed=0, centre=(0.3, -0.2)):
    rng = np.random.default_rng(seed)
    return np.asarray(centre) + sigma * rng.standard_normal((n, 2))


def values_for(particles, weights=None):
    parts = [particles, None, None, None, None]
    ws = [weights, None, None, None, None]
    return qmdp.option_values(Q, parts, ws, threshold=THR)


def test_tight_belief_gives_q():
    v, best, vmax = values_for(gaussian(0.001))
    assert v[MOVE_TO_OBJECT] == pytest.approx(-4.0)
    assert best == MOVE_TO_OBJECT and vmax == pytest.approx(-4.0)
    assert v[MOVE_TO_TABLE] == -5.0 and v[MOVE_TO_CONTAINER] == -5.5   # no target
    assert v[GRASP_OBJECT] == -np.inf and v[RELEASE_OBJECT] == -np.inf


def test_spread_belief_gives_min_q():
    v, best, _ = values_for(gaussian(0.5))
    assert v[MOVE_TO_OBJECT] == pytest.approx(-5.5, abs=0.01)
    assert best == MOVE_TO_TABLE       # the reach is predicted to fail


def test_monotone_in_spread():
    vals = [values_for(gaussian(s, seed=1))[0][MOVE_TO_OBJECT]
            for s in (0.001, 0.003, 0.005, 0.008, 0.012, 0.02, 0.05, 0.2)]
    assert all(a >= b for a, b in zip(vals, vals[1:])), vals
    assert vals[0] > vals[-1]


def test_matches_plain_eq1_with_unnormalised_weights():
    rng = np.random.default_rng(4)
    g = 0.3 + 0.01 * rng.standard_normal((50, 2))
    w = rng.random(50) * 7.0
    v, _, _ = values_for(g, w)
    # paper form: (1/|G|) sum weight(g) cost(g, o) with weights of mean 1
    wm = w / w.mean()
    target = (w[:, None] * g).sum(0) / w.sum()
    cost = [Q[0] if np.linalg.norm(target - gi) <= THR else -5.5 for gi in g]
    assert v[0] == pytest.approx(sum(wi * c for wi, c in zip(wm, cost)) / len(g))


def test_given_hand_target_and_admissible_mask():
    g = gaussian(0.002)
    parts = [g, None, None, None, None]
    far = np.array([1.0, 1.0])
    v, _, _ = qmdp.option_values(Q, parts, hand_targets=[far, None, None, None, None],
                                 threshold=THR)
    assert v[0] == pytest.approx(-5.5)
    v, best, _ = qmdp.option_values(Q, parts, threshold=THR,
                                    admissible=[False, True, True, False, False])
    assert v[0] == -np.inf and best == MOVE_TO_TABLE
    v, best, vmax = qmdp.option_values(np.full(5, np.nan), parts, threshold=THR)
    assert best == -1 and vmax == -np.inf


def test_choose_object_target():
    objs = [(7, gaussian(0.02, centre=(0.3, -0.2)), None),      # spread
            (3, gaussian(0.001, centre=(0.3, -0.1)), None),     # tight
            (9, gaussian(0.0005, centre=(0.3, 0.2)), None)]     # tight, left side
    eid, v = qmdp.choose_object_target(Q, objs, THR, side="right")
    assert eid == 3 and v == pytest.approx(-4.0)
    eid, _ = qmdp.choose_object_target(Q, objs, THR)
    assert eid == 3                      # tie with 9 -> lowest id
    eid, _ = qmdp.choose_object_target(Q, objs, THR, hand_xy=(0.3, 0.25))
    assert eid == 9                      # tie -> nearest to the hand
    assert qmdp.choose_object_target(Q, [], THR) == (0, -np.inf)
    assert qmdp.choose_object_target(Q, objs, THR, side="left")[0] == 9
