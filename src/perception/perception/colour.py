"""The ``colour`` segmenter: entities from the RGB image alone, as a robot's camera gives it.

What the robot knows: the colours of the task's objects and containers (``Palette``:
hue ranges with a minimum saturation; the simulator's are a saturated red and blue on a
brown table) and their sizes (the world's geometry: ``shapes.outlines``). No depth, no
ids. Per frame:

1. **Colour classes.** A pixel is of a kind when its hue lies in the kind's range and its
   saturation and value exceed the minimums (HSV, OpenCV's 0-179 hue).
2. **Connected components** (8-connected) of each class; components under
   ``min_pixels`` are dropped (specks of the image's edges, not entities).
3. **Size and shape gates.** A component's expected full-view area A_exp is that of the
   kind's outline, projected from where the component's centroid casts onto the kind's
   mid-height. An object component larger than ``split_ratio`` A_exp, or whose solidity
   (area over convex hull area) is under ``min_solidity``, is two or more objects
   touching in the image: it is split into n = max(round(area / A_exp), 2) parts by
   k-means on its pixel coordinates (at most ``max_split``), unless the association's
   tracks explain it (``tracked_points``: where the tracked objects' centres are
   predicted in this view; ``split_by_tracks``): when at least two tracked objects'
   projected silhouettes lie at least ``TRACK_SEED_OVERLAP`` inside the component and
   together (widened by ``TRACK_BAND_PX``) hold ``TRACK_COVER`` of its pixels, each
   pixel is the nearest tracked object's whose silhouette holds it (the nearer hides
   the farther), a pixel in none the object's whose silhouette is nearest. K-means cuts
   a blob into parts of about equal size: a whole object touching one that the border
   or the whole one hides in part came out as two halves, neither an object (colour_bench
   seed 4000: 1634 and 1504 px for 2517 and 621), and the half that started an entity
   took the whole one's identity two looks later. A component of under
   ``min_fraction`` A_exp that touches neither the image border nor another entity's
   region is no entity (a fleck of colour, not an object hidden in part).
4. **Who hides whom.** Without depth the nearer of two regions that share an edge is the
   one whose cast lies nearer the camera (objects and containers stand on the table,
   seen from above), and an object in a hand is nearer than everything (it is carried
   above the table); it is found as the object component its silhouette overlaps most,
   the kind's outline projected about where the hand holds it (``held_points``: the held
   objects' centres, which the robot knows from its hand's pose; for a hand releasing its
   object, ``released_points``, the column the object falls in down to the table), and is
   never split
   (nearer, it looks larger than one on the table). A pseudo-depth
   image of those distances goes to ``estimate.measure``, which then flags and completes
   the partial views as it does with the simulator's depth buffer. A small object
   component mostly within ``HELD_BAND_PX`` of a held object's silhouette (and under half
   its size) is a piece of the held object (it swings on its magnet, the silhouette is
   where it would hang): no region.
5. **Containers where the world puts them.** The containers do not move, and the robot
   knows where they stand (the world's geometry: ``containers``). Every container
   component whose centroid casts within a container's half-diagonal (plus
   ``CONTAINER_MARGIN_M``) is a piece of that container: an object or a held object in
   front of it cuts its image in pieces, which are one region, one detection; a container
   component far from both containers is none. The association then gives each its fixed
   identity (association.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT

from .lens import Intrinsics, pixel_rays_to_plane, project_points


@dataclass(frozen=True)
class Palette:
    """Each kind's colour: hue range (OpenCV hue 0-179, wrapping when lo > hi), minimum
    saturation and value (0-255). The defaults are the simulator's red objects and blue
    containers (gaze_sim/world.py)."""

    object_hue: tuple = (170, 10)
    container_hue: tuple = (100, 125)
    min_saturation: int = 150
    min_value: int = 40

    def masks(self, rgb: np.ndarray) -> dict:
        hsv = cv2.cvtColor(np.ascontiguousarray(rgb[:, :, :3], dtype=np.uint8), cv2.COLOR_RGB2HSV)
        h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
        strong = (s >= self.min_saturation) & (v >= self.min_value)
        out = {}
        for kind, (lo, hi) in ((KIND_OBJECT, self.object_hue), (KIND_CONTAINER, self.container_hue)):
            in_hue = (h >= lo) & (h <= hi) if lo <= hi else (h >= lo) | (h <= hi)
            out[kind] = strong & in_hue
        return out


@dataclass(frozen=True)
class Gates:
    """The segmenter's gates (module docstring, step 2-3)."""

    min_pixels: int = 12
    split_ratio: float = 1.5
    min_solidity: float = 0.85
    max_split: int = 4
    min_fraction: float = 0.1


#: px: the band about a held object's projected silhouette where a small component is a
#: piece of that object (it swings on the magnet; the projection is where it hangs at rest)
HELD_BAND_PX = 6
#: m: how far beyond its half-diagonal a container's piece may cast (a piece's centroid
#: casts onto the container's mid-height, its walls stand above and below it)
CONTAINER_MARGIN_M = 0.03
#: a tracked object seeds the split of a component when at least this fraction of its
#: silhouette (the part in the image) lies in the component: it is there, whole or hidden
#: by the component's nearer object, which has its colour
TRACK_SEED_OVERLAP = 0.5
#: the seeds' silhouettes, widened by TRACK_BAND_PX (a track is a few mm off: ~1.4 px per
#: mm at the table), must hold this fraction of the component: else an object the tracks
#: do not know is part of it, and k-means splits it
TRACK_COVER = 0.95
TRACK_BAND_PX = 3

DEFAULT_PALETTE = Palette()
DEFAULT_GATES = Gates()


def expected_area(kind: int, xy, z: float, outline: np.ndarray, intr: Intrinsics, cam_pos, cam_rot) -> float:
    """Image area (px) of the kind's whole silhouette standing at table-plane ``xy``."""
    pts = np.column_stack([xy[0] + outline[:, 0], xy[1] + outline[:, 1], z + outline[:, 2]])
    uv, depth = project_points(pts, intr, cam_pos, cam_rot)
    if not (depth > 0).all():
        return float("nan")
    return float(cv2.contourArea(cv2.convexHull(uv.astype(np.float32))))


@dataclass
class Segmentation:
    """Regions of one frame: ``regions`` (H, W) int32 (r = 1..n, 0 none), ``kinds`` (n,),
    a pseudo-``depth`` (H, W) float32 (metres from the camera of each region's cast;
    the held object 0), the ``held`` region numbers, and with known containers
    ``containers``: the index of the known container of region r = 1..len (the container
    regions are the first ones)."""

    regions: np.ndarray
    kinds: np.ndarray
    depth: np.ndarray
    held: list
    containers: list | None = None        # the known container of each container region (first ones)


def object_centre(uv, intr: Intrinsics, cam_pos, cam_rot, z: float, outline: np.ndarray, iterations: int = 4):
    """xy (2,) of the object standing at mid-height ``z`` whose whole silhouette (the
    convex hull of its projected ``outline``) has its centroid at undistorted image point
    ``uv``; None for a ray missing the plane. A silhouette's centroid is no projected
    centre (the top of a cylinder seen from above lies beyond it): the cast of ``uv`` is
    corrected by where the silhouette of the cast puts its own centroid, a few times."""
    target, ok = _cast(uv, z, intr, cam_pos, cam_rot)
    if not ok:
        return None
    xy = target[:2].copy()
    for _ in range(iterations):
        pts = np.column_stack([xy[0] + outline[:, 0], xy[1] + outline[:, 1], z + outline[:, 2]])
        proj, depth = project_points(pts, intr, cam_pos, cam_rot)
        m = cv2.moments(cv2.convexHull(proj.astype(np.float32)))
        if not (depth > 0).all() or m["m00"] <= 0:
            return None
        seen, ok = _cast([m["m10"] / m["m00"], m["m01"] / m["m00"]], z, intr, cam_pos, cam_rot)
        if not ok:
            return None
        xy += target[:2] - seen[:2]
    return xy


def _cast(uv, z, intr, cam_pos, cam_rot):
    pts, ok = pixel_rays_to_plane(np.atleast_2d(uv), intr, cam_pos, cam_rot, z)
    return pts[0], bool(ok[0])


def segment(rgb: np.ndarray, intr: Intrinsics, cam_pos, cam_rot, plane_z: dict, outlines: dict,
            palette: Palette = DEFAULT_PALETTE, gates: Gates = DEFAULT_GATES, held_points=(),
            containers=(), released_points=(), tracked_points=()) -> Segmentation:
    """The colour segmentation of one RGB frame (module docstring). ``containers``: the
    known containers' centres on the table (the world's geometry, (N, 2)); without them
    every container component is a region of its own. ``released_points``: the points of
    hands releasing their object (it falls from there: step 4). ``tracked_points``: the
    predicted centres (base, (N, 3)) of the objects the association tracks on the table,
    the seeds of a merged component's split (step 3)."""
    h, w = rgb.shape[:2]
    cam_pos = np.asarray(cam_pos, float)
    regions = np.zeros((h, w), np.int32)
    kinds, dist = [], []
    n = 0
    silhouettes = _held_silhouettes(held_points, (h, w), intr, cam_pos, cam_rot, outlines[KIND_OBJECT])
    # a released object falls from the hand's point to the table: the column it falls in
    silhouettes += _held_silhouettes(released_points, (h, w), intr, cam_pos, cam_rot, outlines[KIND_OBJECT],
                                     down_to=plane_z[KIND_OBJECT])
    held = []
    container_of = []
    tracked = None
    masks = palette.masks(rgb)
    for kind in (KIND_CONTAINER, KIND_OBJECT):          # containers first (Segmentation.containers)
        mask = masks[kind]
        count, comp, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        if kind == KIND_CONTAINER and len(containers):
            for part, i_cont in _containers(comp, count, stats, cents, plane_z[kind], intr, cam_pos, cam_rot,
                                            containers, outlines[kind], gates):
                n += 1
                regions[part] = n
                kinds.append(kind)
                container_of.append(i_cont)
                ys, xs = np.nonzero(part)
                q, _ = _cast([xs.mean(), ys.mean()], plane_z[kind], intr, cam_pos, cam_rot)
                dist.append(float(np.linalg.norm(q - cam_pos)))
            continue
        # the component each held object's silhouette overlaps most is the hand's (never split:
        # it is nearer, so larger, than an object on the table)
        in_hand, hand_of, fringe = set(), {}, set()
        if kind == KIND_OBJECT:
            for sil in silhouettes:
                overlap = np.bincount(comp[sil], minlength=count)
                overlap[0] = 0
                c = int(np.argmax(overlap))
                # at least half of the smaller of the two: a table object the silhouette only
                # grazes (the hand's object out of view, or hidden) is not the hand's
                if overlap[c] > 0 and overlap[c] >= 0.5 * min(stats[c, cv2.CC_STAT_AREA], int(sil.sum())):
                    in_hand.add(c)
                    hand_of[c] = cv2.dilate(sil.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
                # the held object swings on its magnet: a piece of it outside the silhouette
                # is a small component mostly within a wider band about it (step 4)
                wide = cv2.dilate(sil.astype(np.uint8), np.ones((2 * HELD_BAND_PX + 1,) * 2, np.uint8)) > 0
                near = np.bincount(comp[wide], minlength=count)
                for c2 in np.flatnonzero(near[1:]) + 1:
                    if c2 not in in_hand and near[c2] >= 0.5 * stats[c2, cv2.CC_STAT_AREA] \
                            and stats[c2, cv2.CC_STAT_AREA] < 0.5 * max(int(sil.sum()), 1):
                        fringe.add(int(c2))
        for c in range(1, count):
            area = int(stats[c, cv2.CC_STAT_AREA])
            if area < gates.min_pixels or c in fringe:
                continue
            pix = comp == c
            p, ok = _cast(cents[c], plane_z[kind], intr, cam_pos, cam_rot)
            if not ok and c not in in_hand:
                continue
            parts = [pix]
            if c in in_hand:
                # the hand's object in front of a table object of its colour: one component;
                # what lies outside its silhouette is that other object, a region of its own
                # (a sliver is the held object's own edge: it swings on its magnet)
                rest = pix & ~hand_of[c]
                if ok and rest.sum() >= max(gates.min_pixels, gates.min_fraction * expected_area(
                        kind, p[:2], plane_z[kind], outlines[kind], intr, cam_pos, cam_rot)):
                    parts = [pix & hand_of[c], rest]
            a_exp = expected_area(kind, p[:2], plane_z[kind], outlines[kind], intr, cam_pos, cam_rot) if ok else np.nan
            if kind == KIND_OBJECT and c not in in_hand and np.isfinite(a_exp) and a_exp > 0:
                ys, xs = np.nonzero(pix)
                hull = cv2.convexHull(np.column_stack([xs, ys]).astype(np.int32))
                solidity = area / max(cv2.contourArea(hull) + 0.5 * cv2.arcLength(hull, True) + 1.0, 1.0)
                k = int(round(area / a_exp))
                if area > gates.split_ratio * a_exp or solidity < gates.min_solidity:
                    k = min(max(k, 2), gates.max_split)
                else:
                    k = 1
                if k > 1 and area >= 2 * k:
                    if tracked is None:           # rendered once a frame, when a split needs them
                        tracked = _tracked_silhouettes(tracked_points, (h, w), intr, cam_pos, cam_rot,
                                                       outlines[kind])
                    parts = split_by_tracks(pix, tracked) or _split(xs, ys, k, (h, w))
            for i_part, part in enumerate(parts):
                n += 1
                regions[part] = n
                kinds.append(kind)
                if c in in_hand and i_part == 0:
                    held.append(n)
                    dist.append(0.0)          # nearer than anything on the table
                    continue
                ys, xs = np.nonzero(part)
                q, _ = _cast([xs.mean(), ys.mean()], plane_z[kind], intr, cam_pos, cam_rot)
                dist.append(float(np.linalg.norm(q - cam_pos)))
    kinds = np.array(kinds, dtype=np.int64)
    dist = np.array(dist, dtype=np.float32)
    n_cont = len(container_of)            # the container regions come first: never flecks
    regions, kinds, dist, held = _gate_flecks(regions, kinds, dist, held, plane_z, outlines, intr, cam_pos,
                                              cam_rot, gates, keep_first=n_cont)
    depth = np.where(regions > 0, np.concatenate([[np.inf], dist])[regions], np.inf).astype(np.float32)
    return Segmentation(regions, kinds, depth, held, container_of if len(containers) else None)


def _containers(comp, count, stats, cents, z, intr, cam_pos, cam_rot, containers, outline, gates):
    """[(mask, i)]: the container components merged per known container ``i`` (the one
    nearest where a component's centroid casts, within its half-diagonal and a margin).
    A container is where the world's geometry puts it: an object or a hand in front of
    it cuts its image in pieces, which are still that one container; a component far
    from every container is none (step 5)."""
    cxy = np.asarray(containers, float).reshape(-1, 2)
    reach = float(np.hypot(*(np.ptp(outline[:, :2], axis=0)))) / 2 + CONTAINER_MARGIN_M
    groups = {}
    for c in range(1, count):
        if int(stats[c, cv2.CC_STAT_AREA]) < gates.min_pixels:
            continue
        p, ok = _cast(cents[c], z, intr, cam_pos, cam_rot)
        if not ok:
            continue
        d = np.hypot(*(cxy - p[:2]).T)
        i = int(np.argmin(d))
        if d[i] <= reach:
            groups.setdefault(i, []).append(c)
    return [(np.isin(comp, cs), i) for i, cs in sorted(groups.items())]


def _split(xs, ys, k, shape):
    """k parts of one component by k-means on its pixel coordinates (seeded: the same
    image gives the same parts)."""
    data = np.column_stack([xs, ys]).astype(np.float32)
    cv2.setRNGSeed(0)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.1)
    _, lab, _ = cv2.kmeans(data, k, None, crit, 3, cv2.KMEANS_PP_CENTERS)
    parts = []
    for j in range(k):
        m = np.zeros(shape, bool)
        sel = lab.ravel() == j
        m[ys[sel], xs[sel]] = True
        if m.any():
            parts.append(m)
    return parts


def split_by_tracks(pix, tracked):
    """The parts of component ``pix`` (H, W) bool by the tracked objects it holds (step 3),
    or None when the tracks do not explain it. ``tracked``: [(distance from the camera,
    silhouette (H, W) bool)] of each tracked object's predicted centre. A seed is a
    tracked object whose silhouette lies at least ``TRACK_SEED_OVERLAP`` in the component;
    with two seeds or more whose silhouettes, widened by ``TRACK_BAND_PX``, hold
    ``TRACK_COVER`` of it, a pixel belongs to the nearest seed whose silhouette holds it
    (nearer objects hide farther ones) and a pixel in none to the seed whose silhouette
    is nearest (the tracks are millimetres off)."""
    seeds = []
    for d, sil in tracked:
        a = int(sil.sum())
        if a and int((sil & pix).sum()) >= TRACK_SEED_OVERLAP * a:
            seeds.append((d, sil))
    if len(seeds) < 2:
        return None
    seeds.sort(key=lambda s: s[0])                      # nearest first
    band = np.ones((2 * TRACK_BAND_PX + 1,) * 2, np.uint8)
    near = np.zeros(pix.shape, bool)
    for _, sil in seeds:
        near |= cv2.dilate(sil.astype(np.uint8), band) > 0
    if int((pix & near).sum()) < TRACK_COVER * int(pix.sum()):
        return None
    label = np.full(pix.shape, -1, np.int32)
    for i in range(len(seeds) - 1, -1, -1):             # the nearest written last: it hides the others
        label[seeds[i][1] & pix] = i
    rest = pix & (label < 0)
    if rest.any():
        far = np.stack([cv2.distanceTransform((~sil).astype(np.uint8), cv2.DIST_L2, 3)[rest] for _, sil in seeds])
        label[rest] = np.argmin(far, axis=0)
    parts = [pix & (label == i) for i in range(len(seeds))]
    return [p for p in parts if p.any()]


def _tracked_silhouettes(points, shape, intr, cam_pos, cam_rot, outline):
    """[(distance from the camera, silhouette)] of objects standing with their centres at
    ``points`` (N, 3); none for one behind the camera or wholly out of the image."""
    out = []
    for centre in np.asarray(points, float).reshape(-1, 3):
        mask = _silhouette(centre + outline, shape, intr, cam_pos, cam_rot)
        if mask is not None and mask.any():
            out.append((float(np.linalg.norm(centre - cam_pos)), mask))
    return out


def _silhouette(pts, shape, intr, cam_pos, cam_rot):
    """(H, W) bool: the convex hull of points ``pts`` (N, 3) in the image, None when one is
    behind the camera."""
    uv, depth = project_points(pts, intr, cam_pos, cam_rot)
    if not (depth > 0).all():
        return None
    mask = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(uv * 16).astype(np.int32)), 1, lineType=cv2.LINE_8, shift=4)
    return mask > 0


def _held_silhouettes(held_points, shape, intr, cam_pos, cam_rot, outline, down_to=None):
    """(H, W) bool masks: each held object's outline projected about its centre (none for
    one behind the camera); with ``down_to`` (a z), the column it sweeps falling from
    there down to that height."""
    out = []
    for centre in np.asarray(held_points, float).reshape(-1, 3):
        pts = centre + outline
        if down_to is not None:
            pts = np.vstack([pts, pts + np.array([0.0, 0.0, min(0.0, down_to - centre[2])])])
        mask = _silhouette(pts, shape, intr, cam_pos, cam_rot)
        if mask is not None:
            out.append(mask)
    return out


def _gate_flecks(regions, kinds, dist, held, plane_z, outlines, intr, cam_pos, cam_rot, gates, keep_first=0):
    """Drop regions far under their kind's expected area that touch neither the border nor
    another region nor are in a hand (step 3), and renumber."""
    if len(kinds) == 0:
        return regions, kinds, dist, held
    h, w = regions.shape
    n = len(kinds) + 1
    counts = np.bincount(regions.ravel(), minlength=n)
    border = np.zeros(n, bool)
    border[np.concatenate([regions[0], regions[-1], regions[:, 0], regions[:, -1]])] = True
    touch = np.zeros(n, bool)
    grown = cv2.dilate(regions.astype(np.float32), np.ones((3, 3), np.uint8))   # the largest neighbour label
    shrunk = -cv2.dilate(-np.where(regions > 0, regions, n).astype(np.float32), np.ones((3, 3), np.uint8))
    for a, b in ((regions, grown), (regions, shrunk)):
        diff = (a > 0) & (b.astype(np.int64) != a) & (b.astype(np.int64) > 0) & (b.astype(np.int64) < n)
        touch[a[diff]] = True
    keep = np.ones(n, bool)
    keep[0] = False
    vv, uu = np.divmod(np.arange(h * w), w)
    su = np.bincount(regions.ravel(), weights=uu, minlength=n)
    sv = np.bincount(regions.ravel(), weights=vv, minlength=n)
    for r in range(1, n):
        if border[r] or touch[r] or counts[r] == 0 or r in held or r <= keep_first:
            continue
        kind = int(kinds[r - 1])
        p, ok = _cast([su[r] / counts[r], sv[r] / counts[r]], plane_z[kind], intr, cam_pos, cam_rot)
        a_exp = expected_area(kind, p[:2], plane_z[kind], outlines[kind], intr, cam_pos, cam_rot) if ok else np.nan
        if not ok or (np.isfinite(a_exp) and counts[r] < gates.min_fraction * a_exp):
            keep[r] = False
    if keep[1:].all():
        return regions, kinds, dist, held
    new = np.zeros(n, np.int32)
    new[keep] = np.arange(1, int(keep.sum()) + 1)
    return (new[regions], kinds[keep[1:]], dist[keep[1:]], [int(new[r]) for r in held if keep[r]])
