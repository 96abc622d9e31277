"""The eye camera's geometry: pinhole intrinsics, radial lens distortion, rays cast onto a plane.

Pixel convention (OpenCV): u to the right, v down, pixel centres at integer
coordinates, so ``cx = (W - 1) / 2``; camera frame x right, y down, z along the optical
axis (the frame of the iCub's ``r_eye`` link). The camera pose is ``(cam_pos (3,),
cam_rot (3, 3))`` in the robot frame ``base``, the rotation's columns the camera axes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def as_tuple(self) -> tuple:
        return (self.fx, self.fy, self.cx, self.cy)


def intrinsics_from_fov(hfov: float, vfov: float, width: int, height: int) -> Intrinsics:
    """Pinhole intrinsics of a pybullet projection with aspect tan(hfov/2)/tan(vfov/2).

    With that aspect the image spans exactly hfov x vfov whatever its pixel size, so
    pixels are square only when width/height equals the aspect.
    """
    return Intrinsics(width, height, fx=width / (2.0 * np.tan(hfov / 2.0)),
                      fy=height / (2.0 * np.tan(vfov / 2.0)),
                      cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)


def fov_of(intr: Intrinsics) -> tuple[float, float]:
    """(horizontal, vertical) field of view (rad) of intrinsics made by intrinsics_from_fov."""
    return (2.0 * float(np.arctan(intr.width / (2.0 * intr.fx))),
            2.0 * float(np.arctan(intr.height / (2.0 * intr.fy))))


def pixel_rays_to_plane(pixels_uv, intr: Intrinsics, cam_pos, cam_rot, plane_z):
    """Intersect the rays through pixels (N, 2) with horizontal planes z = plane_z.

    ``plane_z`` is a scalar or (N,). Returns (N, 3) points and an (N,) bool mask that is
    False where the ray is parallel to the plane or meets it behind the camera.
    """
    uv = np.atleast_2d(np.asarray(pixels_uv, dtype=float))
    d_cam = np.column_stack([(uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy,
                             np.ones(len(uv))])
    d = d_cam @ np.asarray(cam_rot, dtype=float).T
    o = np.asarray(cam_pos, dtype=float)
    plane_z = np.broadcast_to(np.asarray(plane_z, dtype=float), (len(uv),))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (plane_z - o[2]) / d[:, 2]
    ok = np.isfinite(s) & (s > 0.0)
    pts = o + np.where(ok, s, np.nan)[:, None] * d
    return pts, ok


def distort_pixels(pixels_uv, intr: Intrinsics, k1: float):
    """Apply radial distortion x_d = x (1 + k1 r^2) in normalised image coordinates."""
    uv = np.atleast_2d(np.asarray(pixels_uv, dtype=float))
    if k1 == 0.0:
        return uv.copy()
    xn = (uv[:, 0] - intr.cx) / intr.fx
    yn = (uv[:, 1] - intr.cy) / intr.fy
    f = 1.0 + k1 * (xn * xn + yn * yn)
    return np.column_stack([xn * f * intr.fx + intr.cx, yn * f * intr.fy + intr.cy])


def undistort_pixels(pixels_uv, intr: Intrinsics, k1: float, iterations: int = 20):
    """The inverse of ``distort_pixels``: x = x_d / (1 + k1 r(x)^2) by fixed-point
    iteration (it contracts for |k1| r^2 well under 1, the eye camera's field)."""
    uv = np.atleast_2d(np.asarray(pixels_uv, dtype=float))
    if k1 == 0.0:
        return uv.copy()
    xd = (uv[:, 0] - intr.cx) / intr.fx
    yd = (uv[:, 1] - intr.cy) / intr.fy
    xn, yn = xd.copy(), yd.copy()
    for _ in range(iterations):
        f = 1.0 + k1 * (xn * xn + yn * yn)
        xn, yn = xd / f, yd / f
    return np.column_stack([xn * intr.fx + intr.cx, yn * intr.fy + intr.cy])


def project_points(points_xyz, intr: Intrinsics, cam_pos, cam_rot):
    """Pixel coordinates (N, 2) and depths (N,) of world points (inverse of the above)."""
    p = (np.atleast_2d(np.asarray(points_xyz, dtype=float)) - np.asarray(cam_pos)) @ np.asarray(cam_rot)
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack([intr.fx * p[:, 0] / z + intr.cx, intr.fy * p[:, 1] / z + intr.cy])
    return uv, z


def rotation_of_quaternion(q) -> np.ndarray:
    """The rotation matrix (3, 3) of a quaternion (x, y, z, w), by Bullet's own arithmetic
    (btMatrix3x3::setRotation, operation for operation): the simulator's camera rotation is
    pybullet's matrix of the eye link's quaternion, so a pose sent as a quaternion gives
    the perception node the very matrix, bit for bit (tests/unit/test_perception_core.py)."""
    x, y, z, w = (float(v) for v in q)
    d = x * x + y * y + z * z + w * w
    s = 2.0 / d
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return np.array([[1.0 - (yy + zz), xy - wz, xz + wy],
                     [xy + wz, 1.0 - (xx + zz), yz - wx],
                     [xz - wy, yz + wx, 1.0 - (xx + yy)]])
