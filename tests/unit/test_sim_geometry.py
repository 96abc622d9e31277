"""Pure-numpy parts of gaze_sim: pixel rays, lens distortion, extra noise, min-jerk."""
import numpy as np
import pytest

from gaze_sim.camera import (
    Intrinsics,
    distort_pixels,
    extra_noise,
    intrinsics_from_fov,
    pixel_rays_to_plane,
    project_points,
)
from gaze_sim.trajectories import MinJerkSegment, min_jerk, min_jerk_profile

# camera 1 m above the origin looking straight down; image x = -y_world, image y = -x_world
DOWN = np.column_stack([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
INTR = Intrinsics(width=101, height=81, fx=100.0, fy=80.0, cx=50.0, cy=40.0)


def test_ray_plane_synthetic_numbers():
    pts, ok = pixel_rays_to_plane([[50.0, 40.0], [100.0, 40.0], [50.0, 0.0]], INTR,
                                  [0.0, 0.0, 1.0], DOWN, 0.0)
    assert ok.all()
    # centre pixel hits below the camera; 50 px right = 0.5 normalised -> 0.5 m to -y;
    # 40 px up = -0.5 normalised in y -> +0.5 m in x
    np.testing.assert_allclose(pts, [[0, 0, 0], [0, -0.5, 0], [0.5, 0, 0]], atol=1e-12)
    # a plane 0.4 m up is met at 0.6 of the way
    pts, _ = pixel_rays_to_plane([[100.0, 40.0]], INTR, [0.0, 0.0, 1.0], DOWN, 0.4)
    np.testing.assert_allclose(pts, [[0, -0.3, 0.4]], atol=1e-12)


def test_ray_plane_rejects_parallel_and_behind():
    level = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # looking along +x
    pts, ok = pixel_rays_to_plane([[50.0, 40.0], [50.0, 0.0]], INTR, [0, 0, 1.0], level, 0.0)
    assert not ok[0] and np.isnan(pts[0]).all()          # parallel to the plane
    assert not ok[1]                                     # points upward: plane behind
    _, ok = pixel_rays_to_plane([[50.0, 40.0]], INTR, [0, 0, -1.0], DOWN, 0.0)
    assert not ok[0]                                     # plane above a downward camera


def test_ray_plane_inverts_projection():
    rng = np.random.default_rng(0)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot *= np.sign(np.linalg.det(rot))
    cam = np.array([0.1, -0.2, 0.5])
    pts = cam + rot @ np.array([0, 0, 1.0]) * 0.4 + rng.normal(scale=0.05, size=(50, 3))
    uv, depth = project_points(pts, INTR, cam, rot)
    back, ok = pixel_rays_to_plane(uv, INTR, cam, rot, pts[:, 2])
    assert ok[depth > 0].all()
    np.testing.assert_allclose(back[depth > 0], pts[depth > 0], atol=1e-9)


def test_intrinsics_follow_fov():
    intr = intrinsics_from_fov(np.radians(60), np.radians(40), 320, 240)
    assert intr.fx == pytest.approx(160 / np.tan(np.radians(30)))      # 277
    assert intr.fy == pytest.approx(120 / np.tan(np.radians(20)))      # 330
    assert (intr.cx, intr.cy) == (159.5, 119.5)


def test_distortion_is_radial_and_zero_at_centre():
    uv = np.array([[50.0, 40.0], [90.0, 40.0], [50.0, 75.0]])
    d = distort_pixels(uv, INTR, -0.4)
    np.testing.assert_allclose(d[0], uv[0])
    assert 50 < d[1, 0] < 90 and d[1, 1] == 40               # pulled toward the centre
    np.testing.assert_allclose(distort_pixels(uv, INTR, 0.0), uv)


class ConstantCellModel:
    """A stand-in observation model with one Gaussian for every cell."""

    def __init__(self, cov):
        self.cov = np.asarray(cov)

    def error_mean_cov(self, camera_xyz, fixation_xyz, locations_xy, k=1.0):
        n = len(locations_xy)
        return np.zeros((n, 2)), np.repeat(self.cov[None] * k * k, n, axis=0)


def test_extra_noise_scales_the_cell_covariance():
    sigma = np.array([[4e-6, 1e-6], [1e-6, 2e-6]])
    est = np.tile([0.3, -0.1], (40000, 1))
    rng = np.random.default_rng(1)
    noisy = extra_noise(ConstantCellModel(sigma), [0, 0, 0.3], [0.3, 0, -0.1], est, 2.0, rng)
    np.testing.assert_allclose(np.cov((noisy - est).T), 3.0 * sigma, rtol=0.05, atol=2e-8)
    assert np.abs((noisy - est).mean(axis=0)).max() < 3e-5
    np.testing.assert_array_equal(extra_noise(ConstantCellModel(sigma), 0, 0, est[:3], 1.0, rng), est[:3])
    np.testing.assert_array_equal(extra_noise(None, 0, 0, est[:3], 2.5, rng), est[:3])


class TwoKindModel(ConstantCellModel):
    """Objects: ``cov``; containers (kind 1): ``container_cov``."""

    def __init__(self, cov, container_cov):
        super().__init__(cov)
        self.container = ConstantCellModel(container_cov)

    def for_kind(self, kind):
        return self.container if kind == 1 else self


def test_extra_noise_uses_each_kinds_covariance():
    small, big = np.eye(2) * 1e-6, np.eye(2) * 9e-6
    est = np.tile([0.3, -0.1], (40000, 1))
    kinds = np.arange(40000) % 2
    noisy = extra_noise(TwoKindModel(small, big), [0, 0, 0.3], [0.3, 0, -0.1], est, 2.0,
                        np.random.default_rng(2), kinds)
    for k, sigma in ((0, small), (1, big)):
        np.testing.assert_allclose(np.cov((noisy - est)[kinds == k].T), 3.0 * sigma, atol=0.06 * 3.0 * sigma.max())


def test_min_jerk_endpoints_and_shape():
    q0, q1 = np.array([0.0, 1.0, -2.0]), np.array([1.0, 1.0, 2.0])
    np.testing.assert_allclose(min_jerk(q0, q1, 2.0, 0.0), q0)
    np.testing.assert_allclose(min_jerk(q0, q1, 2.0, 2.0), q1)
    np.testing.assert_allclose(min_jerk(q0, q1, 2.0, 1.0), (q0 + q1) / 2)     # symmetric profile
    assert min_jerk(q0, q1, 2.0, np.linspace(0, 2, 7)).shape == (7, 3)
    s = min_jerk_profile(np.linspace(0, 1, 101))
    assert np.all(np.diff(s) >= 0)
    seg = MinJerkSegment(q0, q1, t0=5.0, duration=2.0)
    np.testing.assert_allclose(seg.velocity(5.0), 0.0)
    np.testing.assert_allclose(seg.velocity(7.0), 0.0)
    np.testing.assert_allclose(seg.velocity(6.0), 1.875 * (q1 - q0) / 2.0)   # peak 15/8 of mean
    np.testing.assert_allclose(seg.at(6.3), min_jerk(q0, q1, 2.0, 1.3))
    assert seg.done(7.0) and not seg.done(6.9)


def test_silhouette_fit_completes_a_view_cut_in_half():
    """A box seen from above: its silhouette cut by the image border, or half hidden, is
    completed at its true place; the visible part's centroid is pulled toward what is left."""
    from gaze_sim.camera import fit_silhouette
    intr = intrinsics_from_fov(np.radians(60), np.radians(40), 320, 240)
    cam_pos = np.array([0.0, 0.0, 0.5])
    cam_rot = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])   # looking straight down
    h = 0.05
    offsets = np.array([[sx * h, sy * h, dz] for sx in (-1, 1) for sy in (-1, 1) for dz in (-0.015, 0.015)])
    true_xy = np.array([0.031, -0.012])
    corners, _ = project_points(np.column_stack([true_xy + offsets[:, :2], offsets[:, 2]]), intr, cam_pos, cam_rot)
    uu, vv = np.meshgrid(np.arange(320), np.arange(240))
    full = ((uu >= corners[:, 0].min()) & (uu <= corners[:, 0].max())
            & (vv >= corners[:, 1].min()) & (vv <= corners[:, 1].max()))
    u_mid = int(np.median(np.flatnonzero(full.any(axis=0))))
    hidden = full & (uu < u_mid)                       # the left half hidden by something nearer
    for unknown in (hidden, np.zeros_like(full)):
        visible = full & ~hidden
        xy, centroid = fit_silhouette(visible, unknown, offsets, true_xy + [0.015, -0.01], 0.0,
                                      intr, cam_pos, cam_rot)
        if unknown.any():
            assert np.hypot(*(xy - true_xy)) < 0.0025             # within 1.5 px (1.8 mm/px)
            np.testing.assert_allclose(centroid, [np.flatnonzero(full.any(axis=0)).mean(),
                                                  np.flatnonzero(full.any(axis=1)).mean()], atol=1.0)
        else:   # nothing may hide it: the visible half is all there is, and the fit shrinks onto it
            assert np.hypot(*(xy - true_xy)) > 0.01
