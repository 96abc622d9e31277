"""Option-duration variability (trial condition duration_cv; gaze_sim.durations): the draws keep
the paper's means and the asked CV, cv 0 draws nothing, the arms draw from streams of their own."""
import math

import numpy as np
import pytest

from gaze_common.vocabulary import SIDES
from gaze_sim.durations import DurationDraws, draw_duration, duration_stream
from gaze_sim.options import OPTIONS, OptionTiming

#: the paper's mean option durations (Sec. 2, "Modelling the task")
PAPER_S = {"moveToObject": 2.65, "moveToTable": 2.95, "moveToContainer": 3.25,
           "graspObject": 2.87, "releaseObject": 1.0}
N = 10_000


def test_the_phases_sum_to_the_papers_means():
    assert {o: OptionTiming().total(o) for o in OPTIONS} == pytest.approx(PAPER_S, abs=1e-12)


@pytest.mark.parametrize("cv", [0.1, 0.3, 1.0])
@pytest.mark.parametrize("option", OPTIONS)
def test_draws_keep_the_papers_mean_and_the_cv(option, cv):
    mean = OptionTiming().total(option)
    d = DurationDraws(cv, duration_stream(7, 0))
    x = np.array([d.duration(mean) for _ in range(N)])
    assert d.draws == N and (x > 0).all()
    # the sample mean within 4 standard errors of the paper's mean, the sample CV within 4 of
    # its standard errors (gamma: var(s^2) = sigma^4 (2 / (n - 1) + kurtosis excess 6 cv^2 / n))
    se_mean = cv * mean / math.sqrt(N)
    assert abs(x.mean() - mean) < 4 * se_mean, (x.mean(), mean)
    se_cv = cv * math.sqrt((2 + 6 * cv * cv) / N) / 2
    assert abs(x.std(ddof=1) / x.mean() - cv) < 4 * se_cv + 4 * se_mean / mean, x.std() / x.mean()


def test_a_factor_scales_the_phases_to_the_drawn_duration():
    d, e = DurationDraws(0.4, duration_stream(3, 1)), DurationDraws(0.4, duration_stream(3, 1))
    for option in OPTIONS:
        mean = OptionTiming().total(option)
        assert d.factor(mean) * mean == pytest.approx(e.duration(mean), rel=1e-12)


def test_cv_0_returns_the_means_exactly_and_draws_nothing():
    rng = np.random.default_rng(11)
    state = rng.bit_generator.state
    d = DurationDraws(0.0, rng)
    for option in OPTIONS:
        mean = OptionTiming().total(option)
        assert d.duration(mean) == mean and d.factor(mean) == 1.0      # exactly: bit for bit
        assert draw_duration(mean, 0.0, None) == mean                 # no generator needed
    assert d.draws == 0 and rng.bit_generator.state == state
    assert DurationDraws().cv == 0.0


def test_cv_is_checked():
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="duration_cv must be in"):
            DurationDraws(bad, np.random.default_rng(0))
    with pytest.raises(ValueError, match="needs a generator"):
        DurationDraws(0.2, None)


def test_each_arm_has_a_stream_of_its_own_keyed_by_the_seed():
    def first(seed, arm, n=5):
        rng = duration_stream(seed, arm)
        return [draw_duration(2.65, 0.2, rng) for _ in range(n)]
    assert first(4, 0) == first(4, 0)                   # the same seed: the same durations
    assert first(4, 0) != first(4, 1) and first(4, 0) != first(5, 0)
    # not the world's spawning or camera streams (children 0 and 1 of the seed's sequence)
    world = [np.random.default_rng(s).random() for s in np.random.SeedSequence(4).spawn(2)]
    assert duration_stream(4, 0).random() not in world


# -- in the world: an option takes its drawn time; cv 0 is the world as it was ---------------

@pytest.fixture(scope="module")
def world():
    from gaze_sim.world import TableWorld
    w = TableWorld()
    yield w
    w.close()


def _durations(world, cv, seed, n=3):
    """Both arms' moveToTable n times in a trial of ``seed`` at ``cv``: their durations."""
    world.reset(seed=seed, initial_objects=0, duration_cv=cv)
    out = {side: [] for side in SIDES}
    for _ in range(n):
        for side in out:
            assert world.start_option(side, "moveToTable").accepted
        while any(world.arm_busy(s) for s in out):
            for e in world.step():
                if e.kind == "option_done":
                    out[e.side].append(e.outcome.duration)
    return out


def test_in_the_world_an_option_takes_its_drawn_time(world):
    dt = world.dt
    fixed = _durations(world, 0.0, 1)
    for side in fixed:
        assert fixed[side] == pytest.approx([2.95] * 3, abs=dt)       # the paper's mean, to a physics step
        assert world.arms[side].durations.draws == 0
    varied = _durations(world, 0.3, 1)
    for i, side in enumerate(SIDES):
        d = DurationDraws(0.3, duration_stream(1, i))
        expected = [d.duration(2.95) for _ in range(3)]
        assert varied[side] == pytest.approx(expected, abs=2 * dt)     # each phase ends on a physics step
        assert world.arms[side].durations.draws == 3
    assert varied != fixed
    assert _durations(world, 0.3, 1) == varied                          # the same seed, the same trial
