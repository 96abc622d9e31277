"""Unit tests of visual_memory.memory and visual_memory.resampling (pure numpy)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaze_common.observation_model import ObservationModel
from gaze_common.testing import synthetic_calibration
from visual_memory.memory import Detections, VisualMemory
from visual_memory.resampling import effective_sample_size, stratified_resample, systematic_resample

CAMERA = np.array([-0.03, -0.034, 0.40])
FIX = np.array([0.35, 0.0, 0.0])


@pytest.fixture(scope="module")
def model():
    # Calibration-like samples: error std grows with the lateral offset.
    return ObservationModel.fit(synthetic_calibration(np.random.default_rng(0), 30000, CAMERA),
                                edges={"azimuth": [-0.3, 0.3], "elevation": [-0.95, -0.7]})


def observe_truth(model, rng, true_xy, k=1.0):
    """Estimates drawn from the model itself at the true locations."""
    return true_xy + model.sample_error(true_xy, CAMERA, FIX, rng, k)


def spread(summary):
    return math.sqrt(np.trace(summary.cov))


# ---------------------------------------------------------------- resampling
def test_systematic_counts_are_floor_or_ceil_of_p_w():
    rng = np.random.default_rng(1)
    w = rng.random(200) ** 3
    w[::7] = 0.0
    p = w.size
    for _ in range(20):
        counts = np.bincount(systematic_resample(w, rng), minlength=p)
        target = p * w / w.sum()
        assert counts.sum() == p
        assert np.all(counts >= np.floor(target) - 1e-9)
        assert np.all(counts <= np.ceil(target) + 1e-9)
        assert np.all(counts[w == 0] == 0)


def test_stratified_counts_are_close_and_unbiased():
    rng = np.random.default_rng(2)
    w = rng.random(100)
    target = w.size * w / w.sum()
    total = np.zeros(w.size)
    for _ in range(2000):
        counts = np.bincount(stratified_resample(w, rng), minlength=w.size)
        assert np.all(np.abs(counts - target) < 2.0)
        total += counts
    np.testing.assert_allclose(total / 2000, target, atol=0.06)


def test_batched_rows_resample_independently():
    rng = np.random.default_rng(3)
    w = np.zeros((3, 50))
    w[0, 5] = 1.0
    w[1, :] = 1.0
    w[2, [10, 40]] = [1.0, 3.0]
    for fn in (systematic_resample, stratified_resample):
        idx = fn(w, rng)
        assert idx.shape == (3, 50) and idx.min() >= 0 and idx.max() < 50
        assert np.all(idx[0] == 5)
        assert sorted(np.bincount(idx[1], minlength=50)) == [1] * 50 or fn is stratified_resample
        c2 = np.bincount(idx[2], minlength=50)
        assert c2[10] + c2[40] == 50 and abs(c2[40] - 37.5) <= 2


def test_effective_sample_size_formula():
    assert effective_sample_size(np.ones(10)) == pytest.approx(10.0)
    assert effective_sample_size(np.eye(1, 10)[0]) == pytest.approx(1.0)
    w = np.array([1.0, 2.0, 3.0, 4.0])
    assert effective_sample_size(w) == pytest.approx(100.0 / 30.0)
    assert effective_sample_size(5 * w) == pytest.approx(effective_sample_size(w))
    np.testing.assert_allclose(effective_sample_size(np.stack([w, np.ones(4)])), [10 / 3, 4])


def test_resampling_rejects_bad_weights():
    rng = np.random.default_rng(4)
    for bad in (np.zeros(5), np.array([1.0, -1.0]), np.array([1.0, np.nan])):
        with pytest.raises(ValueError):
            systematic_resample(bad, rng)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1e6), min_size=1, max_size=300).filter(lambda w: sum(w) > 0),
       st.integers(0, 2 ** 32 - 1))
def test_systematic_property(w, seed):
    w = np.array(w)
    counts = np.bincount(systematic_resample(w, np.random.default_rng(seed)), minlength=w.size)
    target = w.size * w / w.sum()
    assert counts.sum() == w.size
    assert np.all(np.abs(counts - target) < 1.0 + 1e-6)
    assert np.all(counts[w == 0] == 0)


# ---------------------------------------------------------------- memory
def test_entity_is_added_once(model):
    vm = VisualMemory(model, seed=1)
    r1 = vm.observe(0.0, CAMERA, FIX, [(7, 0, (0.35, 0.05), False)])
    r2 = vm.observe(0.1, CAMERA, FIX, [(7, 0, (0.351, 0.05), False)])
    assert r1.added == [7] and r2.added == [] and r2.updated == [7]
    assert vm.ids() == [7] and len(vm) == 1 and 7 in vm
    e = vm.entity(7)
    assert e.particles.shape == (500, 2) and e.kind == 0 and e.last_seen == 0.1
    assert e.weights.sum() == pytest.approx(1.0)


def test_initial_belief_matches_the_model_spread(model):
    vm = VisualMemory(model, n_particles=20000, seed=2)
    est = np.array([0.35, 0.08])
    vm.observe(0.0, CAMERA, FIX, [(1, 0, est, False)])
    s = vm.summary(1)
    mean, cov = model.error_mean_cov(CAMERA, FIX, est[None])
    np.testing.assert_allclose(s.mean, est - mean[0], atol=3e-4)
    np.testing.assert_allclose(s.cov, cov[0], rtol=0.1, atol=1e-7)


def test_entities_not_detected_are_not_updated(model):
    vm = VisualMemory(model, seed=3)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False), (2, 1, (0.30, 0.15), False)])
    before = vm.particles(2), vm.weights(2)
    for t in (0.2, 0.4, 0.6, 1.0, 1.4):
        vm.observe(t, CAMERA, FIX, [(1, 0, (0.35, 0.001), False)])
    np.testing.assert_array_equal(vm.particles(2), before[0])
    np.testing.assert_array_equal(vm.weights(2), before[1])
    assert vm.entity(2).last_seen == 0.0 and vm.entity(1).last_seen == 1.4


def test_repeated_observations_of_a_still_object_converge(model):
    rng = np.random.default_rng(4)
    true = np.column_stack([np.linspace(0.28, 0.42, 12), np.linspace(-0.12, 0.12, 12)])
    ids = list(range(1, 13))
    vm = VisualMemory(model, seed=5)

    def frame(t):
        est = observe_truth(model, rng, true)
        return vm.observe(t, CAMERA, FIX, Detections(np.array(ids), np.zeros(12), est,
                                                      np.zeros(12, bool)))
    frame(0.0)
    s0 = vm.summaries()
    spread0 = np.array([spread(s) for s in s0])
    err0 = np.linalg.norm(np.array([s.mean for s in s0]) - true, axis=1)
    n = 25
    for i in range(1, n):
        frame(0.05 * i)          # no diffusion: every entity is seen within 1.5 s
    s1 = vm.summaries()
    spread1 = np.array([spread(s) for s in s1])
    err1 = np.linalg.norm(np.array([s.mean for s in s1]) - true, axis=1)
    _, cov = model.error_mean_cov(CAMERA, FIX, true)
    model_sd = np.sqrt(np.trace(cov, axis1=1, axis2=2))
    np.testing.assert_allclose(spread0, model_sd, rtol=0.25)     # first belief ~ model noise
    assert np.all(spread1 < 0.5 * spread0)                        # and it shrinks ...
    # ... like a Gaussian posterior after n observations, sd / sqrt(n), without
    # collapsing onto a few resampled duplicates.
    posterior_sd = model_sd / math.sqrt(n)
    assert np.all((spread1 > 0.6 * posterior_sd) & (spread1 < 1.5 * posterior_sd))
    assert err1.mean() < 0.6 * err0.mean()
    assert np.all(err1 < 3 * model_sd / math.sqrt(n) + 1e-3)


def test_unseen_spread_grows_after_1_5_s_and_not_before(model):
    vm = VisualMemory(model, n_particles=4000, seed=6)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    x0 = vm.particles(1)
    for t in (0.5, 1.0, 1.4, 1.5):
        assert vm.diffuse(t) == []
        np.testing.assert_array_equal(vm.particles(1), x0)
    assert vm.diffuse(1.51) == [1]
    d = vm.particles(1) - x0
    assert np.std(d, axis=0) == pytest.approx([0.01, 0.01], rel=0.05)
    assert vm.diffuse(2.9) == []                                  # next interval at 3.0 s
    assert vm.diffuse(3.01) == [1]
    assert np.std(vm.particles(1) - x0, axis=0) == pytest.approx([0.01 * math.sqrt(2)] * 2,
                                                                 rel=0.05)


def test_diffusion_does_not_depend_on_the_call_rate(model):
    fast = VisualMemory(model, n_particles=4000, seed=7)
    slow = VisualMemory(model, n_particles=4000, seed=8)
    for vm in (fast, slow):
        vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    x_fast, x_slow = fast.particles(1), slow.particles(1)
    for t in np.arange(0.1, 6.05, 0.1):
        fast.diffuse(t)
    slow.diffuse(6.0)
    # 1.5 < 6.0 - 0 : events at 1.5+, 3.0+, 4.5+ -> three 1 cm draws = sqrt(3) cm
    for vm, x0 in ((fast, x_fast), (slow, x_slow)):
        assert np.std(vm.particles(1) - x0, axis=0) == pytest.approx(
            [0.01 * math.sqrt(3)] * 2, rel=0.06)


def test_diffusion_is_bit_identical_whatever_the_call_pattern(model):
    # The decision points and the periodic publication call diffuse() in an order that
    # depends on message timing: the beliefs at time t must not.
    runs = []
    for calls in (np.arange(0.1, 6.05, 0.1), [6.0], [1.6, 2.0, 4.49, 4.51, 6.0]):
        vm = VisualMemory(model, n_particles=300, seed=(3, 11))
        vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False), (2, 1, (0.3, 0.2), False)])
        for t in calls:
            vm.diffuse(t)
        runs.append(vm.snapshot()["particles"])
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
    other = VisualMemory(model, n_particles=300, seed=(3, 12))
    other.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False), (2, 1, (0.3, 0.2), False)])
    other.diffuse(6.0)
    assert not np.array_equal(other.snapshot()["particles"], runs[0])   # another seed, other noise


def test_observation_resets_the_diffusion_clock(model):
    vm = VisualMemory(model, seed=9)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    vm.observe(1.4, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    x = vm.particles(1)
    assert vm.diffuse(2.8) == []
    np.testing.assert_array_equal(vm.particles(1), x)


def test_invalid_detections_are_rejected_and_touch_no_belief(model):
    vm = VisualMemory(model, seed=10)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False), (2, 1, (0.3, 0.2), False)])
    before = vm.snapshot()
    bad = [(1, 0, (np.nan, 0.0), False),      # non-finite estimate
           (3, 0, (0.3, np.inf), False),
           (4, 2, (0.3, 0.0), False),         # unknown kind
           (0, 0, (0.3, 0.0), False),         # id 0 = none
           (-5, 0, (0.3, 0.0), False),
           (2.5, 0, (0.3, 0.0), False),
           (2, 0, (0.3, 0.2), False),         # kind contradicts the known container
           ("x", 0),                          # malformed
           (9, float("nan"), (0.3, 0.0), False)]
    report = vm.observe(0.5, CAMERA, FIX, bad)
    assert [r[0] for r in report.rejected][:7] == [1, 3, 4, 0, -5, 2.5, 2]
    reasons = dict((i, r) for i, (_, r) in enumerate(report.rejected))
    assert "non-finite" in reasons[0] and "unknown kind" in reasons[2]
    assert "id 0" in reasons[3] and "integer" in reasons[4] and "integer" in reasons[5]
    assert "contradicts" in reasons[6] and "malformed" in reasons[7]
    assert "unknown kind" in reasons[8]
    assert len(report.rejected) == len(bad)
    assert report.added == [] and report.updated == []
    after = vm.snapshot()
    for key in before:
        np.testing.assert_array_equal(after[key], before[key])
    assert vm.last_report is report


def test_duplicate_ids_in_one_frame_keep_the_first(model):
    vm = VisualMemory(model, seed=11)
    report = vm.observe(0.0, CAMERA, FIX, [(5, 0, (0.35, 0.0), False),
                                          (5, 0, (0.2, 0.2), False)])
    assert report.added == [5] and report.rejected == [(5, "duplicate id in one observation")]
    assert np.linalg.norm(vm.summary(5).mean - [0.35, 0.0]) < 0.02


def test_invalid_oculomotor_state_raises(model):
    vm = VisualMemory(model, seed=12)
    with pytest.raises(ValueError):
        vm.observe(0.0, [np.nan, 0, 0.4], FIX, [])
    with pytest.raises(ValueError):
        vm.observe(float("inf"), CAMERA, FIX, [])


def test_moved_object_reinitialises_the_belief(model):
    vm = VisualMemory(model, seed=13)
    for i in range(5):
        vm.observe(0.1 * i, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    report = vm.observe(0.6, CAMERA, FIX, [(1, 0, (0.30, 0.15), False)])
    assert report.reinitialised == [1] and report.updated == []
    s = vm.summary(1)
    assert np.linalg.norm(s.mean - [0.30, 0.15]) < 0.02 and s.ess == pytest.approx(500)
    assert s.last_seen == 0.6


def test_border_cut_detections(model):
    vm = VisualMemory(model, seed=14)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False), (2, 0, (0.35, 0.1), True)])
    assert spread(vm.summary(2)) > 0.02              # added, with the inflated spread
    before = vm.summary(1)
    report = vm.observe(1.0, CAMERA, FIX, [(1, 0, (0.352, 0.0), True)])
    assert report.updated == [1]
    assert vm.summary(1).last_seen == 0.0            # a cut view does not stop diffusion
    assert spread(vm.summary(1)) <= spread(before) * 1.001
    skip = VisualMemory(model, seed=15, border_cut_sigma_m=None)
    skip.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    x = skip.particles(1)
    report = skip.observe(0.5, CAMERA, FIX, [(1, 0, (0.36, 0.0), True)])
    assert report.skipped == [(1, "cut by the image border")] and report.updated == []
    np.testing.assert_array_equal(skip.particles(1), x)


def test_views_occluded_by_a_held_object_count_as_the_option_says(model):
    """Default: an occluded view (completed by the camera) is a full view. With "skip" a
    known entity is not reweighted on it and a new one is added with the inflated spread;
    with "weak" it is a border-cut view."""
    full = VisualMemory(model, seed=13)
    full.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    before = full.summary(1)
    report = full.observe(1.1, CAMERA, FIX, [(1, 0, (0.352, 0.0), False, True)])
    assert report.updated == [1] and report.skipped == [] and full.summary(1).last_seen == 1.1
    assert spread(full.summary(1)) < spread(before)
    with pytest.raises(ValueError, match="occluded_views"):
        VisualMemory(model, occluded_views="sometimes")
    vm = VisualMemory(model, seed=14, occluded_views="skip")
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False), (3, 1, (0.30, -0.3), False, True)])
    assert spread(vm.summary(3)) > 0.02
    x = vm.particles(1)
    report = vm.observe(0.5, CAMERA, FIX, [(1, 0, (0.36, 0.0), False, True), (3, 1, (0.31, -0.3), False, True)])
    assert report.skipped == [(1, "occluded"), (3, "occluded")] and report.updated == []
    np.testing.assert_array_equal(vm.particles(1), x)
    arrays = Detections(np.array([1.0]), np.array([0.0]), np.array([[0.36, 0.0]]), np.array([False]),
                        occluded=np.array([True]))
    assert vm.observe(0.6, CAMERA, FIX, arrays).skipped == [(1, "occluded")]
    weak = VisualMemory(model, seed=15, occluded_views="weak")
    weak.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    report = weak.observe(1.1, CAMERA, FIX, [(1, 0, (0.352, 0.0), False, True)])
    assert report.updated == [1] and weak.summary(1).last_seen == 0.0


def test_malformed_partial_view_tuple_is_rejected(model):
    vm = VisualMemory(model, seed=16)
    report = vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False, True, "extra")])
    assert report.rejected and "malformed" in report.rejected[0][1] and vm.ids() == []


def test_remove_clear_and_summaries(model):
    vm = VisualMemory(model, n_particles=300, seed=16)
    vm.observe(0.0, CAMERA, FIX, [(i, i % 2, (0.3 + 0.01 * i, 0.0), False) for i in (1, 2, 3)])
    assert vm.remove(2) and not vm.remove(2)
    assert vm.ids() == [1, 3]
    s = {x.id: x for x in vm.summaries()}
    assert set(s) == {1, 3} and s[3].kind == 1 and s[1].n_particles == 300
    assert s[3].mean.shape == (2,) and s[3].cov.shape == (2, 2) and 0 < s[3].ess <= 300
    np.testing.assert_allclose(s[3].mean, vm.summary(3).mean)
    with pytest.raises(KeyError):
        vm.particles(2)
    vm.clear()
    assert len(vm) == 0 and vm.summaries() == []


def test_summaries_match_weighted_moments(model):
    vm = VisualMemory(model, seed=17)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.05), False)])
    vm.observe(0.1, CAMERA, FIX, [(1, 0, (0.352, 0.051), False)])
    x, w = vm.particles(1), vm.weights(1)
    s = vm.summary(1)
    np.testing.assert_allclose(s.mean, np.average(x, axis=0, weights=w))
    np.testing.assert_allclose(s.cov, np.cov(x.T, aweights=w, bias=True), atol=1e-12)
    assert s.ess == pytest.approx(1.0 / np.sum(w * w))


coord = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(obs=st.lists(st.tuples(coord, coord), min_size=1, max_size=6),
       cut=st.booleans(), k=st.sampled_from([1.0, 1.5, 2.5]))
def test_weights_stay_normalised_and_finite(model, obs, cut, k):
    vm = VisualMemory(model, n_particles=200, seed=18, noise_factor=k)
    vm.observe(0.0, CAMERA, FIX, [(1, 0, (0.35, 0.0), False)])
    for i, o in enumerate(obs):
        report = vm.observe(0.1 * (i + 1), CAMERA, FIX, [(1, 0, o, cut)])
        assert report.rejected == []
        w = vm.weights(1)
        assert np.isfinite(w).all() and np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        assert np.isfinite(vm.particles(1)).all()


# ---------------------------------------------------------------- per-kind models
def _biased_model(bias_xy, sd):
    """Every cell N(bias, sd^2 I); at azimuth 0 the gaze frame is the robot frame."""
    from gaze_common.observation_model import N_CELLS
    edges = {"azimuth": [-0.3, 0.3], "elevation": [-0.95, -0.7],
             "lateral": np.linspace(-0.15, 0.15, 8), "depth": [-0.08, -0.03, 0.03, 0.08]}
    return ObservationModel(edges, np.full(N_CELLS, 50), np.tile(bias_xy, (N_CELLS, 1)),
                            np.tile(np.eye(2) * sd * sd, (N_CELLS, 1, 1)))


def test_each_kind_is_weighted_and_initialised_with_its_own_model():
    # objects' error mean +3 mm along depth, containers' -5 mm: the same estimate puts an
    # object's belief 3 mm behind it and a container's 5 mm ahead of it
    obj = _biased_model([0.003, 0.0], 0.001)
    obj.with_kind_model(1, _biased_model([-0.005, 0.0], 0.001))
    cam, fix = np.array([0.0, 0.0, 0.4]), np.array([0.3, 0.0, 0.0])
    est = np.array([[0.30, 0.05], [0.30, -0.05]])
    mem = VisualMemory(obj, n_particles=400, seed=3)
    for i in range(5):
        mem.observe(0.2 * i, cam, fix, [(1, 0, est[0], False), (2, 1, est[1], False)])
    o, c = mem.summary(1), mem.summary(2)
    np.testing.assert_allclose(o.mean, est[0] - [0.003, 0.0], atol=4e-4)
    np.testing.assert_allclose(c.mean, est[1] + [0.005, 0.0], atol=4e-4)
    # without a container sub-model both kinds use the objects' model
    plain = VisualMemory(_biased_model([0.003, 0.0], 0.001), n_particles=400, seed=3)
    plain.observe(0.0, cam, fix, [(2, 1, est[1], False)])
    np.testing.assert_allclose(plain.summary(2).mean, est[1] - [0.003, 0.0], atol=4e-4)
