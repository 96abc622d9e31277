"""Issue 10: the ROS-free cores under generated input (hypothesis).

Whatever a message can carry reaches these functions once the nodes' checks are
passed, and the nodes' checks themselves lean on them. Properties: no exception
other than a ValueError that says why, and nothing non-finite or unnormalised comes
out.
"""
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from arm_executive import qmdp
from gaze_common.observation_model import ObservationModel
from gaze_controller.search import TableGeometry, TableSearch, make_in_view
from gaze_controller.strategies import (
    ArmStatus,
    EntityBelief,
    GazeContext,
    RandomStrategy,
    RewardBasedStrategy,
    RoundRobinStrategy,
)
from gaze_experiments.conditions import Conditions, make_conditions
from visual_memory.memory import VisualMemory

FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
MODEL = ObservationModel.load()
CAMERA = (0.0, -0.03, 0.35)
TABLE_Z = -0.12

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
table_x, table_y = st.floats(0.12, 0.52), st.floats(-0.45, 0.45)
coord = st.one_of(any_float, table_x, table_y, st.sampled_from([0.0, 1e-300, 1e155, 1e200, -1e308, 10.0]))
xyz_finite = st.tuples(finite, finite, finite)
fixation = st.tuples(table_x, table_y, st.just(TABLE_Z))


# -- visual memory ---------------------------------------------------------------
detection = st.tuples(
    st.one_of(st.integers(-3, 12), st.sampled_from([2**32 - 1, 2**32, 2**40]), any_float),   # entity id
    st.one_of(st.integers(-1, 3), any_float),                                                # kind
    st.tuples(coord, coord),                                                                 # estimate
    st.booleans())


def _sound(memory):
    snap = memory.snapshot()
    assert np.isfinite(snap["particles"]).all(), "non-finite particles"
    assert np.isfinite(snap["weights"]).all(), "non-finite weights"
    assert np.allclose(snap["weights"].sum(axis=1), 1.0), "weights not normalised"
    assert (np.abs(snap["particles"]) <= memory.max_range_m + 1.0).all(), "particles off in space"
    for s in memory.summaries():
        assert np.isfinite(s.mean).all() and np.isfinite(s.cov).all() and 0 < s.ess <= memory.n_particles


@FUZZ
@given(frames=st.lists(st.tuples(fixation, st.lists(detection, max_size=6)), min_size=1, max_size=5))
def test_visual_memory_observe_any_detections(frames):
    memory = VisualMemory(MODEL, n_particles=64, seed=0)
    t = 0.0
    for fix, dets in frames:
        t += 0.9
        report = memory.observe(t, CAMERA, fix, dets)
        assert len(report.rejected) + len(set(report.added) | set(report.updated)
                                         | set(report.reinitialised)) <= len(dets) + len(report.skipped)
        for _entity_id, reason in report.rejected:
            assert isinstance(reason, str) and reason
        _sound(memory)


@FUZZ
@given(camera=xyz_finite, fix=xyz_finite,
       dets=st.lists(st.tuples(st.integers(1, 5), st.integers(0, 1), st.tuples(table_x, table_y),
                               st.booleans()), min_size=1, max_size=4))
def test_visual_memory_observe_from_any_finite_gaze(camera, fix, dets):
    """Any finite oculomotor state (the node refuses non-finite and far ones first)."""
    memory = VisualMemory(MODEL, n_particles=32, seed=1)
    memory.observe(0.0, (0.0, -0.03, 0.35), (0.3, 0.0, TABLE_Z), dets)
    memory.observe(0.5, camera, fix, dets)
    _sound(memory)


# -- observation model -------------------------------------------------------------
@FUZZ
@given(obs=st.tuples(finite, finite), hyp=hnp.arrays(np.float64, st.integers(1, 8).map(lambda n: (n, 2)),
                                                       elements=finite),
       camera=xyz_finite, fix=xyz_finite, k=st.floats(0.1, 10.0))
def test_observation_model_log_likelihood_any_finite_input(obs, hyp, camera, fix, k):
    ll = MODEL.log_likelihood(np.array(obs), hyp, np.array(camera), np.array(fix), k)
    assert ll.shape == (hyp.shape[0],)
    assert not np.isnan(ll).any(), f"NaN log-likelihood for obs {obs}, hyp {hyp}, cam {camera}, fix {fix}"
    assert (ll < np.inf).all()


# -- eq. 1 -------------------------------------------------------------------------
particles = hnp.arrays(np.float64, st.integers(1, 12).map(lambda n: (n, 2)),
                       elements=st.floats(-2.0, 2.0))


@FUZZ
@given(q=st.lists(st.one_of(st.floats(-100, 0), st.sampled_from([np.nan, -np.inf, np.inf])),
                  min_size=5, max_size=5),
       per_option=st.lists(st.one_of(st.none(), particles), min_size=5, max_size=5),
       weight_seed=st.integers(0, 2**31), threshold=st.floats(1e-4, 1.0),
       admissible=st.one_of(st.none(), st.lists(st.booleans(), min_size=5, max_size=5)))
def test_qmdp_option_values_any_beliefs(q, per_option, weight_seed, threshold, admissible):
    rng = np.random.default_rng(weight_seed)
    weights = [None if p is None else rng.choice([0.0, 1.0, 1e-300, 1e300], size=len(p)) for p in per_option]
    values, best, vmax = qmdp.option_values(np.array(q), per_option, weights, None, threshold, admissible)
    q = np.array(q)
    adm = np.isfinite(q) & (np.ones(5, bool) if admissible is None else np.array(admissible))
    assert not np.isnan(values).any()
    assert (values[~adm] == -np.inf).all()
    if adm.any():
        assert best >= 0 and adm[best] and vmax == values[best] == values.max()
        assert (values[adm] >= q[adm].min() - 1e-9).all() and (values[adm] <= q[adm] + 1e-9).all()
    else:
        assert best == -1 and vmax == -np.inf


# -- gaze strategies ---------------------------------------------------------------
TABLE = TableGeometry(np.array([0.32, 0.0]), np.array([0.40, 0.90]), TABLE_Z)
IN_VIEW = make_in_view(np.array(CAMERA), 60.0, 40.0, table_z=TABLE_Z)

belief = st.builds(
    lambda eid, kind, centre, spread, n, w_seed: EntityBelief(
        eid, kind, np.asarray(centre) + np.random.default_rng(w_seed).normal(0, spread, (n, 2)),
        np.random.default_rng(w_seed + 1).random(n) + 1e-12),
    st.integers(1, 9), st.integers(0, 1), st.tuples(st.floats(0.0, 0.7), st.floats(-0.6, 0.6)),
    st.sampled_from([0.0, 1e-4, 0.005, 0.05, 0.3]), st.integers(1, 30), st.integers(0, 1000))
arm_status = st.builds(
    lambda name, q, targets, adm, thr: ArmStatus(name, 0, np.array(q), targets, np.array(adm), thr),
    st.sampled_from(["right", "left"]),
    st.lists(st.one_of(st.floats(-10, 0), st.just(np.nan)), min_size=5, max_size=5),
    st.lists(st.integers(0, 10), min_size=5, max_size=5),
    st.lists(st.booleans(), min_size=5, max_size=5), st.floats(0.001, 0.2))


@settings(FUZZ, max_examples=100)
@given(beliefs=st.lists(belief, max_size=4, unique_by=lambda b: b.entity_id),
       arms=st.lists(arm_status, max_size=2, unique_by=lambda a: a.name),
       strategy=st.sampled_from([RewardBasedStrategy, RandomStrategy, RoundRobinStrategy]),
       k=st.floats(1.0, 10.0), n_imagined=st.integers(1, 12), seed=st.integers(0, 100))
def test_gaze_strategies_decide_on_any_small_beliefs(beliefs, arms, strategy, k, n_imagined, seed):
    s = strategy(search=TableSearch(TABLE, IN_VIEW), seed=seed)
    context = GazeContext(beliefs=beliefs, arms=arms, camera_xyz=np.array(CAMERA),
                          fixation_xyz=np.array([0.32, 0.0, TABLE_Z]), model=MODEL, k=k,
                          n_imagined=n_imagined, in_view=IN_VIEW, table_z=TABLE_Z)
    d = s.decide(context)
    assert np.isfinite(d.fixation_xyz).all() and d.fixation_xyz.shape == (3,)
    ids = {b.entity_id for b in beliefs}
    assert d.searching or d.entity_id in ids
    assert all(not math.isnan(g) for g in d.gains.values())
    for v in d.values.values():
        assert not np.isnan(v).any()


# -- trial conditions --------------------------------------------------------------
value = st.one_of(any_float, st.integers(-2**40, 2**40), st.text(max_size=12), st.none(), st.booleans(),
                  st.lists(st.integers(), max_size=2), st.sampled_from(["60x40", "25x20", "x", "60x", "1e9x1"]))
keys = st.sampled_from(["seed", "threshold", "noise_factor", "noise", "fov", "fov_horizontal",
                        "fov_vertical", "trial_length", "initial_objects", "strategy", "colour"])


@FUZZ
@given(mapping=st.dictionaries(keys, value, max_size=5))
def test_make_conditions_accepts_only_valid_conditions_and_says_why_otherwise(mapping):
    try:
        c = make_conditions(mapping)
    except ValueError as err:
        assert str(err)
        return
    assert isinstance(c, Conditions)
    c.validate()
    assert all(math.isfinite(getattr(c, f)) for f in ("threshold", "noise_factor", "fov_horizontal",
                                                      "fov_vertical", "trial_length"))
    assert isinstance(c.seed, int) and isinstance(c.initial_objects, int) and isinstance(c.strategy, str)
