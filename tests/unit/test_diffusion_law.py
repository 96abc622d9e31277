"""The diffusion law as trial conditions (gaze_common.diffusion): each law spreads a belief as it
promises, the delay and the interval are honoured, and the timing-aware strategy predicts the
spread the memory applies, from the same law."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gaze_common import condition_table
from gaze_common.convert import conditions_of_msg, conditions_reason
from gaze_common.diffusion import LAWS, DiffusionLaw
from gaze_common.observation_model import ObservationModel
from gaze_common.testing import SyntheticIsotropicModel, synthetic_calibration
from gaze_common.vocabulary import DEFAULT_CONDITIONS, KIND_OBJECT
from gaze_controller.strategies import ArmStatus, EntityBelief, GazeContext, TimedRewardStrategy, _Scene
from gaze_experiments.conditions import make_conditions
from visual_memory.memory import VisualMemory

CAMERA = np.array([-0.03, -0.034, 0.40])
FIX = np.array([0.35, 0.0, 0.0])
P = 20_000           # particles: a variance to about 1.4 % (sd of a sample variance: sqrt(2 / P))


@pytest.fixture(scope="module")
def model():
    return ObservationModel.fit(synthetic_calibration(np.random.default_rng(0), 30000, CAMERA),
                                edges={"azimuth": [-0.3, 0.3], "elevation": [-0.95, -0.7]})


def memory(model, law, seed=5):
    vm = VisualMemory(model, n_particles=P, seed=seed, diffusion_after_s=law.after_s,
                      diffusion_interval_s=law.interval_s, diffusion_sigma_m=law.sigma_m, diffusion_law=law.law)
    vm.observe(0.0, CAMERA, FIX, [(1, KIND_OBJECT, (0.35, 0.0), False)])
    return vm


def spread_var(vm, x0):
    """Per-coordinate variance the diffusion added to entity 1 (the particles' moves)."""
    return np.var(vm.particles(1) - x0, axis=0)


# -- the laws -------------------------------------------------------------------------------

def test_the_conditions_are_the_laws_and_default_to_todays_behaviour():
    assert condition_table.entry("diffusion_law").choice_values() == LAWS
    assert DiffusionLaw.of(condition_table.defaults()) == DiffusionLaw() == DiffusionLaw(1.5, 1.5, 0.01, "periodic")
    c = make_conditions(diffusion_law="single", diffusion_after_s=2.0, diffusion_sigma_m=0.02)
    assert DiffusionLaw.of(c) == DiffusionLaw(2.0, 1.5, 0.02, "single")
    # a message: '' is periodic (a sender from before the condition); the nodes read it so
    msg = SimpleNamespace(**{**DEFAULT_CONDITIONS, "trial_id": 1, "diffusion_law": ""})
    assert conditions_reason(msg) is None and DiffusionLaw.of(conditions_of_msg(msg)).law == "periodic"
    assert "diffusion_law must be one of periodic, single" in conditions_reason(
        SimpleNamespace(**{**vars(msg), "diffusion_law": "twice"}))
    with pytest.raises(ValueError, match="diffusion_law"):
        DiffusionLaw(law="twice")
    with pytest.raises(ValueError, match="interval_s must be > 0"):
        DiffusionLaw(interval_s=0.0)


def test_periodic_an_event_after_the_delay_and_every_interval_after():
    d = DiffusionLaw(2.0, 0.5, 0.01, "periodic")
    # last seen at 1: due at t > 3, > 3.5, > 4, ...
    assert d.events(1.0, [1.0, 2.9, 3.0, 3.01, 3.5, 3.51, 4.01, 11.0]).tolist() == [0, 0, 0, 1, 1, 2, 3, 16]
    assert [d.event_time(1.0, j) for j in (1, 2, 3)] == [3.0, 3.5, 4.0]
    assert d.variance(1.0, 4.01) == pytest.approx(3 * 0.01 ** 2)


def test_single_one_event_at_the_delay_and_none_after():
    d = DiffusionLaw(2.0, 0.5, 0.01, "single")
    assert d.events(1.0, [1.0, 3.0, 3.01, 4.01, 11.0, 1e6]).tolist() == [0, 0, 1, 1, 1, 1]
    assert d.event_time(1.0, 1) == 3.0
    with pytest.raises(ValueError, match="one event"):
        d.event_time(1.0, 2)
    assert d.variance(1.0, 1e6) == pytest.approx(0.01 ** 2)


@pytest.mark.parametrize("t,n", [(1.4, 0), (1.51, 1), (3.01, 2), (6.0, 3), (9.2, 6)])
def test_the_memory_periodic_law_adds_n_sigma_squared_after_n_events(model, t, n):
    law = DiffusionLaw(1.5, 1.5, 0.01, "periodic")
    vm = memory(model, law)
    x0 = vm.particles(1)
    vm.diffuse(t)
    assert law.events(0.0, t) == n
    if n == 0:
        np.testing.assert_array_equal(vm.particles(1), x0)
    else:
        assert spread_var(vm, x0) == pytest.approx([n * 0.01 ** 2] * 2, rel=0.06)


@pytest.mark.parametrize("t", [1.51, 3.01, 9.2, 60.0])
def test_the_memory_single_law_adds_sigma_squared_once(model, t):
    law = DiffusionLaw(1.5, 1.5, 0.01, "single")
    vm = memory(model, law)
    x0 = vm.particles(1)
    for s in np.arange(0.1, t + 0.05, 0.7):     # however often it is asked, one event
        vm.diffuse(float(s))
    vm.diffuse(t)
    assert spread_var(vm, x0) == pytest.approx([0.01 ** 2] * 2, rel=0.06)


def test_the_memory_honours_the_delay_and_the_interval(model):
    law = DiffusionLaw(3.0, 0.25, 0.004, "periodic")
    vm = memory(model, law)
    x0 = vm.particles(1)
    assert vm.diffuse(2.99) == [] and vm.diffuse(3.0) == []          # "more than" the delay
    np.testing.assert_array_equal(vm.particles(1), x0)
    assert vm.diffuse(3.01) == [1]
    vm.diffuse(4.0)                                                  # events at 3+, 3.25+, 3.5+, 3.75+
    assert spread_var(vm, x0) == pytest.approx([4 * 0.004 ** 2] * 2, rel=0.06)


def test_a_full_view_starts_the_single_law_again(model):
    law = DiffusionLaw(1.5, 1.5, 0.01, "single")
    vm = VisualMemory(model, n_particles=500, seed=3, diffusion_law="single")
    vm.observe(0.0, CAMERA, FIX, [(1, KIND_OBJECT, (0.35, 0.0), False)])
    assert vm.diffuse(2.0) == [1] and vm.diffuse(30.0) == []
    vm.observe(31.0, CAMERA, FIX, [(1, KIND_OBJECT, (0.35, 0.0), False)])
    assert vm.diffuse(32.4) == [] and vm.diffuse(32.6) == [1] and vm.diffuse(90.0) == []
    assert law.events(31.0, 90.0) == 1


def test_the_default_law_is_the_memorys_behaviour_before_the_conditions(model):
    """The periodic law's noise is drawn exactly as before (keyed by the same event times)."""
    new = memory(model, DiffusionLaw())
    old = VisualMemory(model, n_particles=P, seed=5)        # the constructor's defaults, no law named
    old.observe(0.0, CAMERA, FIX, [(1, KIND_OBJECT, (0.35, 0.0), False)])
    for vm in (new, old):
        vm.diffuse(7.7)
    np.testing.assert_array_equal(new.particles(1), old.particles(1))


# -- reward_timed predicts with the memory's law ---------------------------------------------

def _predicted(law, now, decide_at, n=P, seed=0):
    """reward_timed's prediction, at a decision at ``now``, of entity 1 (last seen at 0) at the
    arm's decision time ``decide_at``: (events it predicts by then, the variance its noise adds)."""
    strategy = TimedRewardStrategy(seed=seed, diffusion=law)
    b = EntityBelief(1, KIND_OBJECT, 0.35 + np.zeros((n, 2)), last_seen=0.0)
    arm = ArmStatus("right", 5, np.array([-4.0, -5.0, -6.0, np.nan, np.nan]), [1, 0, 0, 0, 0],
                    threshold=0.01, decision_time=decide_at)
    ctx = GazeContext(beliefs=[b], arms=[arm], camera_xyz=CAMERA, model=SyntheticIsotropicModel(),
                      table_z=0.0, now=now, rng=np.random.default_rng(seed))
    sc = _Scene(ctx, 0.0)
    t = strategy._timing(ctx, sc)
    events = int(t["applied"][0] + t["k_cur"][0][0])          # applied by now, and due by the decision
    added = int(t["k_cur"][0][0])
    noise = strategy._noise(t, t["z_post"][0][0], added)
    return events, added, (np.zeros(2) if noise is None else np.var(noise, axis=0))


@pytest.mark.parametrize("law", [DiffusionLaw(1.5, 1.5, 0.01, "periodic"), DiffusionLaw(1.5, 1.5, 0.01, "single"),
                                 DiffusionLaw(0.5, 2.0, 0.02, "periodic"), DiffusionLaw(0.5, 2.0, 0.02, "single")],
                         ids=lambda d: f"{d.law}-{d.after_s:g}-{d.interval_s:g}-{d.sigma_m:g}")
@pytest.mark.parametrize("now,decide_at", [(0.2, 7.0), (1.0, 2.0), (3.2, 8.9)])
def test_reward_timed_predicts_the_spread_the_memory_applies_under_the_same_law(model, law, now, decide_at):
    vm = memory(model, law)
    x0 = vm.particles(1)
    vm.diffuse(now)
    at_now = vm.particles(1)
    vm.diffuse(decide_at)
    events, added, predicted = _predicted(law, now, decide_at)
    assert events == int(vm._diffused[0]) == law.events(0.0, decide_at)    # the memory's count of events
    expected = added * law.sigma_m ** 2
    if added == 0:
        np.testing.assert_array_equal(vm.particles(1), at_now)
        assert (predicted == 0).all()
    else:
        # what the memory added from now to the decision, and what the strategy predicts
        assert np.var(vm.particles(1) - at_now, axis=0) == pytest.approx([expected] * 2, rel=0.06)
        assert predicted == pytest.approx([expected] * 2, rel=0.06)
    assert spread_var(vm, x0) == pytest.approx([law.variance(0.0, decide_at)] * 2, rel=0.06, abs=1e-12)


def test_the_laws_predict_differently_where_they_differ():
    periodic, single = DiffusionLaw(law="periodic"), DiffusionLaw(law="single")
    assert _predicted(periodic, 0.2, 7.0, n=50)[:2] == (4, 4)
    assert _predicted(single, 0.2, 7.0, n=50)[:2] == (1, 1)
    assert _predicted(single, 3.2, 8.9, n=50)[:2] == (1, 0)       # its one event is already applied
    assert math.isclose(periodic.variance(0.0, 7.0), 4 * single.variance(0.0, 7.0))
