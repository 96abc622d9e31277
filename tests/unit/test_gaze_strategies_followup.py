"""The timing-aware variant of the paper's model and the follow-up's Unc and RU (ACM TAP
2013), on constructed scenes with hand-computable outcomes."""
import numpy as np
import pytest

from gaze_common.testing import SyntheticIsotropicModel
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_controller.strategies import (
    ArmStatus,
    Diffusion,
    EntityBelief,
    GazeContext,
    RewardBasedStrategy,
    RUStrategy,
    TimedRewardStrategy,
    UncStrategy,
)

CAMERA = np.array([0.0, -0.03, 0.35])
NAN = float("nan")
Q = np.array([-4.0, -5.0, -6.0, NAN, NAN])      # moveToObject best, if it succeeds


def cloud(centre, sigma, n=300, seed=0):
    return np.asarray(centre, float) + sigma * np.random.default_rng(seed).standard_normal((n, 2))


def near(radius):
    def in_view(fixation_xyz, points_xy):
        d = np.asarray(points_xy, float) - np.asarray(fixation_xyz, float)[:2]
        return np.hypot(d[:, 0], d[:, 1]) <= radius
    return in_view


def ctx(beliefs, arms, now=None, n_imagined=50, seed=0, in_view=None, model=None):
    return GazeContext(beliefs=beliefs, arms=arms, camera_xyz=CAMERA, fixation_xyz=np.array([0.3, 0.0, 0.0]),
                       model=model or SyntheticIsotropicModel(sigma0=0.001, slope=0.0), k=1.0,
                       n_imagined=n_imagined, rng=np.random.default_rng(seed), in_view=in_view,
                       table_z=0.0, now=now)


# --- the diffusion schedule ----------------------------------------------------------------
def test_diffusion_events_follow_the_memory():
    d = Diffusion(1.5, 1.5, 0.01)
    # last seen at 0: events at 1.5+, 3.0+, ... (visual_memory.memory.diffuse)
    assert list(d.events(0.0, [0.0, 1.5, 1.51, 3.0, 3.01, 10.0])) == [0, 0, 1, 1, 2, 6]


# --- reward_timed ----------------------------------------------------------------------------
def timed_gain(decide_in_s, strategy, now=100.0):
    """An object seen 1 s ago (5 mm spread; it will diffuse 1 cm at now + 0.5 s) that the
    right arm reaches when its running option ends, ``decide_in_s`` from now."""
    b = EntityBelief(1, KIND_OBJECT, cloud((0.3, -0.1), 0.005), last_seen=now - 1.0)
    a = ArmStatus("right", 5, Q, [1, 0, 0, 0, 0], threshold=0.005, decision_time=now + decide_in_s)
    return strategy.decide(ctx([b], [a], now=now)).gains["right"]


def test_timed_values_a_look_just_before_the_decision_and_not_one_long_before():
    timed = TimedRewardStrategy(seed=1, gaze_time_s=0.7)
    just_before = timed_gain(1.0, timed)     # the look (at now + 0.7) comes 0.3 s before the reach
    long_before = timed_gain(8.0, timed)     # ... 7.3 s before: three more cm-diffusions by then
    # by hand: just before, the belief diffused once (to ~11 mm) is observed at 1 mm and
    # stays so until the reach: P_within(5 mm) goes from 1 - exp(-25/250) = 0.10 to ~1, so
    # moveToObject goes from -6 + 2 * 0.10 to -4 and beats moveToTable's -5: a gain of 1.0;
    # long before, the look is undone by the diffusion that follows
    assert just_before == pytest.approx(1.0, abs=0.05)
    assert abs(long_before) < 0.1 * just_before
    # the paper's model does not know when the arm decides: the same gain either way
    paper = [timed_gain(dt, RewardBasedStrategy(seed=1)) for dt in (1.0, 8.0)]
    assert paper[0] == pytest.approx(paper[1])


def test_timed_gives_no_value_to_a_look_that_comes_after_the_decision():
    timed = TimedRewardStrategy(seed=2, gaze_time_s=0.7)
    assert timed_gain(0.3, timed) == pytest.approx(0.0, abs=1e-12)   # the reach starts first


def test_timed_without_a_clock_is_the_papers_model():
    b = EntityBelief(1, KIND_OBJECT, cloud((0.3, -0.1), 0.006), last_seen=0.0)
    a = ArmStatus("right", 5, Q, [1, 0, 0, 0, 0], threshold=0.005, decision_time=3.0)
    paper = RewardBasedStrategy(seed=3).decide(ctx([b], [a]))
    timed = TimedRewardStrategy(seed=3).decide(ctx([b], [a]))
    assert timed.gains == pytest.approx(paper.gains)


def test_the_arms_share_the_imagined_observations():
    # reward_timed imagines once per arm on the same pre-look particles: the second arm
    # reuses the first's draws and posterior weights (a memo) and only tests its own
    # post-look particles, bit for bit as a fresh update with the first arm's draws
    beliefs = [EntityBelief(i + 1, KIND_OBJECT, cloud((0.3, -0.1 + 0.05 * i), 0.004 * (i + 1), seed=i))
               for i in range(3)]
    s = TimedRewardStrategy(seed=4)
    g = [b.particles for b in beliefs]
    w = [np.full(len(b.particles), 1.0 / len(b.particles)) for b in beliefs]
    means = np.array([p.mean(0) for p in g])
    fixations = np.column_stack([means, np.zeros(3)])
    pairs = np.array([[p, t] for p in range(3) for t in range(3)])
    noise = [0.002 * np.random.default_rng(10 + i).standard_normal(x.shape) for i, x in enumerate(g)]
    post2 = [None, noise[1], None]

    def imagine(seed, memo, post):
        c = ctx(beliefs, [], seed=seed)
        return s._imagine(c, pairs, [0, 1, 2], g, w, means, fixations, [0.005], np.zeros(3, int),
                          pre_noise=noise, post_noise=post, memo=memo)

    memo = {}
    first, second = imagine(5, memo, noise), imagine(6, memo, post2)
    assert "posterior" in memo
    assert np.array_equal(first, imagine(5, None, noise))
    assert np.array_equal(second, imagine(5, None, post2))        # seed 5's draws, not 6's
    assert not np.array_equal(second, imagine(6, None, post2))
    assert not np.array_equal(first, second)                      # the post-noise is the arm's


# --- unc ---------------------------------------------------------------------------------------
def test_unc_picks_the_widest_belief_in_view():
    beliefs = [EntityBelief(1, KIND_OBJECT, cloud((0.30, -0.15), 0.004, seed=1)),
               EntityBelief(2, KIND_OBJECT, cloud((0.30, 0.00), 0.015, seed=2)),     # the widest
               EntityBelief(3, KIND_CONTAINER, cloud((0.30, 0.15), 0.008, seed=3))]
    arms = [ArmStatus("right", 5, Q, [1, 0, 0, 0, 0])]    # Unc ignores the arms
    d = UncStrategy(seed=4).decide(ctx(beliefs, arms, in_view=near(0.05)))
    assert (d.entity_id, d.arm) == (2, "")
    v = d.values[""]
    # by hand: a 1 mm look shrinks a sigma-wide belief to ~1 mm or less (the particle cloud
    # keeps only the few particles near the observation): 0.5 log det falls by at least
    # about 2 ln(sigma / 1 mm) nats
    assert v[1] > 0.9 * 2 * np.log(15.0)
    assert v[1] > v[2] > v[0] > 0


def test_unc_sums_over_every_entity_in_view():
    beliefs = [EntityBelief(1, KIND_OBJECT, cloud((0.30, -0.02), 0.010, seed=1)),
               EntityBelief(2, KIND_OBJECT, cloud((0.30, 0.02), 0.010, seed=2)),
               EntityBelief(3, KIND_OBJECT, cloud((0.30, 0.30), 0.012, seed=3))]   # alone
    d = UncStrategy(seed=5).decide(ctx(beliefs, [], in_view=near(0.06)))
    v = d.values[""]
    assert v[0] == pytest.approx(v[0 + 1], rel=0.2) and v[0] > v[2]   # two 1 cm beliefs beat one 1.2 cm
    assert d.entity_id in (1, 2)


# --- ru ---------------------------------------------------------------------------------------
def test_ru_differs_from_the_papers_model_when_gain_and_value_disagree():
    # right: a sure, valuable release over its container (Q -1), a small gain from a look;
    # left: a poorly known object (Q -4): a large gain, but acting stays worth less
    container = EntityBelief(1, KIND_CONTAINER, cloud((0.26, -0.30), 0.006, seed=1))
    obj = EntityBelief(2, KIND_OBJECT, cloud((0.26, 0.13), 0.012, seed=2))
    right = ArmStatus("right", 5, np.array([NAN, -3.0, -1.0, NAN, NAN]), [0, 0, 1, 0, 0], threshold=0.01)
    left = ArmStatus("left", 5, np.array([-4.0, -5.0, NAN, NAN, NAN]), [2, 0, 0, 0, 0], threshold=0.01)
    c = ctx([container, obj], [right, left], in_view=near(0.05))
    rug = RewardBasedStrategy(seed=6).decide(c)
    ru = RUStrategy(seed=6).decide(ctx([container, obj], [right, left], in_view=near(0.05)))
    assert rug.gains["left"] > rug.gains["right"] > 0
    assert (rug.arm, rug.entity_id) == ("left", 2)               # the largest gain
    assert max(ru.values["right"]) > max(ru.values["left"])
    assert (ru.arm, ru.entity_id) == ("right", 1)                # the best value of acting


def test_one_normal_draw_is_the_pieces_drawn_one_by_one():
    # reward_timed draws its diffusion noise in one call where it drew one per entity
    # and arm: the same numbers only because the generator's normals are a stream
    shapes = [(200, 2), (57, 2), (1, 2), (0, 2), (300, 2)]
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    pieces = [a.standard_normal(s) for s in shapes]
    whole = b.standard_normal(sum(int(np.prod(s)) for s in shapes))
    assert np.concatenate([p.ravel() for p in pieces]).tobytes() == whole.tobytes()
    assert a.random() == b.random()
