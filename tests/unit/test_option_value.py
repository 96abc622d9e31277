"""Eq. 1 is one module (gaze_common.option_value): its closed form is the paper's sum, and
the gaze arbiter values every option of an arm as the arm's executive does. No ROS."""
import numpy as np
import pytest

from arm_executive import qmdp
from gaze_common import option_value as eq1
from gaze_common.testing import SyntheticIsotropicModel
from gaze_common.vocabulary import KIND_OBJECT, N_OPTIONS
from gaze_controller.strategies import ArmStatus, EntityBelief, GazeContext, RewardBasedStrategy, _Scene


def _random_q(rng):
    q = rng.uniform(-10.0, 0.0, N_OPTIONS)
    q[rng.random(N_OPTIONS) < 0.3] = np.nan          # inadmissible options
    return q


def test_the_closed_form_is_the_papers_sum_over_particles():
    rng = np.random.default_rng(0)
    for _ in range(300):
        q = _random_q(rng)
        q, adm = eq1.admissible(q)
        if not adm.any():
            continue
        g = rng.normal(0.0, rng.uniform(0.001, 0.03), (int(rng.integers(1, 300)), 2))
        w = rng.random(len(g)) * (rng.random(len(g)) < 0.9)
        thr = float(rng.choice([0.005, 0.01, 0.02]))
        target = eq1.weighted_mean(g, w)
        wbar = eq1.normalised_weights(w, len(g))
        q_min = eq1.min_q(q, adm)
        for o in np.flatnonzero(adm):
            within = np.hypot(*(g - target).T) <= thr
            paper = float(np.sum(wbar * np.where(within, q[o], q_min)))      # eq. 1 as written
            p_within = eq1.within_threshold_mass(g, w, target, thr)
            assert eq1.value(q[o], q_min, p_within) == pytest.approx(paper, abs=1e-9)


def test_the_arbiter_values_every_option_as_the_executive_does():
    rng = np.random.default_rng(1)
    strategy = RewardBasedStrategy()
    checked = 0
    for _ in range(200):
        beliefs = [EntityBelief(e, KIND_OBJECT, rng.normal((0.3, rng.uniform(-0.4, 0.4)), rng.uniform(0.002, 0.02),
                                                           (int(rng.integers(5, 200)), 2)))
                   for e in (1, 2, 3)]
        for b in beliefs:     # uniform, weighted, or all zero (read as uniform)
            if rng.random() < 0.7:
                b.weights = rng.random(len(b.particles)) * (rng.random() < 0.9)
        targets = [int(rng.choice([0, 1, 2, 3])) for _ in range(N_OPTIONS)]
        thr = float(rng.choice([0.005, 0.01, 0.02]))
        a = ArmStatus(name="right", state=5, q_row=_random_q(rng), option_targets=targets, threshold=thr)
        context = GazeContext(beliefs=beliefs, arms=[a], camera_xyz=np.array([-0.05, 0.0, 0.35]),
                              fixation_xyz=np.array([0.3, 0.0, 0.0]), model=SyntheticIsotropicModel(), k=1.0)
        sc = _Scene(context, -0.12)
        _, _, _, v_arbiter, _ = strategy._arm_option_values(a, sc.index,
                                                           lambda i, t, c=context, s=sc: strategy._p_now(c, s, 0, i, t))
        by_id = {b.entity_id: b for b in beliefs}
        v_exec, _, _ = qmdp.option_values(a.q_row, [by_id[e].particles if e else None for e in targets],
                                          [by_id[e].weights if e else None for e in targets], None, thr)
        np.testing.assert_allclose(v_arbiter, v_exec, rtol=0, atol=1e-12)
        checked += int(np.isfinite(v_exec).sum())
    assert checked > 300
