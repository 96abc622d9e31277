"""Unit tests of gaze_common.observation_model (pure numpy, synthetic calibration data)."""
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaze_common.observation_model import (
    CHI2_2_95,
    N_CELLS,
    GlobalGaussian,
    ObservationModel,
    gaze_axes,
    kind_groups,
    loglik_gain,
    per_kind,
)
from gaze_common.testing import synthetic_calibration
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT

CAMERA = np.array([-0.03, -0.034, 0.40])
EDGES = {"azimuth": [-0.3, 0.3], "elevation": [-0.95, -0.7]}


def synthetic_samples(rng, n, noiseless=False):
    """Calibration-like samples whose error law is constant within each cell.

    Error in the gaze frame: depth std grows with the lateral bin's distance from the
    in-line bin, bias along depth is proportional to the signed lateral bin, so the
    405-cell model is exact for these data and a single Gaussian is not.
    """
    scale = 0.0 if noiseless else 1.0

    def constant_per_cell(lateral, rng):
        lat_bin = np.searchsorted([-0.15, -0.10, -0.06, -0.02, 0.02, 0.06, 0.10, 0.15],
                                  lateral, side="right") - 4
        sd_d = 0.002 + 0.003 * np.abs(lat_bin)
        sd_l = 0.0015 + 0.001 * np.abs(lat_bin)
        e_d = 0.001 * lat_bin + scale * sd_d * rng.standard_normal(n)
        e_l = -0.0005 * lat_bin + scale * sd_l * rng.standard_normal(n)
        return e_d, e_l

    return synthetic_calibration(rng, n, CAMERA, constant_per_cell)


@pytest.fixture(scope="module")
def model():
    return ObservationModel.fit(synthetic_samples(np.random.default_rng(0), 60000),
                                edges=EDGES, created_by="test", seed=0)


FIX = np.array([0.35, 0.0, 0.0])


def test_cell_index_separates_left_inline_right(model):
    # Looking straight ahead from the camera's y: left = +y, right = -y.
    cam = np.array([0.0, 0.0, 0.4])
    pts = np.array([[0.35, 0.08], [0.35, 0.0], [0.35, -0.08], [0.40, 0.0], [0.30, 0.0]])
    _, _, lat, dep = ObservationModel.split_index(model.cell_index(cam, FIX, pts))
    assert lat[0] > 4 and lat[1] == 4 and lat[2] < 4
    assert dep[3] > 2 and dep[1] == 2 and dep[4] < 2      # far / at / near the fixation
    # Gaze turned 90 deg left (depth axis = +y): +y offsets are now "far", and -x is left.
    fix_left = np.array([0.0, 0.35, 0.0])
    pts = np.array([[-0.08, 0.35], [0.0, 0.35], [0.08, 0.35], [0.0, 0.45]])
    _, _, lat, dep = ObservationModel.split_index(model.cell_index(cam, fix_left, pts))
    assert lat[0] > 4 and lat[1] == 4 and lat[2] < 4 and dep[3] == 4


def test_cell_index_range_and_outer_bins_are_open(model):
    rng = np.random.default_rng(1)
    pts = rng.uniform(-5, 5, (1000, 2))
    cells = model.cell_index(CAMERA, FIX, pts)
    assert cells.shape == (1000,) and cells.min() >= 0 and cells.max() < N_CELLS
    far_left = model.cell_index(np.array([0.0, 0.0, 0.4]), FIX, np.array([[0.35, 3.0]]))
    assert ObservationModel.split_index(far_left)[2][0] == 8


def test_oculomotor_cell_follows_gaze_direction(model):
    pts = np.array([[0.0, 0.0]])
    az_bins = [ObservationModel.split_index(model.cell_index(np.zeros(3), f, pts + f[:2]))[0][0]
               for f in (np.array([0.3, -0.3, -0.3]), np.array([0.3, 0.0, -0.3]),
                         np.array([0.3, 0.3, -0.3]))]
    assert az_bins == [0, 1, 2]                                # right, centre, left


def test_vertical_gaze_is_defined(model):
    cam = np.array([0.35, 0.0, 0.4])
    ll = model.log_likelihood(np.array([0.35, 0.0]), np.array([[0.35, 0.01]]), cam, FIX)
    assert np.isfinite(ll).all()


@pytest.mark.parametrize("k", [1.0, 2.0])
def test_likelihood_integrates_to_one(model, k):
    hyps = np.array([[0.35, 0.0], [0.35, 0.12], [0.30, -0.07], [0.45, 0.2]])
    for h in hyps:
        mean, cov = model.error_mean_cov(CAMERA, FIX, h[None], k)
        sd = np.sqrt(np.diag(cov[0]))
        gx = np.linspace(-7, 7, 301) * sd[0] + h[0] + mean[0, 0]
        gy = np.linspace(-7, 7, 301) * sd[1] + h[1] + mean[0, 1]
        grid = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
        dens = np.exp(model.log_likelihood_many(grid, h[None], CAMERA, FIX, k))[:, 0]
        integral = dens.sum() * (gx[1] - gx[0]) * (gy[1] - gy[0])
        assert integral == pytest.approx(1.0, abs=2e-3)
        np.testing.assert_allclose(model.likelihood(grid[:50], h[None], CAMERA, FIX, k),
                                   dens[:50], rtol=1e-12)


def test_sampling_reproduces_cell_mean_and_cov(model):
    rng = np.random.default_rng(2)
    h = np.array([0.33, 0.09])
    n = 200_000
    draws = model.sample(np.tile(h, (n, 1)), CAMERA, FIX, rng) - h
    mean, cov = model.error_mean_cov(CAMERA, FIX, h[None])
    sd = np.sqrt(np.diag(cov[0]))
    np.testing.assert_allclose(draws.mean(0), mean[0], atol=5 * sd.max() / math.sqrt(n))
    np.testing.assert_allclose(np.cov(draws.T), cov[0], rtol=0.02, atol=0.02 * sd.prod())


def test_k_scales_the_standard_deviations(model):
    rng = np.random.default_rng(3)
    pts = np.array([[0.35, 0.0], [0.40, 0.11], [0.28, -0.13]])
    m1, c1 = model.error_mean_cov(CAMERA, FIX, pts, 1.0)
    m2, c2 = model.error_mean_cov(CAMERA, FIX, pts, 2.5)
    np.testing.assert_allclose(m2, m1)
    np.testing.assert_allclose(c2, 2.5 ** 2 * c1)
    h = np.tile(pts[1], (100_000, 1))
    s1 = model.sample(h, CAMERA, FIX, rng, 1.0).std(0)
    s2 = model.sample(h, CAMERA, FIX, rng, 2.5).std(0)
    np.testing.assert_allclose(s2 / s1, 2.5, rtol=0.02)
    # Density: scaling the residual by k keeps the Mahalanobis distance.
    delta = np.array([0.003, -0.002])
    l1 = model.log_likelihood(pts[1] + m1[1] + delta, pts[1:2], CAMERA, FIX, 1.0)
    l2 = model.log_likelihood(pts[1] + m1[1] + 2.5 * delta, pts[1:2], CAMERA, FIX, 2.5)
    np.testing.assert_allclose(l2, l1 - 2 * math.log(2.5))


def test_many_variants_match_single_calls(model):
    rng = np.random.default_rng(4)
    hyps = rng.normal([0.35, 0.0], 0.08, (30, 2))
    obs = rng.normal([0.35, 0.0], 0.08, (7, 2))
    many = model.log_likelihood_many(obs, hyps, CAMERA, FIX, 1.5)
    assert many.shape == (7, 30)
    for i, o in enumerate(obs):
        np.testing.assert_allclose(many[i], model.log_likelihood(o, hyps, CAMERA, FIX, 1.5))
    fixes = np.stack([FIX, FIX + [0.05, 0.1, 0.0], FIX - [0.05, 0.1, 0.0]])
    batched = model.log_likelihood_many(np.stack([obs] * 3), np.stack([hyps] * 3),
                                        np.stack([CAMERA] * 3), fixes, 1.5)
    assert batched.shape == (3, 7, 30)
    for b in range(3):
        np.testing.assert_allclose(batched[b], model.log_likelihood_many(
            obs, hyps, CAMERA, fixes[b], 1.5))
    assert model.sample_many(hyps, CAMERA, FIX, rng, 1.0).shape == (30, 2)
    assert model.sample_many(hyps, CAMERA, FIX, rng, 1.0, size=5).shape == (5, 30, 2)
    per_row = model.sample_many(hyps[:3], np.stack([CAMERA] * 3), fixes, rng, 1.0, size=4)
    assert per_row.shape == (4, 3, 2) and np.isfinite(per_row).all()


def test_save_load_round_trip(model, tmp_path):
    path = model.save(tmp_path / "om.json")
    data = json.loads(path.read_text())
    for key in ("format_version", "created_by", "seed", "n_samples", "edges", "cells"):
        assert key in data
    assert data["format_version"] == 1 and len(data["cells"]) == N_CELLS
    loaded = ObservationModel.load(path)
    np.testing.assert_array_equal(loaded.means, model.means)
    np.testing.assert_array_equal(loaded.covs, model.covs)
    np.testing.assert_array_equal(loaded.counts, model.counts)
    assert list(loaded.fills) == list(model.fills)
    for key in model.edges:
        np.testing.assert_array_equal(loaded.edges[key], model.edges[key])
    assert loaded.meta["seed"] == 0 and loaded.meta["created_by"] == "test"
    pts = np.random.default_rng(5).normal([0.35, 0], 0.1, (50, 2))
    np.testing.assert_array_equal(loaded.log_likelihood(pts[0], pts, CAMERA, FIX),
                                  model.log_likelihood(pts[0], pts, CAMERA, FIX))
    data["format_version"] = 99
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError):
        ObservationModel.load(tmp_path / "bad.json")


def test_default_path_points_into_the_package():
    path = ObservationModel.default_path()
    assert path.parts[-3:] == ("gaze_common", "data", "observation_model_table.json")
    assert ObservationModel.default_path("mid_height").name == "observation_model_mid_height.json"
    with pytest.raises(ValueError, match="depth_plane"):
        ObservationModel.default_path("floor")
    if not path.exists():
        with pytest.raises(FileNotFoundError):
            ObservationModel.load()


def test_the_depth_plane_round_trips_and_a_sub_model_of_another_plane_is_refused(model, tmp_path):
    assert model.depth_plane is None and "depth_plane" not in model.to_dict()
    model.meta["depth_plane"] = "table"
    try:
        data = json.loads(model.save(tmp_path / "om.json").read_text())
        assert data["depth_plane"] == "table" and "depth_plane" not in data["fit"]
        assert ObservationModel.load(tmp_path / "om.json", depth_plane="table").depth_plane == "table"
        other = ObservationModel.from_dict({**data, "depth_plane": "mid_height"})
        with pytest.raises(ValueError, match="mid_height sub-model"):
            ObservationModel.from_dict(data).with_kind_model(1, other)
        with pytest.raises(ValueError, match="depth_plane"):
            ObservationModel.from_dict({**data, "depth_plane": "floor"})
    finally:
        del model.meta["depth_plane"]


def test_sparse_cells_are_filled_explicitly_and_not_degenerate():
    rng = np.random.default_rng(6)
    s = synthetic_samples(rng, 4000)
    # Keep only objects roughly in line with the fixation, plus 3 samples far left.
    u, _, _ = gaze_axes(s["camera_xyz"], s["fixation_xyz"])
    rel = s["true_xy"] - s["fixation_xyz"][:, :2]
    lateral = -rel[:, 0] * u[:, 1] + rel[:, 1] * u[:, 0]
    keep = np.abs(lateral) < 0.04
    keep[np.flatnonzero(lateral > 0.16)[:3]] = True
    s = {k: v[keep] for k, v in s.items()}
    m = ObservationModel.fit(s, edges=EDGES, min_samples=10, prior_strength=5)
    fills = set(m.fills)
    assert {"data", "shrunk", "parent"} <= fills
    assert set(m.parents[m.fills != "data"]) <= {"neighbours", "oculomotor", "global"}
    assert np.all(m.parents[m.fills == "data"] == "none")
    assert np.all(m.counts[m.fills == "data"] >= 10)
    assert np.all((m.counts[m.fills == "shrunk"] > 0) & (m.counts[m.fills == "shrunk"] < 10))
    assert np.all(m.counts[m.fills == "parent"] == 0)
    eig = np.linalg.eigvalsh(m.covs)
    assert np.isfinite(m.means).all() and np.all(eig >= 1e-6 * (1 - 1e-9))
    # Noiseless calibration: covariances are floored, not singular.
    m0 = ObservationModel.fit(synthetic_samples(rng, 3000, noiseless=True), edges=EDGES)
    assert m0.floored.any() and np.all(np.linalg.eigvalsh(m0.covs) >= 1e-6 * (1 - 1e-9))


def test_shrinkage_follows_the_documented_formula():
    """Cell B (3 samples) is shrunk toward its only populated neighbour A (pooled)."""
    rng = np.random.default_rng(7)
    cam, fix = np.array([0.0, 0.0, 0.4]), np.array([0.35, 0.0, 0.0])
    err_a = rng.normal([0.002, 0.0], 0.001, (200, 2))
    err_b = np.array([[0.010, 0.000], [0.012, 0.001], [0.008, -0.001]])
    true = np.vstack([np.tile([0.35, 0.0], (200, 1)), np.tile([0.35, 0.04], (3, 1))])
    err = np.vstack([err_a, err_b])
    n = true.shape[0]
    s = {"camera_xyz": np.tile(cam, (n, 1)), "fixation_xyz": np.tile(fix, (n, 1)),
         "true_xy": true, "estimate_xy": true + err}
    m = ObservationModel.fit(s, edges=EDGES, min_samples=10, prior_strength=5.0,
                             cov_floor_m=1e-4)
    cell_a, cell_b = m.cell_index(cam, fix, true[[0, -1]])
    assert m.fills[cell_a] == "data" and m.fills[cell_b] == "shrunk"
    assert m.parents[cell_b] == "neighbours"
    # Gaze along +x: gaze frame (depth, lateral) = robot (x, y).
    m_a, c_a = err_a.mean(0), np.cov(err_a.T)
    m_b = err_b.mean(0)
    scat_b = (err_b - m_b).T @ (err_b - m_b)
    d = m_b - m_a
    np.testing.assert_allclose(m.means[cell_b], (3 * m_b + 5 * m_a) / 8)
    np.testing.assert_allclose(m.covs[cell_b],
                               (scat_b + 5 * c_a + 3 * 5 / 8 * np.outer(d, d)) / 8)
    np.testing.assert_allclose(m.means[cell_a], m_a)
    assert set(m.parents) == {"none", "neighbours", "oculomotor", "global"}
    empty = m.fills == "parent"
    assert np.all(m.counts[empty] == 0)


def test_fit_is_calibrated_and_beats_one_gaussian(model):
    held_out = synthetic_samples(np.random.default_rng(8), 20000)
    cov = model.coverage95(held_out)
    assert 0.935 <= cov <= 0.965
    base = GlobalGaussian.fit(synthetic_samples(np.random.default_rng(0), 60000))
    assert loglik_gain(model, base, held_out) > 0.1
    assert model.mean_log_likelihood(held_out) > base.mean_log_likelihood(held_out)
    assert 0.0 < base.coverage95(held_out) <= 1.0
    assert np.mean(model.mahalanobis2(held_out) <= CHI2_2_95) == pytest.approx(cov)


def test_fit_rejects_bad_samples():
    s = synthetic_samples(np.random.default_rng(9), 100)
    s["estimate_xy"][3, 0] = np.nan
    with pytest.raises(ValueError):
        ObservationModel.fit(s)
    with pytest.raises(ValueError):
        ObservationModel.fit({k: v[:5] for k, v in synthetic_samples(
            np.random.default_rng(9), 100).items()})


finite = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(obs=st.tuples(finite, finite), hyp=st.tuples(finite, finite),
       fix=st.tuples(finite, finite), k=st.floats(0.5, 3.0))
def test_log_likelihood_is_finite_for_finite_inputs(model, obs, hyp, fix, k):
    fixation = np.array([fix[0], fix[1], 0.0])
    ll = model.log_likelihood(np.array(obs), np.array([hyp]), CAMERA, fixation, k)
    assert ll.shape == (1,) and np.isfinite(ll).all()
    assert ll[0] <= model.log_likelihood(
        np.array(hyp) + model.error_mean_cov(CAMERA, fixation, np.array([hyp]))[0][0],
        np.array([hyp]), CAMERA, fixation, k)[0] + 1e-9       # the mode is the maximum


# ---------------------------------------------------------------- per-kind models
def _constant_model(mean, sd, seed=0):
    """Every cell the same Gaussian: error ~ N(mean, sd^2 I) in the gaze frame."""
    cov = np.tile(np.eye(2) * sd * sd, (N_CELLS, 1, 1))
    return ObservationModel({**EDGES, "lateral": np.linspace(-0.15, 0.15, 8), "depth": [-0.08, -0.03, 0.03, 0.08]},
                            np.full(N_CELLS, 20), np.tile(mean, (N_CELLS, 1)), cov, meta={"seed": seed})


def test_kind_models_route_by_kind_and_survive_save_load(tmp_path):
    obj = _constant_model([0.001, 0.0], 0.002)
    cont = _constant_model([-0.004, 0.002], 0.003, seed=1)
    assert obj.for_kind(KIND_CONTAINER) is obj               # no sub-model: one model serves both
    obj.with_kind_model(KIND_CONTAINER, cont)
    assert obj.for_kind(KIND_OBJECT) is obj and obj.for_kind(KIND_CONTAINER) is cont
    loaded = ObservationModel.load(obj.save(tmp_path / "om.json"))
    np.testing.assert_array_equal(loaded.for_kind(KIND_CONTAINER).means, cont.means)
    np.testing.assert_array_equal(loaded.for_kind(KIND_OBJECT).means, obj.means)
    assert loaded.for_kind(KIND_CONTAINER).meta["seed"] == 1
    with pytest.raises(ValueError, match="sub-models of its own"):
        cont.with_kind_model(KIND_CONTAINER, loaded)
    with pytest.raises(ValueError, match="objects use the model itself"):
        obj.with_kind_model(KIND_OBJECT, cont)
    data = json.loads((tmp_path / "om.json").read_text())
    data["kind_models"]["box"] = data["kind_models"]["container"]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="unknown kind_models"):
        ObservationModel.load(tmp_path / "bad.json")


def test_per_kind_puts_each_kinds_result_back_in_row_order():
    obj = _constant_model([0.001, 0.0], 0.002).with_kind_model(KIND_CONTAINER, _constant_model([0.0, 0.005], 0.004))
    kinds = np.array([1, 0, 1, 0, 0])
    loc = np.column_stack([np.linspace(0.25, 0.40, 5), np.zeros(5)])
    mu, cov = per_kind(obj, kinds, lambda m, i: m.error_mean_cov(CAMERA, FIX, loc[i]), 2)
    mo, co = obj.error_mean_cov(CAMERA, FIX, loc)
    mc, cc = obj.for_kind(KIND_CONTAINER).error_mean_cov(CAMERA, FIX, loc)
    for r, k in enumerate(kinds):
        np.testing.assert_array_equal(mu[r], (mc if k else mo)[r])
        np.testing.assert_array_equal(cov[r], (cc if k else co)[r])
    # one model for every row: a single call over all rows
    calls = []
    per_kind(obj, np.zeros(5), lambda m, i: calls.append(i) or m.error_mean_cov(CAMERA, FIX, loc[i]), 2)
    assert calls == [slice(None)]
    assert [len(r) for _, r in kind_groups(_constant_model([0, 0], 0.002), kinds)] == [5]


@pytest.mark.parametrize("k", [1.0, 2.5])
def test_error_mean_cov_cells_is_error_mean_cov_bit_for_bit(model, k):
    # the imagined observations of eq. 3 take every particle's Gaussian from these
    # per-cell tables; a trial's digest needs the very numbers error_mean_cov gives
    box = _constant_model([0.0, 0.004], 0.003, seed=1)
    box.edges["lateral"] = box.edges["lateral"] * 0.5             # other bins than the objects'
    two = ObservationModel.from_dict(model.to_dict()).with_kind_model(KIND_CONTAINER, box)
    # the same relative bins as the objects' but other oculomotor ones (as the shipped
    # models): one relative-cell pass serves both kinds
    same_rel = _constant_model([0.0, 0.004], 0.003, seed=1)
    same_rel.edges["lateral"], same_rel.edges["depth"] = model.edges["lateral"].copy(), model.edges["depth"].copy()
    same_rel.edges["azimuth"] = model.edges["azimuth"] + 0.05
    two_same = ObservationModel.from_dict(model.to_dict()).with_kind_model(KIND_CONTAINER, same_rel)
    rng = np.random.default_rng(4)
    r, n = 7, 60
    cam = CAMERA + rng.uniform(-0.02, 0.02, (r, 3))
    fix = np.column_stack([rng.uniform(0.2, 0.5, r), rng.uniform(-0.4, 0.4, r), np.zeros(r)])
    loc = fix[:, None, :2] + rng.uniform(-0.2, 0.2, (r, n, 2))
    kinds = np.array([KIND_OBJECT, KIND_CONTAINER, KIND_OBJECT, KIND_OBJECT, KIND_CONTAINER, KIND_OBJECT,
                      KIND_CONTAINER])
    for m, kk in ((model, None), (two, kinds), (two_same, kinds), (two_same, kinds)):
        rel, table = m.error_mean_cov_cells(cam, fix, loc, k, kinds=kk)
        assert rel.shape == (r, n) and table.shape == (r, 5, 45)
        for i in range(r):
            mi = m if kk is None else m.for_kind(kk[i])
            mu, cov = mi.error_mean_cov(cam[i, None], fix[i, None], loc[i], k)
            got = table[i][:, rel[i]]
            assert np.array_equal(got[0], mu[:, 0]) and np.array_equal(got[1], mu[:, 1])
            assert np.array_equal(got[2], cov[:, 0, 0]) and np.array_equal(got[3], cov[:, 0, 1])
            assert np.array_equal(got[4], cov[:, 1, 1])
            np.testing.assert_array_equal(rel[i], mi._locate(cam[i, None], fix[i, None], loc[i])[0] % 45)


def test_bin_many_is_bin():
    from gaze_common.observation_model import _bin, _bin_many
    edges = np.array([-0.15, -0.10, -0.06, -0.02, 0.02, 0.06, 0.10, 0.15])
    v = np.concatenate([np.random.default_rng(5).uniform(-0.3, 0.3, 5003), edges, np.nextafter(edges, -1.0),
                        [np.nan, np.inf, -np.inf]]).reshape(-1, 9)
    assert np.array_equal(_bin_many(v, edges), _bin(v, edges))
