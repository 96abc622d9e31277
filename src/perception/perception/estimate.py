"""One frame's regions -> detections: the paper's monocular table-plane estimates.

Detection itself is a segmenter's job (``labels``: the simulator says which entity a
pixel shows, noiselessly, as in the paper; ``colour``: the RGB image alone). The location
is estimated here, the same way for both: each region's centroid, displaced by the lens's
radial distortion ``lens_k1`` (which the estimate does not correct, as an uncalibrated eye
camera would: the error is zero at the image centre and grows with the square of the
eccentricity), is cast along its ray onto a horizontal plane, the trial's depth plane:
the table top, as the paper has it (the 3D locations "are calculated using the plane of
the table to obtain an estimate of the depth"), or the entity's known mid-height, a
reading beside it. A ray through the centroid of an entity of height 2h meets the table
beyond the entity, by h d / (H - h) for a camera at height H and horizontal distance d:
tens of millimetres here, the bias the table plane's observation model learns. Either
way the estimate is biased, most of all away from the fixation point and for partial
views: the error the observation model learns. Ground-truth positions are never used.

A partial view (cut by the image border, hidden in part by the hand's object or by a
nearer entity) is completed first (``silhouette.fit_silhouette``): the centroid of the
fitted whole silhouette is cast instead, so the estimate carries the full-view error the
observation model is calibrated on.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lens import Intrinsics, distort_pixels, pixel_rays_to_plane
from .silhouette import fit_silhouette_window, fit_window


@dataclass(frozen=True)
class Detection:
    """One entity seen in a frame. ``estimate_xy`` is in the robot frame (m)."""

    entity_id: int
    kind: int
    estimate_xy: np.ndarray
    cut_by_border: bool
    pixel_count: int
    centroid_px: tuple                   # (u, v)
    occluded: bool = False               # part of its outline is hidden by a held object
    behind_entity: bool = False          # ... by a nearer entity on the table


def measure(regions: np.ndarray, ids, kinds, intr: Intrinsics, cam_pos, cam_rot, plane_z: dict,
            lens_k1: float = 0.0, depth: np.ndarray | None = None, held=(), shapes=None,
            cast_z: float | None = None):
    """Detections of the regions of one frame.

    ``regions`` (H, W) int: region r (1..n) at a pixel, 0 where no entity; ``ids`` and
    ``kinds`` (n,) the entity id and kind of region r at index r - 1 (ids in increasing
    order, as the detections are returned); ``plane_z`` {kind: the kind's known
    mid-height, where its outline ``shapes`` are centred}. The centroid, displaced by the
    lens distortion, is cast onto z = ``cast_z`` (the table top for the depth plane
    "table"), or, with ``cast_z`` None, onto each entity's plane_z ("mid_height");
    ``centroid_px`` is the distorted image point that was cast.

    With the ``depth`` buffer (nearer is smaller), a region is ``occluded`` when it shares
    an edge with a region of ``held`` (region numbers: the objects the hands hold) that is
    nearer the camera there. A hand bringing its object over a container hides part of it
    and moves its visible centroid by about a centimetre, at every look
    (bench/partial_views_bench.py); the robot knows what it holds, as a real one would
    mask its own arm. A region that a nearer entity on the table hides in part is
    ``behind_entity`` instead. Without depth neither flag is raised.

    ``shapes`` ({kind: (M, 3) outline points relative to (x, y, plane_z)}): a partial
    view (cut by the border, occluded or behind an entity) is then completed. A table
    object standing in front of a container hid its near wall at every look from the
    container's fixation and moved the centroid 7 mm; the belief converged there and a
    0.5 cm moveToContainer then failed for the whole trial.
    """
    lab2d = np.asarray(regions)
    h, w = lab2d.shape
    n = len(ids) + 1
    # every sum runs over the entities' pixels only (region 0, most of the image, is never
    # read): integer sums in float64, exact, so the same centroids as over every pixel
    nz = np.flatnonzero(lab2d)
    lab = lab2d.ravel()[nz].astype(np.intp)
    vv, uu = np.divmod(nz, w)
    counts = np.bincount(lab, minlength=n)
    su = np.bincount(lab, weights=uu, minlength=n)
    sv = np.bincount(lab, weights=vv, minlength=n)
    border = np.zeros(n, dtype=bool)
    border[np.concatenate([lab2d[0], lab2d[-1], lab2d[:, 0], lab2d[:, -1]])] = True
    occluded = np.zeros(n, dtype=bool)
    behind = np.zeros(n, dtype=bool)
    hidden_by = np.zeros((n, n), dtype=bool)        # [a, b]: b is nearer than a along their edge
    occ_labels = np.asarray(sorted(held), dtype=np.int64)
    if depth is not None:
        flat, z = lab2d.ravel(), np.asarray(depth).ravel()
        for step in (1, w):                          # each pixel and its right, its lower neighbour
            e = np.flatnonzero(flat[:-step] != flat[step:])     # the few pixels on a region's edge
            if step == 1:
                e = e[e % w != w - 1]                # a row's last pixel has no right neighbour
            a_e, b_e, za_e, zb_e = flat[e], flat[e + step], z[e], z[e + step]
            edge = (a_e > 0) & (b_e > 0)
            far_a = edge & (za_e > zb_e)             # the farther side is hidden
            far_b = edge & (zb_e > za_e)
            hidden_by[a_e[far_a], b_e[far_a]] = True
            hidden_by[b_e[far_b], a_e[far_b]] = True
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
            box = _Extents(lab, vv, uu)
            c0, ok0 = pixel_rays_to_plane(uv[partial], intr, cam_pos, cam_rot, plane[partial])
            for j, p0, good in zip(partial, c0, ok0):
                if not good:
                    continue
                i = seen[j]
                # the window of the pixels that show it or may hide it: the union of the
                # extents of its region and of the regions nearer along its edge
                v0, v1, u0, u1 = fit_window(box.union([i, *np.flatnonzero(hidden_by[i])]), h, w)
                win = lab2d[v0:v1, u0:u1]
                _, uv[j] = fit_silhouette_window(win == i, hidden_by[i][win], (u0, v0), shapes[seen_kind[j]],
                                                 p0[:2], plane[j], intr, cam_pos, cam_rot)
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


class _Extents:
    """The bounding boxes of regions, from their pixels (``lab`` region, ``vv`` row and
    ``uu`` column of each, in raster order), made on demand: a frame fits few views."""

    def __init__(self, lab, vv, uu):
        self.lab, self.vv, self.uu, self.boxes = lab, vv, uu, {}

    def of(self, r) -> tuple:
        """(v0, v1, u0, u1), ends exclusive, of region ``r`` (seen: it has pixels)."""
        if r not in self.boxes:
            sel = self.lab == r
            v, u = self.vv[sel], self.uu[sel]
            self.boxes[r] = (int(v[0]), int(v[-1]) + 1, int(u.min()), int(u.max()) + 1)   # raster order: rows sorted
        return self.boxes[r]

    def union(self, regions) -> tuple:
        boxes = [self.of(int(r)) for r in regions]
        return (min(b[0] for b in boxes), max(b[1] for b in boxes),
                min(b[2] for b in boxes), max(b[3] for b in boxes))
