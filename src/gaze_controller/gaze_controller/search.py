"""Field-of-view footprint and the systematic table search (paper Sec. 3), ROS-free.

The paper: "every time the visual memory is empty the robot performs a systematic
search for objects across the table" and calls it a heuristic. Here the search is a
boustrophedon raster of fixation points on the table plane: rows at constant depth
x (nearest row first), each row swept across y, alternating direction (right to left,
then left to right, ...), so consecutive fixations are neighbours. The spacing comes
from the FoV footprint measured at the table centre (its extent along x and along y,
times ``1 - overlap``); the raster is then checked against the visibility predicate on
a dense grid of the table (edges included) and refined (one more row and column at a
time) until every grid point lies in some fixation's footprint; as a last resort the
uncovered points themselves become fixations, so coverage of the grid is guaranteed.
The traversal ping-pongs over the raster (0..F-1, F-2..0, ...) and keeps its place
between searches.

Visibility model (:func:`fov_mask`): an ideal pinhole with a rectangular image and
no roll: the optical axis points from the camera to the fixation point; the image's
horizontal axis is parallel to the table (perpendicular to the axis and to z). A
point is in view iff it is in front of the camera and its horizontal and vertical
angles off the axis are within half of ``fov_h`` and half of ``fov_v`` (the paper's
FoV angles are the complete FoV, e.g. 60 x 40 deg). The camera position is taken as
fixed (the eye's displacement when the head turns is small against the viewing
distance); callers that know it per fixation can build their own predicate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

InView = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _optical_frame(camera_xyz, fixation_xyz):
    """Camera position, optical axis, left and up unit vectors (Python floats) for a fixation."""
    cx, cy, cz = (float(v) for v in np.asarray(camera_xyz, dtype=float).reshape(3))
    fx, fy, fz = (float(v) for v in np.asarray(fixation_xyz, dtype=float).reshape(3))
    fx, fy, fz = fx - cx, fy - cy, fz - cz
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / n, fy / n, fz / n                  # optical axis
    n = math.hypot(fx, fy)
    lx, ly = (-fy / n, fx / n) if n > 1e-9 else (0.0, 1.0)   # left = z x axis, no roll
    ux, uy, uz = -fz * ly, fz * lx, fx * ly - fy * lx        # up = axis x left
    return (cx, cy, cz), (fx, fy, fz), (lx, ly), (ux, uy, uz)


def _in_frustum(frame, points_xyz, fov_h_deg, fov_v_deg) -> np.ndarray:
    """Points (..., N, 3) against one frame, or against (P, 1)-shaped frame components."""
    (cx, cy, cz), (fx, fy, fz), (lx, ly), (ux, uy, uz) = frame
    p = np.asarray(points_xyz, dtype=float)
    dx, dy, dz = p[..., 0] - cx, p[..., 1] - cy, p[..., 2] - cz
    xc = dx * fx + dy * fy + dz * fz
    yc = dx * lx + dy * ly
    zc = dx * ux + dy * uy + dz * uz
    th = math.tan(math.radians(fov_h_deg) / 2.0)
    tv = math.tan(math.radians(fov_v_deg) / 2.0)
    return (xc > 0.0) & (np.abs(yc) <= xc * th) & (np.abs(zc) <= xc * tv)


def fov_mask(camera_xyz, fixation_xyz, points_xyz, fov_h_deg: float,
             fov_v_deg: float) -> np.ndarray:
    """(N,) bool: points inside the rectangular pinhole FoV looking at the fixation."""
    return _in_frustum(_optical_frame(camera_xyz, fixation_xyz),
                       np.asarray(points_xyz, dtype=float).reshape(-1, 3), fov_h_deg, fov_v_deg)


def fov_mask_many(camera_xyz, fixations_xyz, points_xyz, fov_h_deg: float,
                  fov_v_deg: float) -> np.ndarray:
    """(P, N) bool: row p is :func:`fov_mask` for fixation p, element for element the
    same arithmetic (each frame as fov_mask computes it, the points in one pass)."""
    fix = np.asarray(fixations_xyz, dtype=float).reshape(-1, 3)
    if not len(fix):
        return np.zeros((0, np.asarray(points_xyz).reshape(-1, 3).shape[0]), dtype=bool)
    return _in_frustum(_optical_frames(camera_xyz, fix),
                       np.asarray(points_xyz, dtype=float).reshape(1, -1, 3), fov_h_deg, fov_v_deg)


def _optical_frames(camera_xyz, fixations_xyz) -> tuple:
    """:func:`_optical_frame` of P fixations (P, 3) as (P, 1) columns, element for element
    its arithmetic (the same operations in the same order; its ``math.hypot`` too, which
    rounds differently from ``np.hypot``), in a few array operations instead of a Python
    loop per fixation."""
    c = np.asarray(camera_xyz, dtype=float).reshape(3)
    d = fixations_xyz - c                                   # (P, 3)
    fx, fy, fz = d[:, 0:1], d[:, 1:2], d[:, 2:3]
    n = np.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / n, fy / n, fz / n                     # optical axis
    h = np.array([math.hypot(a, b) for a, b in zip(fx[:, 0].tolist(), fy[:, 0].tolist())])[:, None]
    ok = h > 1e-9
    safe = np.where(ok, h, 1.0)
    lx = np.where(ok, -fy / safe, 0.0)                      # left = z x axis, no roll
    ly = np.where(ok, fx / safe, 1.0)
    ux, uy, uz = -fz * ly, fz * lx, fx * ly - fy * lx       # up = axis x left
    cx, cy, cz = (float(v) for v in c)
    return (cx, cy, cz), (fx, fy, fz), (lx, ly), (ux, uy, uz)


def make_in_view(camera_xyz, fov_h_deg: float = 60.0, fov_v_deg: float = 40.0,
                 table_z: float = 0.0) -> InView:
    """Predicate ``in_view(fixation_xyz, points_xy) -> (N,) bool`` on the table plane;
    its ``many(fixations_xyz, points_xy) -> (P, N)`` does every fixation at once."""
    cam = np.asarray(camera_xyz, dtype=float).reshape(3).copy()

    def in_view(fixation_xyz, points_xy) -> np.ndarray:
        xy = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        pts = np.column_stack([xy, np.full(xy.shape[0], table_z)])
        return fov_mask(cam, fixation_xyz, pts, fov_h_deg, fov_v_deg)

    def many(fixations_xyz, points_xy) -> np.ndarray:
        """(P, N) bool: ``in_view`` of every point from every fixation, in one pass."""
        xy = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        pts = np.column_stack([xy, np.full(xy.shape[0], table_z)])
        return fov_mask_many(cam, fixations_xyz, pts, fov_h_deg, fov_v_deg)

    in_view.many = many
    in_view.camera_xyz = cam
    in_view.fov_deg = (fov_h_deg, fov_v_deg)
    return in_view


@dataclass(frozen=True)
class TableGeometry:
    """Table top: centre (x, y) in the robot frame, size (along x, along y), height z."""

    centre_xy: tuple
    size_xy: tuple
    z: float = 0.0

    @property
    def bounds(self):
        """((x_min, x_max), (y_min, y_max))."""
        (cx, cy), (sx, sy) = self.centre_xy, self.size_xy
        return (cx - sx / 2, cx + sx / 2), (cy - sy / 2, cy + sy / 2)

    def grid(self, spacing: float) -> np.ndarray:
        """(G, 2) grid over the table top, edges included."""
        (x0, x1), (y0, y1) = self.bounds
        xs = np.linspace(x0, x1, max(2, int(math.ceil((x1 - x0) / spacing)) + 1))
        ys = np.linspace(y0, y1, max(2, int(math.ceil((y1 - y0) / spacing)) + 1))
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        return np.column_stack([gx.ravel(), gy.ravel()])


def _extent(in_view: InView, fix3, axis: int, reach: float = 2.0,
            step: float = 0.005) -> float:
    """Length of the visible interval through the fixation along x (0) or y (1)."""
    t = np.arange(-reach, reach + step / 2, step)
    pts = np.tile(np.asarray(fix3[:2], dtype=float), (t.size, 1))
    pts[:, axis] += t
    vis = in_view(fix3, pts)
    i0 = t.size // 2
    if not vis[i0]:
        return step
    lo, hi = i0, i0
    while lo > 0 and vis[lo - 1]:
        lo -= 1
    while hi < t.size - 1 and vis[hi + 1]:
        hi += 1
    return max(step, (hi - lo) * step)


class TableSearch:
    """Boustrophedon raster of fixations covering the table (see module doc)."""

    def __init__(self, table: TableGeometry, in_view: InView, overlap: float = 0.1,
                 check_spacing: float = 0.01, max_refinements: int = 12):
        if not 0.0 <= overlap < 1.0:
            raise ValueError("overlap must be in [0, 1)")
        self.table = table
        self.in_view = in_view
        self.overlap = overlap
        self.check_spacing = check_spacing
        self.fixations = self._build(max_refinements)
        self._pos = 0
        self._dir = 1

    def _raster(self, nx: int, ny: int) -> np.ndarray:
        (x0, x1), (y0, y1) = self.table.bounds
        xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
        ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
        rows = [[(x, y) for y in (ys if i % 2 == 0 else ys[::-1])]
                for i, x in enumerate(xs)]
        xy = np.array([p for row in rows for p in row])
        return np.column_stack([xy, np.full(len(xy), self.table.z)])

    def uncovered(self, points_xy, fixations: Optional[np.ndarray] = None) -> np.ndarray:
        """(N,) bool: points that no fixation's footprint contains."""
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        seen = np.zeros(len(pts), dtype=bool)
        for f in (self.fixations if fixations is None else fixations):
            seen |= self.in_view(f, pts)
        return ~seen

    def _build(self, max_refinements: int) -> np.ndarray:
        centre = np.array([*self.table.centre_xy, self.table.z], dtype=float)
        ex = _extent(self.in_view, centre, 0)
        ey = _extent(self.in_view, centre, 1)
        sx, sy = self.table.size_xy
        nx = max(1, int(math.ceil(sx / ((1.0 - self.overlap) * ex))))
        ny = max(1, int(math.ceil(sy / ((1.0 - self.overlap) * ey))))
        grid = self.table.grid(self.check_spacing)
        for _ in range(max_refinements):
            fix = self._raster(nx, ny)
            if not self.uncovered(grid, fix).any():
                return fix
            nx, ny = nx + 1, ny + 1
        fix = list(self._raster(nx, ny))           # last resort: greedy cover
        left = grid[self.uncovered(grid, np.array(fix))]
        while len(left):
            f = np.array([*left[0], self.table.z])
            fix.append(f)
            left = left[~self.in_view(f, left)]
        return np.array(fix)

    def reset(self) -> None:
        """Restart the raster from its first fixation."""
        self._pos, self._dir = 0, 1

    def next_fixation(self) -> np.ndarray:
        """(3,) next search fixation (ping-pong over the raster)."""
        f = self.fixations[self._pos].copy()
        n = len(self.fixations)
        if n > 1:
            if not 0 <= self._pos + self._dir < n:
                self._dir = -self._dir
            self._pos += self._dir
        return f
