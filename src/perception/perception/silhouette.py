"""The completion of partial views: a known outline fitted to the visible part of an entity.

A centroid ignores what it cannot see: a region cut by the image border, hidden by the
hand's object or by a nearer entity pulls it toward the visible part, by up to the
entity's radius (bench/partial_views_bench.py). The fit finds the table-plane position
whose whole silhouette explains the visible part best, and that silhouette's centroid is
what a full view would have measured.
"""
from __future__ import annotations

import cv2
import numpy as np

from .lens import Intrinsics, project_points

#: coarse-to-fine grid search of the silhouette fit: (half-width m, points per axis)
FIT_LEVELS = ((0.02, 5), (0.005, 5), (0.00125, 5))


def fit_silhouette(visible, unknown, offsets, xy0, plane_z, intr: Intrinsics, cam_pos, cam_rot,
                   levels=None):
    """Complete a partial view: the table-plane position whose projected silhouette best
    explains it, and that whole silhouette's image centroid (u, v).

    ``visible`` (H, W) bool: the entity's pixels; ``unknown`` (H, W) bool: pixels that
    may hide it (nearer entities); every other pixel of the image is known not to show
    it, and nothing is known outside the image. The silhouette of a convex solid is the
    convex hull of its projected outline points ``offsets`` (M, 3, relative to
    (x, y, plane_z)); the fit minimises the pixels it gets wrong, |S and not V and not U|
    + |V and not S|, by a coarse-to-fine grid search around ``xy0``. A centroid ignores
    what it cannot see: a cut or hidden part pulls it toward the visible part, by up to
    the entity's radius (bench/partial_views_bench.py). The completed centroid is what a
    full view would have measured, so the observation model (calibrated on full-view
    centroids, with their bias) applies to it as to a full view.
    """
    h, w = visible.shape
    rows, cols = np.nonzero(visible | unknown)
    v0, v1, u0, u1 = fit_window((rows.min(), rows.max() + 1, cols.min(), cols.max() + 1), h, w)
    return fit_silhouette_window(visible[v0:v1, u0:u1], unknown[v0:v1, u0:u1], (u0, v0), offsets, xy0,
                                 plane_z, intr, cam_pos, cam_rot, levels)


def fit_window(bbox, h: int, w: int) -> tuple:
    """The image window ``(v0, v1, u0, u1)`` a fit looks at: the bounding box ``(v0, v1,
    u0, u1)`` (end exclusive) of the pixels that show or may hide the entity, padded by
    12 px and a quarter of its larger side (room for the silhouette to move), clipped to
    the image (``h`` x ``w``)."""
    v0, v1, u0, u1 = bbox
    pad = 12 + int(0.25 * max(v1 - v0, u1 - u0))
    return max(v0 - pad, 0), min(v1 + pad, h), max(u0 - pad, 0), min(u1 + pad, w)


def fit_silhouette_window(vis, unknown, origin, offsets, xy0, plane_z, intr: Intrinsics, cam_pos, cam_rot,
                          levels=None):
    """``fit_silhouette`` on its window (``fit_window``): ``vis`` and ``unknown`` the
    window's (h, w) bool pixels, ``origin`` (u0, v0) its top-left pixel in the image.
    What the caller that knows the regions' extents calls (estimate.measure), sparing
    the whole-image masks and their search."""
    u0, v0 = origin
    n_vis = int(vis.sum())
    # cost = n_vis + sum over the silhouette of (+1 known background, -1 visible, 0 unknown)
    weight = np.where(vis, -1.0, np.where(unknown, 0.0, 1.0)).astype(np.float32).ravel()
    canvas = np.zeros(vis.shape, np.float32)
    flat = canvas.ravel()
    offsets = np.asarray(offsets, dtype=float)
    best = np.asarray(xy0, dtype=float)
    for half, n in levels or FIT_LEVELS:
        grid = np.linspace(-half, half, n)
        cand = best + np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, 2)
        pts = np.concatenate([cand[:, None, :] + offsets[None, :, :2],
                              np.broadcast_to(plane_z + offsets[None, :, 2:], (len(cand), len(offsets), 1))],
                             axis=-1)
        uv, z = project_points(pts.reshape(-1, 3), intr, cam_pos, cam_rot)
        uv = uv.reshape(len(cand), len(offsets), 2) - [u0, v0]
        front = (z.reshape(len(cand), -1) > 0).all(axis=1)
        cost = np.full(len(cand), np.inf)
        fixed = np.round(uv * 16).astype(np.int32)      # 4 fractional bits (shift=4)
        for i in np.flatnonzero(front):
            canvas.fill(0.0)
            cv2.fillConvexPoly(canvas, cv2.convexHull(fixed[i]), 1.0, lineType=cv2.LINE_8, shift=4)
            cost[i] = n_vis + float(flat @ weight)
        if np.isfinite(cost).any():
            best = cand[int(np.argmin(cost))]
    pts = np.column_stack([best + offsets[:, :2], plane_z + offsets[:, 2]])
    hull = cv2.convexHull(project_points(pts, intr, cam_pos, cam_rot)[0].astype(np.float32))
    m = cv2.moments(hull)
    centroid = (np.array([m["m10"], m["m01"]]) / m["m00"] if m["m00"] > 0
                else project_points([[best[0], best[1], plane_z]], intr, cam_pos, cam_rot)[0][0])
    return best, centroid
