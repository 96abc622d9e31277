"""Perception's detection as it was before issue 37's cheaper frame, kept verbatim as
the reference the faster code must reproduce bit for bit (tests/unit/test_perception_fast.py):
``measure`` (estimate.py), ``fit_silhouette`` (silhouette.py), ``relabel`` and ``segment``
(labels.py), docstrings dropped."""
from __future__ import annotations

import cv2
import numpy as np

from perception.estimate import Detection
from perception.labels import ID_MASK, KIND_SHIFT
from perception.lens import Intrinsics, distort_pixels, pixel_rays_to_plane, project_points
from perception.silhouette import FIT_LEVELS


def reference_relabel(values: np.ndarray, keys, codes) -> np.ndarray:
    keys = np.asarray(keys, dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int32)
    if len(keys) == 0:
        return np.zeros(values.shape, np.int32)
    flat = values.ravel().astype(np.int64)
    pos = np.clip(np.searchsorted(keys, flat), 0, len(keys) - 1)
    return np.where(keys[pos] == flat, codes[pos], 0).reshape(values.shape).astype(np.int32)


def reference_segment(label_image: np.ndarray, known=None):
    lab = np.asarray(label_image)
    if known is None:
        codes = np.unique(lab)
        codes = codes[codes > 0]
    else:
        codes = np.asarray(known, dtype=np.int64)
    ids = codes.astype(np.int64) & ID_MASK
    order = np.argsort(ids, kind="stable")
    codes, ids = codes[order].astype(np.int64), ids[order]
    kinds = codes >> KIND_SHIFT
    if len(codes) == 0:
        return np.zeros(lab.shape, np.int32), ids, kinds
    by_code = np.argsort(codes, kind="stable")
    region = reference_relabel(lab, codes[by_code], by_code + 1)     # region r = rank by entity id
    return region, ids, kinds


def reference_fit_silhouette(visible, unknown, offsets, xy0, plane_z, intr: Intrinsics, cam_pos, cam_rot,
                   levels=None):
    h, w = visible.shape
    rows, cols = np.nonzero(visible | unknown)
    v0, v1, u0, u1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    pad = 12 + int(0.25 * max(v1 - v0, u1 - u0))
    v0, u0, v1, u1 = max(v0 - pad, 0), max(u0 - pad, 0), min(v1 + pad, h), min(u1 + pad, w)
    vis = visible[v0:v1, u0:u1]
    n_vis = int(vis.sum())
    # cost = n_vis + sum over the silhouette of (+1 known background, -1 visible, 0 unknown)
    weight = np.where(vis, -1.0, np.where(unknown[v0:v1, u0:u1], 0.0, 1.0)).astype(np.float32).ravel()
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


def reference_measure(regions: np.ndarray, ids, kinds, intr: Intrinsics, cam_pos, cam_rot, plane_z: dict,
            lens_k1: float = 0.0, depth: np.ndarray | None = None, held=(), shapes=None,
            cast_z: float | None = None):
    h, w = regions.shape
    n = len(ids) + 1
    label = np.asarray(regions).ravel().astype(np.int64)
    counts = np.bincount(label, minlength=n)
    vv, uu = np.divmod(np.arange(h * w), w)
    su = np.bincount(label, weights=uu, minlength=n)
    sv = np.bincount(label, weights=vv, minlength=n)
    lab2d = label.reshape(h, w)
    border = np.zeros(n, dtype=bool)
    border[np.concatenate([lab2d[0], lab2d[-1], lab2d[:, 0], lab2d[:, -1]])] = True
    occluded = np.zeros(n, dtype=bool)
    behind = np.zeros(n, dtype=bool)
    hidden_by = np.zeros((n, n), dtype=bool)        # [a, b]: b is nearer than a along their edge
    occ_labels = np.asarray(sorted(held), dtype=np.int64)
    if depth is not None:
        z = np.asarray(depth).reshape(h, w)
        for a, b, za, zb in ((lab2d[:, :-1], lab2d[:, 1:], z[:, :-1], z[:, 1:]),
                             (lab2d[:-1], lab2d[1:], z[:-1], z[1:])):
            edge = (a != b) & (a > 0) & (b > 0)
            far_a = edge & (za > zb)                 # the farther side is hidden
            far_b = edge & (zb > za)
            hidden_by[a[far_a], b[far_a]] = True
            hidden_by[b[far_b], a[far_b]] = True
        is_held = np.zeros(n, dtype=bool)
        is_held[occ_labels] = True
        occluded = (hidden_by & is_held[None, :]).any(axis=1)
        behind = (hidden_by & ~is_held[None, :]).any(axis=1) & ~is_held
    seen = np.flatnonzero(counts[1:]) + 1
    if len(seen) == 0:
        return []
    uv = np.column_stack([su[seen] / counts[seen], sv[seen] / counts[seen]])
    seen_kind = [int(kinds[i - 1]) for i in seen]
    plane = np.array([plane_z[k] for k in seen_kind])
    if shapes:
        partial = [j for j, i in enumerate(seen)
                   if (border[i] or occluded[i] or behind[i]) and seen_kind[j] in shapes]
        if partial:
            c0, ok0 = pixel_rays_to_plane(uv[partial], intr, cam_pos, cam_rot, plane[partial])
            for j, p0, good in zip(partial, c0, ok0):
                if not good:
                    continue
                i = seen[j]
                _, uv[j] = reference_fit_silhouette(lab2d == i, hidden_by[i][lab2d],
                                          shapes[seen_kind[j]], p0[:2], plane[j], intr, cam_pos, cam_rot)
    uv = distort_pixels(uv, intr, lens_k1)
    pts, ok = pixel_rays_to_plane(uv, intr, cam_pos, cam_rot, plane if cast_z is None else cast_z)
    dets = []
    for j, i in enumerate(seen):
        if not ok[j]:
            continue
        dets.append(Detection(entity_id=int(ids[i - 1]), kind=seen_kind[j], estimate_xy=pts[j, :2].copy(),
                              cut_by_border=bool(border[i]), pixel_count=int(counts[i]),
                              centroid_px=(float(uv[j, 0]), float(uv[j, 1])),
                              occluded=bool(occluded[i]), behind_entity=bool(behind[i])))
    return dets
