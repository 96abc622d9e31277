"""Gaze strategies (paper eqs. 2-4, baselines, table search) on synthetic scenes."""
import math

import numpy as np
import pytest

from arm_executive import qmdp
from gaze_common.testing import SyntheticIsotropicModel
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_controller.search import TableGeometry, TableSearch, fov_mask, fov_mask_many, make_in_view
from gaze_controller.strategies import (
    ArmStatus,
    EntityBelief,
    GazeContext,
    RandomStrategy,
    RewardBasedStrategy,
    RoundRobinStrategy,
)

TABLE = TableGeometry(centre_xy=(0.30, 0.0), size_xy=(0.40, 0.80), z=0.0)
CAMERA = np.array([0.0, -0.03, 0.35])
THR = 0.01
NAN = float("nan")


class NonBatchedModel:
    """Only the non-batched sample/log_likelihood API (exercises the fallback path)."""

    def __init__(self, inner):
        self.inner = inner

    def sample(self, *a, **kw):
        return self.inner.sample(*a, **kw)

    def log_likelihood(self, *a, **kw):
        return self.inner.log_likelihood(*a, **kw)


def cloud(centre, sigma, n=200, seed=0):
    rng = np.random.default_rng(seed)
    return np.asarray(centre, dtype=float) + sigma * rng.standard_normal((n, 2))


def disk_in_view(radius):
    def in_view(fixation_xyz, points_xy):
        d = np.asarray(points_xy, float) - np.asarray(fixation_xyz, float)[:2]
        return np.hypot(d[:, 0], d[:, 1]) <= radius
    return in_view


Q_RIGHT = np.array([-4.0, -5.0, -6.0, NAN, NAN])


def arm(name, q, targets, thr=THR):
    return ArmStatus(name=name, state=5, q_row=np.asarray(q, float),
                     option_targets=list(targets), threshold=thr)


def ctx(beliefs, arms, model=None, n_imagined=20, in_view=None, seed=0):
    return GazeContext(beliefs=beliefs, arms=arms, camera_xyz=CAMERA,
                       fixation_xyz=np.array([0.3, 0.0, 0.0]),
                       model=model or SyntheticIsotropicModel(), k=1.0,
                       n_imagined=n_imagined, rng=np.random.default_rng(seed),
                       in_view=in_view, table_z=0.0)


# --- eq. 2-4 -----------------------------------------------------------------------
def single_target_gain(sigma, model, seed=0):
    b = EntityBelief(1, KIND_OBJECT, cloud((0.3, -0.1), sigma, seed=seed))
    d = RewardBasedStrategy(seed=seed).decide(
        ctx([b], [arm("right", Q_RIGHT, [1, 0, 0, 0, 0])], model, n_imagined=200,
            seed=seed))
    return d.gains["right"]


def test_tight_target_gains_nothing():
    assert single_target_gain(0.0005, SyntheticIsotropicModel()) == pytest.approx(0, abs=1e-9)


def test_straddling_belief_gains_most():
    # Observation noise grows away from the fixation point (as in the paper's model:
    # off-centre locations are less accurate), so a belief spread far beyond the
    # threshold is still wide after one imagined look. (With a constant noise the
    # gain of a Gaussian belief grows monotonically with its spread.)
    model = SyntheticIsotropicModel(sigma0=0.003, slope=0.08)
    tight, straddle, far = (single_target_gain(s, model) for s in (0.0005, 0.008, 0.15))
    assert tight == pytest.approx(0.0, abs=1e-9)
    assert straddle > far > tight
    assert straddle > 0.5      # of the 2.0 available between Q and min Q


def hand_case(q_left):
    """2 arms, 3 entities, (almost) noiseless model: the posterior collapses onto
    the particle the imagined observation came from, so a visible target gives
    P_within = 1 and V^o = Q(s, o); everything is computable by hand."""
    m1, m2, m3 = np.array([0.3, -0.1]), np.array([0.3, 0.2]), np.array([0.3, -0.25])
    e1 = m1 + np.array([[0.005, 0], [-0.005, 0], [0, 0.03], [0, -0.03]])   # P_in = 0.5
    e2 = m2 + np.array([[0, 0], [0.02, 0], [-0.02, 0], [0, 0.02], [0, -0.02]])  # 0.2
    e3 = m3 + np.array([[0.001, 0], [-0.001, 0]])                          # 1.0
    beliefs = [EntityBelief(2, KIND_OBJECT, e2), EntityBelief(3, KIND_CONTAINER, e3),
               EntityBelief(1, KIND_OBJECT, e1)]
    arms = [arm("right", Q_RIGHT, [1, 0, 3, 0, 0]),
            arm("left", q_left, [2, 0, 0, 0, 0])]
    # FoV: a disk of 0.2 m: from 1 sees {1, 3}; from 2 sees {2}; from 3 sees {1, 3}
    return ctx(beliefs, arms, SyntheticIsotropicModel(sigma0=1e-5, slope=0.0),
               in_view=disk_in_view(0.2))


def test_hand_computed_case_left_wins():
    d = RewardBasedStrategy().decide(hand_case([-2.8, -4.0, -4.5, NAN, NAN]))
    # right: V^o now = [-6 + 2*0.5, -5, -6] -> max -5; after a look at 1 or 3: -4
    # left:  V^o now = [-4.5 + 1.7*0.2, -4, -4.5] = [-4.16, -4, ..] -> max -4
    assert d.entity_ids == (1, 2, 3)
    np.testing.assert_allclose(d.values["right"], [-4.0, -5.0, -4.0], atol=1e-9)
    np.testing.assert_allclose(d.values["left"], [-4.0, -2.8, -4.0], atol=1e-9)
    assert d.current_values == pytest.approx({"right": -5.0, "left": -4.0})
    assert d.gains == pytest.approx({"right": 1.0, "left": 1.2})
    assert (d.arm, d.entity_id) == ("left", 2)
    np.testing.assert_allclose(d.fixation_xyz, [0.3, 0.2, 0.0])


def test_hand_computed_case_right_wins_tie_to_lowest_id():
    d = RewardBasedStrategy().decide(hand_case([-3.5, -4.0, -4.5, NAN, NAN]))
    assert d.gains == pytest.approx({"right": 1.0, "left": 0.5})
    assert (d.arm, d.entity_id) == ("right", 1)      # p = 1 and p = 3 tie at -4


def reference_values(context, n_omega, seed):
    """Independent brute-force eqs. 2-4, plain loops (one omega at a time)."""
    rng = np.random.default_rng(seed)
    model = context.model
    beliefs = sorted(context.beliefs, key=lambda b: b.entity_id)
    by_id = {b.entity_id: b for b in beliefs}

    def norm_w(b):
        w = np.ones(len(b.particles)) if b.weights is None else np.asarray(b.weights)
        return w / w.sum()

    def mean(b):
        return norm_w(b) @ b.particles

    def p_within(particles, w, target, thr):
        return sum(wi for g, wi in zip(particles, w) if np.linalg.norm(g - target) <= thr)

    out = {}
    for a in context.arms:
        adm = [o for o in range(5) if np.isfinite(a.q_row[o])]
        q_min = min(a.q_row[o] for o in adm)
        v_now = {}
        for o in adm:
            e = a.option_targets[o]
            if e == 0:
                v_now[o] = a.q_row[o]
            else:
                b = by_id[e]
                v_now[o] = q_min + (a.q_row[o] - q_min) * p_within(
                    b.particles, norm_w(b), mean(b), a.threshold)
        vals = []
        for p in beliefs:
            fix = np.array([*mean(p), 0.0])
            total = 0.0
            for _ in range(n_omega):
                best = -np.inf
                for o in adm:
                    e = a.option_targets[o]
                    if e == 0:
                        v = v_now[o]
                    else:
                        b = by_id[e]
                        seen = e == p.entity_id or context.in_view(fix, mean(b)[None])[0]
                        if not seen:
                            v = v_now[o]
                        else:
                            w = norm_w(b)
                            g = b.particles[rng.choice(len(w), p=w)]
                            omega = model.sample(g[None], context.camera_xyz, fix, rng,
                                                 context.k)[0]
                            lik = np.exp(model.log_likelihood(
                                omega, b.particles, context.camera_xyz, fix, context.k))
                            post = w * lik / (w * lik).sum()
                            v = q_min + (a.q_row[o] - q_min) * p_within(
                                b.particles, post, post @ b.particles, a.threshold)
                    best = max(best, v)
                total += best
            vals.append(total / n_omega)
        out[a.name] = np.array(vals)
    return out


def brute_scene(model):
    beliefs = [EntityBelief(1, KIND_OBJECT, cloud((0.30, -0.10), 0.008, n=80, seed=1)),
               EntityBelief(2, KIND_OBJECT, cloud((0.32, 0.15), 0.015, n=80, seed=2)),
               EntityBelief(3, KIND_CONTAINER, cloud((0.30, -0.28), 0.004, n=80, seed=3))]
    arms = [arm("right", [-4.0, -5.0, -5.5, NAN, NAN], [1, 0, 3, 0, 0]),
            arm("left", [-3.0, -4.0, -4.5, NAN, NAN], [2, 0, 0, 0, 0])]
    return ctx(beliefs, arms, model, n_imagined=400, in_view=disk_in_view(0.25))


def test_matches_brute_force_reference():
    # Each imagined option draws its own omega in the reference: with one target per
    # fixation visible for each arm that is the same distribution as the joint draw.
    c = brute_scene(SyntheticIsotropicModel(sigma0=0.003, slope=0.05))
    d = RewardBasedStrategy().decide(c)
    ref = reference_values(c, 400, seed=7)
    for name in ("right", "left"):
        np.testing.assert_allclose(d.values[name], ref[name], atol=0.1)
    gains_ref = {n: ref[n].max() - d.current_values[n] for n in ref}
    ms_ref = max(gains_ref, key=gains_ref.get)
    assert d.arm == ms_ref
    assert d.entity_id == d.entity_ids[int(np.argmax(ref[ms_ref]))]


def test_fallback_path_agrees_with_batched_path():
    inner = SyntheticIsotropicModel(sigma0=0.003, slope=0.05)
    fast = RewardBasedStrategy().decide(brute_scene(inner))
    slow = RewardBasedStrategy().decide(brute_scene(NonBatchedModel(inner)))
    for name in ("right", "left"):
        np.testing.assert_allclose(fast.values[name], slow.values[name], atol=0.1)
    assert (fast.arm, fast.entity_id) == (slow.arm, slow.entity_id)


def test_current_values_match_eq1_of_arm_executive():
    c = brute_scene(SyntheticIsotropicModel())
    d = RewardBasedStrategy().decide(c)
    by_id = {b.entity_id: b for b in c.beliefs}
    for a in c.arms:
        parts = [by_id[e].particles if e else None for e in a.option_targets]
        _, _, vmax = qmdp.option_values(a.q_row, parts, threshold=a.threshold)
        assert d.current_values[a.name] == pytest.approx(vmax)


def test_decision_record_and_idle_arm():
    c = brute_scene(SyntheticIsotropicModel())
    c.arms.append(arm("idle", [NAN] * 5, [0] * 5))
    d = RewardBasedStrategy().decide(c)
    assert d.strategy == "reward" and not d.searching
    assert d.gains["idle"] == -np.inf and d.arm in ("right", "left")
    assert d.decision_time_s > 0
    assert set(d.values) == {"right", "left", "idle"}


# --- baselines and search ------------------------------------------------------------
def scene_beliefs(ids):
    return [EntityBelief(i, KIND_OBJECT, cloud((0.2 + 0.02 * i, -0.3 + 0.06 * i), 0.01,
                                               n=20, seed=i)) for i in ids]


def test_random_visits_every_entity():
    s = RandomStrategy(seed=3)
    c = ctx(scene_beliefs([4, 9, 2, 7]), [])
    seen = {s.decide(c).entity_id for _ in range(100)}
    assert seen == {2, 4, 7, 9}


def test_round_robin_cycles_and_follows_changes():
    s = RoundRobinStrategy()
    c = ctx(scene_beliefs([4, 9, 2, 7]), [])
    assert [s.decide(c).entity_id for _ in range(6)] == [2, 4, 7, 9, 2, 4]
    c.beliefs = scene_beliefs([2, 5, 9, 11])          # 4, 7 gone, 5, 11 new
    assert [s.decide(c).entity_id for _ in range(5)] == [5, 9, 11, 2, 5]


@pytest.mark.parametrize("fov", [(60, 40), (25, 20)])
def test_search_covers_table(fov):
    in_view = make_in_view(CAMERA, *fov, table_z=TABLE.z)
    search = TableSearch(TABLE, in_view)
    (x0, x1), (y0, y1) = TABLE.bounds
    rng = np.random.default_rng(0)
    pts = np.vstack([TABLE.grid(0.007),
                     np.column_stack([rng.uniform(x0, x1, 2000), rng.uniform(y0, y1, 2000)])])
    assert not search.uncovered(pts).any()
    # the traversal visits every raster fixation, neighbours after each other
    n = len(search.fixations)
    visited = {tuple(search.next_fixation()) for _ in range(2 * n)}
    assert len(visited) == n
    assert n >= (4 if fov == (25, 20) else 1)


def test_fov_mask_geometry():
    fix = np.array([0.3, 0.0, 0.0])
    assert fov_mask(CAMERA, fix, fix[None], 60, 40)[0]
    assert not fov_mask(CAMERA, fix, np.array([[0.3, 2.0, 0.0]]), 60, 40)[0]
    assert not fov_mask(CAMERA, fix, np.array([[-1.0, 0.0, 0.0]]), 60, 40)[0]


def test_fov_mask_many_is_fov_mask_row_by_row():
    # the strategies take visibility from fov_mask_many: it must be the very same test,
    # bit for bit, or a point at the FoV's edge could be seen in one and not the other
    rng = np.random.default_rng(3)
    fixes = np.column_stack([rng.uniform(0.1, 0.5, 40), rng.uniform(-0.4, 0.4, 40), np.zeros(40)])
    pts = np.column_stack([rng.uniform(-0.2, 0.8, 500), rng.uniform(-1.0, 1.0, 500), np.zeros(500)])
    many = fov_mask_many(CAMERA, fixes, pts, 60, 40)
    assert many.shape == (40, 500) and 0 < many.mean() < 1
    for f, row in zip(fixes, many):
        assert np.array_equal(row, fov_mask(CAMERA, f, pts, 60, 40))
    assert np.array_equal(make_in_view(CAMERA, 60, 40).many(fixes, pts[:, :2]), many)
    assert fov_mask_many(CAMERA, np.zeros((0, 3)), pts, 60, 40).shape == (0, 500)


def test_reused_work_arrays_give_a_fresh_strategys_decisions():
    # the strategy keeps its (K, M, N) work arrays between decisions; scenes that grow
    # and shrink must decide exactly as a new strategy does on each
    model = SyntheticIsotropicModel(sigma0=0.003, slope=0.05)
    in_view = make_in_view(CAMERA, 60, 40)
    kept = RewardBasedStrategy(seed=1)
    for n_ent, n_part in [(6, 200), (2, 50), (6, 300), (3, 200)]:
        beliefs = [EntityBelief(i + 1, KIND_CONTAINER if i == 1 else KIND_OBJECT,
                                cloud((0.25 + 0.03 * i, (-1) ** i * 0.1 * (1 + i % 3)), 0.004 + 0.003 * i,
                                      n=n_part, seed=i)) for i in range(n_ent)]
        arms = [arm("right", Q_RIGHT, [min(3, n_ent), 0, 1, 0, 0]), arm("left", Q_RIGHT, [n_ent, 0, 2, 0, 0])]
        a = kept.decide(ctx(beliefs, arms, model, in_view=in_view, seed=n_ent))
        b = RewardBasedStrategy(seed=1).decide(ctx(beliefs, arms, model, in_view=in_view, seed=n_ent))
        assert not a.searching and (a.arm, a.entity_id) == (b.arm, b.entity_id)
        for name in ("right", "left"):
            assert np.array_equal(a.values[name], b.values[name])


@pytest.mark.parametrize("cls", [RewardBasedStrategy, RandomStrategy, RoundRobinStrategy])
def test_empty_memory_searches(cls):
    search = TableSearch(TABLE, make_in_view(CAMERA, 40, 30))
    s = cls(search=search)
    d = s.decide(ctx([], [arm("right", Q_RIGHT, [0] * 5)]))
    assert d.searching and d.entity_id == 0
    np.testing.assert_allclose(d.fixation_xyz, search.fixations[0])
    # containers only: still searching by default, not with the literal condition
    box = [EntityBelief(1, KIND_CONTAINER, cloud((0.3, -0.3), 0.003, n=20))]
    assert s.decide(ctx(box, [arm("right", Q_RIGHT, [0, 0, 1, 0, 0])])).searching
    s2 = cls(search=search, search_when="empty_memory")
    d2 = s2.decide(ctx(box, [arm("right", Q_RIGHT, [0, 0, 1, 0, 0])]))
    assert not d2.searching and d2.entity_id == 1


def test_posterior_underflow_rows_are_redone():
    x = np.array([[[0.0, 0.0], [0.02, 0.0]]])                 # K=1, N=2
    ll = np.array([[[-2000.0, -2001.0], [0.0, -50.0]]])     # row 0 underflows
    out = RewardBasedStrategy._posterior_mass(ll.copy(), x, [0.006], shifted=True)
    assert out.shape == (1, 1, 2) and np.isfinite(out).all()
    # row 0 redone with the row max: weights (1, e^-1); posterior mean x = 5.4 mm,
    # so only particle 0 is within 6 mm of it
    p0 = 1.0 / (1.0 + math.exp(-1.0))
    assert out[0, 0, 0] == pytest.approx(p0)
    assert out[0, 0, 1] == pytest.approx(1.0, abs=1e-12)


def test_scene_means_are_each_beliefs_weighted_mean_bit_for_bit():
    # the stacked matmul of the scene's means must be w @ g's numbers, belief by belief
    from gaze_controller.strategies import _Scene
    rng = np.random.default_rng(9)
    for n in (1, 7, 200, 513):
        beliefs = [EntityBelief(i + 1, KIND_OBJECT, cloud((0.3, 0.1 * i), 0.01, n=n, seed=i),
                                rng.uniform(0.5, 1.5, n)) for i in range(9)]
        sc = _Scene(ctx(beliefs, []), 0.0)
        want = np.array([(b.weights / b.weights.sum()) @ b.particles for b in beliefs])
        assert sc.means.tobytes() == want.tobytes()


def test_runs_with_gaze_common_observation_model():
    om = pytest.importorskip("gaze_common.observation_model")
    rng = np.random.default_rng(0)
    n = 4000
    fix = np.column_stack([rng.uniform(0.1, 0.5, n), rng.uniform(-0.4, 0.4, n), np.zeros(n)])
    true = fix[:, :2] + rng.uniform(-0.15, 0.15, (n, 2))
    cam = np.tile(CAMERA, (n, 1))
    est = SyntheticIsotropicModel().sample(true, cam, fix, rng)
    model = om.ObservationModel.fit({"camera_xyz": cam, "fixation_xyz": fix,
                                     "true_xy": true, "estimate_xy": est})
    s = RewardBasedStrategy()
    d = s.decide(brute_scene(model))
    assert s.batched_moments is True          # one row-wise error_mean_cov call
    assert d.arm in ("right", "left") and d.entity_id in (1, 2, 3)
    assert all(np.isfinite(v).all() for v in d.values.values())


class TwoKindModel(SyntheticIsotropicModel):
    """Objects: this model; containers (``for_kind(KIND_CONTAINER)``): ``container``."""

    def __init__(self, sigma0, container_sigma0):
        super().__init__(sigma0=sigma0, slope=0.0)
        self.container = SyntheticIsotropicModel(sigma0=container_sigma0, slope=0.0)

    def for_kind(self, kind):
        return self.container if kind == KIND_CONTAINER else self


def test_imagined_observations_of_a_container_use_the_containers_model():
    # moveToContainer (option 2) is the arm's best option if the container's belief is
    # within the threshold; a look helps only as much as the model that sees it is sharp
    def gain(model):
        b = EntityBelief(2, KIND_CONTAINER, cloud((0.26, -0.30), 0.012, seed=4))
        o = EntityBelief(1, KIND_OBJECT, cloud((0.30, -0.10), 0.001, seed=5))   # no target
        d = RewardBasedStrategy(seed=1).decide(
            ctx([o, b], [arm("right", [NAN, -5.0, -3.0, NAN, NAN], [0, 0, 2, 0, 0])], model,
                n_imagined=200, seed=1))
        return d.gains["right"]

    sharp_containers = gain(TwoKindModel(sigma0=0.05, container_sigma0=0.002))
    blurred_containers = gain(TwoKindModel(sigma0=0.002, container_sigma0=0.05))
    assert sharp_containers > 0.5 and blurred_containers < 0.1 * sharp_containers
    assert gain(SyntheticIsotropicModel(sigma0=0.002, slope=0.0)) == pytest.approx(sharp_containers, rel=0.2)


def test_posterior_exp_is_np_exp_bit_for_bit():
    # the posterior weights skip exp() where it is 0.0: the numbers must be exp()'s
    from gaze_controller.strategies.kernel import _EXP_ZERO, _exp
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-2000.0, 5.0, 200_000), rng.uniform(-750.0, -740.0, 20_000),
                        [_EXP_ZERO, np.nextafter(_EXP_ZERO, 0.0), -745.1, -1e30, -np.inf, np.inf, np.nan, 0.0]])
    got = _exp(x, np.empty_like(x), np.empty(x.shape, bool))
    with np.errstate(under="ignore", over="ignore"):
        want = np.exp(x)
    assert got.tobytes() == want.tobytes()
    assert (want[x < _EXP_ZERO] == 0.0).all() and (want[(x > -745.1) & (x < -740.0)] > 0.0).all()


def test_optical_frames_are_optical_frame_number_for_number():
    # fov_mask_many's frames, all fixations at once, must be fov_mask's own numbers
    # (a vertical gaze, no horizontal direction, included)
    from gaze_controller.search import _optical_frame, _optical_frames
    rng = np.random.default_rng(6)
    fixes = np.column_stack([rng.uniform(-0.5, 0.9, 300), rng.uniform(-0.9, 0.9, 300), rng.uniform(-0.1, 0.1, 300)])
    fixes[7] = [CAMERA[0], CAMERA[1], 0.0]
    _, axis, left, up = _optical_frames(CAMERA, fixes)
    for p, f in enumerate(fixes):
        _, a1, l1, u1 = _optical_frame(CAMERA, f)
        assert tuple(float(c[p, 0]) for c in axis + left + up) == a1 + l1 + u1
    assert (left[0][7, 0], left[1][7, 0]) == (0.0, 1.0)


def test_exp_float32_option_is_off_by_default_and_close_when_on():
    # the changed-arithmetic option: never on unless asked for; when on, eq. 3's values
    # move only in the digits float32 cannot hold
    c = brute_scene(SyntheticIsotropicModel(sigma0=0.003, slope=0.05))
    assert RewardBasedStrategy().exp_float32 is False
    exact = RewardBasedStrategy(seed=2).decide(c)
    c.rng = np.random.default_rng(0)
    fast = RewardBasedStrategy(seed=2, exp_float32=True).decide(c)
    c.rng = np.random.default_rng(0)
    again = RewardBasedStrategy(seed=2).decide(c)
    for name in ("right", "left"):
        assert np.array_equal(exact.values[name], again.values[name])
        np.testing.assert_allclose(fast.values[name], exact.values[name], rtol=0, atol=1e-5)
    assert any(not np.array_equal(fast.values[n], exact.values[n]) for n in ("right", "left"))
