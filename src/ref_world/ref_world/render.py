"""The reference world's camera: the scene's shapes projected with OpenCV, no renderer.

Every shape is a set of planar convex faces (``box_faces``, ``cylinder_faces``: a
cylinder as a prism of ``sides`` facets). A face is culled when it turns its back to the
camera, clipped to the near plane, projected through the pinhole intrinsics (those of
``perception.lens.intrinsics_from_fov``: u right, v down, pixel centres at integer
coordinates) and filled with ``cv2.fillConvexPoly``; each filled pixel takes the depth
where its ray meets the face's plane, and a z-buffer keeps the nearest face. So an
object behind a container's wall loses the pixels the wall hides, as in gaze_sim's
ER_TINY_RENDERER image, and the perception package reads the result unchanged:

- ``rgb`` (H, W, 3) uint8: the face's colour times a Lambert shade (0.55 + 0.45 n.l,
  never below the value and saturation the colour segmenter's palette asks for), white
  where nothing is;
- ``labels`` (H, W) int32: the face's label code (perception.labels: entity id and kind),
  0 for the table and the background;
- ``depth`` (H, W) float32: the OpenGL depth buffer pybullet returns (nonlinear in the
  distance z along the optical axis, ``far (1 - near / z) / (far - near)``; 1 where
  nothing is): nearer is smaller, as perception's occlusion flags read it;
- ``table`` (H, W) bool: the table's pixels.

The image is an ideal pinhole view, as gaze_sim's; perception applies the lens
distortion (``lens_k1``) to the measured centroids. ROS-free: numpy and OpenCV.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.lens import Intrinsics, intrinsics_from_fov

#: the colours the perception package's palette expects (perception.colour.Palette: red
#: objects, blue containers), and the table's wood, which no class takes
OBJECT_RGB = (0.85, 0.15, 0.10)
CONTAINER_RGB = (0.15, 0.35, 0.85)
TABLE_RGB = (0.72, 0.56, 0.38)
BACKGROUND = (255, 255, 255)
LIGHT = np.array([-0.3, 0.2, 1.0]) / np.linalg.norm([-0.3, 0.2, 1.0])
_SHIFT = 4                      # fillConvexPoly's fractional bits: vertices to 1/16 px


@dataclass(frozen=True)
class Face:
    """A planar convex polygon: ``points`` (N, 3) in order around it, ``normal`` (3,)
    pointing out of its solid, its colour (0-1), its label code (0: none) and whether it
    is the table's."""

    points: np.ndarray
    normal: np.ndarray
    colour: tuple
    code: int = 0
    table: bool = False


def box_faces(centre, half, colour, code=0, table=False) -> list:
    """The six faces of an axis-aligned box of half extents ``half`` about ``centre``."""
    c, h = np.asarray(centre, dtype=float), np.asarray(half, dtype=float)
    faces = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            pts = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = c.copy()
                p[axis] += sign * h[axis]
                p[u] += du * h[u]
                p[v] += dv * h[v]
                pts.append(p)
            faces.append(Face(np.array(pts), n, colour, code, table))
    return faces


def cylinder_faces(centre, radius, height, colour, code=0, sides=24) -> list:
    """An upright cylinder about ``centre`` (its mid-height) as a prism: ``sides`` facets
    (their vertices on the circle, so the silhouette is inscribed in the true one), the top
    and bottom caps."""
    c = np.asarray(centre, dtype=float)
    a = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(sides)])
    top, bottom = c + ring + [0, 0, height / 2], c + ring - [0, 0, height / 2]
    faces = [Face(top, np.array([0.0, 0.0, 1.0]), colour, code),
             Face(bottom[::-1], np.array([0.0, 0.0, -1.0]), colour, code)]
    mid = a + np.pi / sides
    for i in range(sides):
        j = (i + 1) % sides
        n = np.array([np.cos(mid[i]), np.sin(mid[i]), 0.0])
        faces.append(Face(np.array([bottom[i], bottom[j], top[j], top[i]]), n, colour, code))
    return faces


def clip_near(points: np.ndarray, near: float) -> np.ndarray:
    """The part of a convex polygon (camera frame, (N, 3)) at z >= ``near``
    (Sutherland-Hodgman on one plane)."""
    out = []
    n = len(points)
    for i in range(n):
        p, q = points[i], points[(i + 1) % n]
        pin, qin = p[2] >= near, q[2] >= near
        if pin:
            out.append(p)
        if pin != qin:
            s = (near - p[2]) / (q[2] - p[2])
            out.append(p + s * (q - p))
    return np.array(out).reshape(-1, 3)


class ShapeCamera:
    """A pinhole camera of ``hfov`` x ``vfov`` (rad) and ``width`` x ``height`` px that draws
    faces (module docstring)."""

    def __init__(self, hfov: float, vfov: float, width: int = 320, height: int = 240,
                 near: float = 0.01, far: float = 3.0):
        if not (0.0 < hfov < np.pi and 0.0 < vfov < np.pi):
            raise ValueError("field of view angles must be in (0, pi) rad")
        if width < 8 or height < 8:
            raise ValueError("image too small")
        self.hfov, self.vfov = float(hfov), float(vfov)
        self.width, self.height = int(width), int(height)
        self.near, self.far = float(near), float(far)
        self.intrinsics: Intrinsics = intrinsics_from_fov(self.hfov, self.vfov, self.width, self.height)
        i = self.intrinsics
        vv, uu = np.mgrid[0:self.height, 0:self.width].astype(float)
        # each pixel's ray in the camera frame, scaled to z = 1: a face's depth along the
        # optical axis at a pixel is then d / (n . ray)
        self._rays = np.dstack([(uu - i.cx) / i.fx, (vv - i.cy) / i.fy, np.ones_like(uu)])

    def render(self, faces, cam_pos, cam_rot):
        """``(rgb, labels, depth, table)`` of ``faces`` seen from ``cam_pos`` with
        ``cam_rot`` (columns: the camera's x right, y down, z optical axis in ``base``)."""
        h, w, i = self.height, self.width, self.intrinsics
        rgb = np.empty((h, w, 3), np.uint8)
        rgb[:] = BACKGROUND
        labels = np.zeros((h, w), np.int32)
        table = np.zeros((h, w), bool)
        zbuf = np.full((h, w), np.inf)
        rot = np.asarray(cam_rot, dtype=float)
        pos = np.asarray(cam_pos, dtype=float)
        for f in faces:
            n_cam = rot.T @ f.normal
            pts = (f.points - pos) @ rot
            d = float(n_cam @ pts[0])
            if d >= 0.0:
                continue                      # the face turns its back to the camera
            poly = clip_near(pts, self.near)
            if len(poly) < 3:
                continue
            uv = np.column_stack([i.fx * poly[:, 0] / poly[:, 2] + i.cx, i.fy * poly[:, 1] / poly[:, 2] + i.cy])
            u0, v0 = max(0, int(np.floor(uv[:, 0].min()))), max(0, int(np.floor(uv[:, 1].min())))
            u1, v1 = min(w - 1, int(np.ceil(uv[:, 0].max()))), min(h - 1, int(np.ceil(uv[:, 1].max())))
            if u1 < u0 or v1 < v0:
                continue                      # outside the image
            mask = np.zeros((v1 - v0 + 1, u1 - u0 + 1), np.uint8)
            fixed = np.round((uv - (u0, v0)) * (1 << _SHIFT)).astype(np.int32)
            cv2.fillConvexPoly(mask, fixed, 1, lineType=cv2.LINE_8, shift=_SHIFT)
            inside = mask.astype(bool)
            if not inside.any():
                continue
            vs, us = np.nonzero(inside)
            vs += v0
            us += u0
            with np.errstate(divide="ignore", invalid="ignore"):
                z = d / (self._rays[vs, us] @ n_cam)
            win = np.isfinite(z) & (z >= self.near) & (z < zbuf[vs, us])
            if not win.any():
                continue
            vs, us = vs[win], us[win]
            zbuf[vs, us] = z[win]
            shade = 0.55 + 0.45 * max(0.0, float(f.normal @ LIGHT))
            rgb[vs, us] = np.clip(np.asarray(f.colour) * shade * 255.0, 0, 255).astype(np.uint8)
            labels[vs, us] = f.code
            table[vs, us] = f.table
        depth = np.ones((h, w), np.float32)
        hit = np.isfinite(zbuf)
        depth[hit] = (self.far * (1.0 - self.near / zbuf[hit]) / (self.far - self.near)).astype(np.float32)
        return rgb, labels, depth, table
