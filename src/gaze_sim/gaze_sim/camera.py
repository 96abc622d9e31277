"""The right-eye camera: rendering, noiseless detection and monocular location estimates.

Detection is noiseless, as in the paper (the simulator says which entity a pixel shows:
the segmentation mask). The location is not: each entity's table-plane position is
estimated from its mask centroid by intersecting that pixel's ray with a horizontal
plane, the trial's depth plane (``detect``'s ``cast_z``): the table top, as the paper
has it (the 3D locations "are calculated using the plane of the table to obtain an
estimate of the depth"), or the entity's known mid-height (table top + half its
height), a reading beside it. A ray through the centroid of an entity of height 2h
meets the table beyond the entity, by h d / (H - h) for a camera at height H and
horizontal distance d from where the ray crosses the mid-height: tens of millimetres
here, the bias the table plane's observation model learns (and how it varies inside
each cell). At mid-height that geometric bias is gone and what is left is that the
centroid of a solid's image is not the image of its centre. Either way the estimate
is biased, most of all away from the fixation point and for entities cut by the
image border: the error the observation model learns. Ground-truth positions are
never used for an estimate.

Away from the fixation point the estimate is worse also because the lens is not a
perfect pinhole: the measured centroid is displaced by a radial (barrel) distortion,
``lens_k1``, that the estimate does not correct, as an uncalibrated eye camera would.
The error it adds is zero at the image centre and grows with the square of the
eccentricity; k1 = -0.4 (the world's default) is of the order of the barrel
distortion of iCub's own eye cameras. Measured at 60 x 40 deg, cast at mid-height: objects fully in view
err 4 mm (mean) within 40 % of the half-image from the centre and 7 mm (max 15) at
60-80 %; objects cut by the border 2-3 cm. Without distortion the mask-centroid
error is an almost constant 4 mm bias along the view, so peripheral observations would
be as good as foveal ones. The rendered image itself stays an ideal pinhole view.

Pixel convention (OpenCV): u to the right, v down, pixel centres at integer
coordinates, so ``cx = (W - 1) / 2``; camera frame x right, y down, z along the optical
axis, which is the frame of the ``r_eye`` link.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaze_common.observation_model import per_kind
from gaze_common.vocabulary import KIND_OBJECT

from ._bullet import pb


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


@dataclass
class CameraFrame:
    """A rendered eye image with its detections and the camera it was taken with."""

    t: float
    rgb: np.ndarray                      # (H, W, 3) uint8
    seg: np.ndarray                      # (H, W) int32: entity id, 0 = no entity
    table_mask: np.ndarray               # (H, W) bool: table pixels
    detections: list = field(default_factory=list)
    intrinsics: Intrinsics | None = None
    camera_position: np.ndarray | None = None     # (3,) robot frame
    camera_rotation: np.ndarray | None = None     # (3, 3) columns = camera x, y, z axes
    fixation_point: np.ndarray | None = None


def intrinsics_from_fov(hfov: float, vfov: float, width: int, height: int) -> Intrinsics:
    """Pinhole intrinsics of a pybullet projection with aspect tan(hfov/2)/tan(vfov/2).

    With that aspect the image spans exactly hfov x vfov whatever its pixel size, so
    pixels are square only when width/height equals the aspect.
    """
    return Intrinsics(width, height, fx=width / (2.0 * np.tan(hfov / 2.0)),
                      fy=height / (2.0 * np.tan(vfov / 2.0)),
                      cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)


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


def project_points(points_xyz, intr: Intrinsics, cam_pos, cam_rot):
    """Pixel coordinates (N, 2) and depths (N,) of world points (inverse of the above)."""
    p = (np.atleast_2d(np.asarray(points_xyz, dtype=float)) - np.asarray(cam_pos)) @ np.asarray(cam_rot)
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack([intr.fx * p[:, 0] / z + intr.cx, intr.fy * p[:, 1] / z + intr.cy])
    return uv, z


def extra_noise(obs_model, camera_xyz, fixation_xyz, estimates_xy, k: float, rng, kinds=None):
    """Perturb estimates so their error follows the observation model scaled by ``k``.

    ``kinds`` (one per estimate, default objects): each uses its kind's model
    (``obs_model.for_kind``: containers have their own calibration).

    The rendered estimate already carries the k = 1 error; adding zero-mean Gaussian
    noise of covariance (k^2 - 1) * Sigma_cell makes the total covariance k^2 * Sigma
    (docs/readings-and-departures.md: the paper leaves it open). The cell is looked up
    from the estimate, since the camera does not know the true location. No model, or
    k <= 1, returns the estimates as is.
    """
    est = np.atleast_2d(np.asarray(estimates_xy, dtype=float))
    if obs_model is None or k <= 1.0 or len(est) == 0:
        return est.copy()
    cam, fix = np.asarray(camera_xyz, float), np.asarray(fixation_xyz, float)
    kinds = np.full(len(est), KIND_OBJECT) if kinds is None else np.asarray(kinds).reshape(len(est))
    cov = per_kind(obs_model, kinds, lambda m, i: m.error_mean_cov(cam, fix, est[i], 1.0)[1])
    cov = (k * k - 1.0) * np.asarray(cov, dtype=float).reshape(len(est), 2, 2)
    # eigen-decomposition instead of Cholesky: tolerates singular cells
    w, v = np.linalg.eigh(cov)
    z = rng.standard_normal((len(est), 2)) * np.sqrt(np.clip(w, 0.0, None))
    return est + np.einsum("nij,nj->ni", v, z)


class EyeCamera:
    """Renders the right-eye view with ER_TINY_RENDERER from the physics client.

    The robot is not a body of the physics client (world.py keeps it kinematic), so the
    image shows table, containers and objects only: 15 ms per 320x240 frame instead of 80
    with the robot meshes. The camera sits ``offset`` m along the optical axis from the
    eye centre, as the pupil mesh would otherwise fill the image.
    """

    def __init__(self, hfov: float = np.radians(60.0), vfov: float = np.radians(40.0),
                 width: int = 320, height: int = 240, offset: float = 0.04,
                 near: float = 0.01, far: float = 3.0):
        if not (0.0 < hfov < np.pi and 0.0 < vfov < np.pi):
            raise ValueError("field of view angles must be in (0, pi) rad")
        if width < 8 or height < 8:
            raise ValueError("image too small")
        self.hfov, self.vfov = float(hfov), float(vfov)
        self.width, self.height = int(width), int(height)
        self.offset, self.near, self.far = float(offset), float(near), float(far)
        self.intrinsics = intrinsics_from_fov(self.hfov, self.vfov, self.width, self.height)
        aspect = np.tan(self.hfov / 2.0) / np.tan(self.vfov / 2.0)
        self._proj = pb.computeProjectionMatrixFOV(np.degrees(self.vfov), aspect, self.near, self.far)

    def pose(self, eye_pos, eye_rot) -> tuple[np.ndarray, np.ndarray]:
        """Camera position and rotation from the eye link frame."""
        eye_rot = np.asarray(eye_rot, dtype=float)
        return np.asarray(eye_pos, dtype=float) + self.offset * eye_rot[:, 2], eye_rot

    def render(self, client: int, cam_pos, cam_rot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, the raw segmentation mask (H, W) of body ids (-1 none) and the
        depth buffer (H, W) float32 (nonlinear in distance, but monotonic: nearer is smaller)."""
        cam_rot = np.asarray(cam_rot)
        view = pb.computeViewMatrix(cameraEyePosition=list(cam_pos),
                                    cameraTargetPosition=list(np.asarray(cam_pos) + cam_rot[:, 2]),
                                    cameraUpVector=list(-cam_rot[:, 1]))
        _, _, rgba, depth, seg = pb.getCameraImage(self.width, self.height, view, self._proj,
                                               renderer=pb.ER_TINY_RENDERER, shadow=0,
                                               physicsClientId=client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]
        return (np.ascontiguousarray(rgb), np.asarray(seg, dtype=np.int32).reshape(self.height, self.width),
                np.asarray(depth, dtype=np.float32).reshape(self.height, self.width))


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
    import cv2  # opencv-python-headless (design card); only partial views need it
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


def detect(seg_body: np.ndarray, body_entity: dict, intr: Intrinsics, cam_pos, cam_rot,
           lens_k1: float = 0.0, depth: np.ndarray | None = None, occluders=(), shapes=None,
           cast_z: float | None = None):
    """Detections from a raw segmentation mask.

    ``body_entity`` maps a pybullet body id to ``(entity_id, kind, plane_z)``, plane_z
    being the entity's known mid-height (where its outline ``shapes`` are centred). The
    mask centroid, displaced by the lens distortion ``lens_k1``, is cast onto the
    horizontal plane z = ``cast_z`` (the table top for the depth plane "table"), or,
    with ``cast_z`` None, onto each entity's plane_z ("mid_height"). Returns the list of detections
    (sorted by id; ``centroid_px`` is the distorted image point that was cast: the
    centroid, or the fitted centre of a partial view) and the mask
    relabelled with entity ids (0 where no entity).

    With the ``depth`` buffer, a detection is ``occluded`` when its region shares an
    edge with the region of one of the ``occluders`` (body ids: the objects the hands
    hold) that is nearer the camera there. A hand bringing its object over a container
    hides part of it and moves its visible centroid by about a centimetre, at every look
    (bench/partial_views_bench.py); the robot knows what it holds, as a real one would
    mask its own arm. A detection that a nearer entity on the table hides in part is
    ``behind_entity`` instead.

    ``shapes`` ({kind: (M, 3) outline points relative to (x, y, plane_z)}): a partial
    view (cut by the border, occluded or behind an entity) is then completed
    (``fit_silhouette``) and the centroid of the completed silhouette is cast instead of
    the visible part's, through the same lens distortion, so the estimate carries the
    full-view error the observation model is calibrated on. A table object standing in
    front of a container hid its near wall at every look from the container's fixation
    and moved the centroid 7 mm; the belief converged there and a 0.5 cm
    moveToContainer then failed for the whole trial.
    """
    h, w = seg_body.shape
    bodies = np.array(sorted(body_entity), dtype=np.int64)
    if len(bodies) == 0:
        return [], np.zeros_like(seg_body)
    ent_of = np.array([body_entity[b][0] for b in bodies], dtype=np.int32)
    flat = seg_body.ravel().astype(np.int64)
    pos = np.searchsorted(bodies, flat)
    pos = np.clip(pos, 0, len(bodies) - 1)
    hit = bodies[pos] == flat
    label = np.where(hit, pos + 1, 0)                       # 0 = none, i+1 = bodies[i]
    seg_entity = np.where(hit, ent_of[pos], 0).reshape(h, w).astype(np.int32)
    n = len(bodies) + 1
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
    occ_labels = np.searchsorted(bodies, [b for b in occluders if b in body_entity]) + 1
    if depth is not None:
        z = np.asarray(depth).reshape(h, w)
        for a, b, za, zb in ((lab2d[:, :-1], lab2d[:, 1:], z[:, :-1], z[:, 1:]),
                             (lab2d[:-1], lab2d[1:], z[:-1], z[1:])):
            edge = (a != b) & (a > 0) & (b > 0)
            far_a = edge & (za > zb)                 # the farther side is hidden
            far_b = edge & (zb > za)
            hidden_by[a[far_a], b[far_a]] = True
            hidden_by[b[far_b], a[far_b]] = True
        held = np.zeros(n, dtype=bool)
        held[occ_labels] = True
        occluded = (hidden_by & held[None, :]).any(axis=1)
        behind = (hidden_by & ~held[None, :]).any(axis=1) & ~held
    seen = np.flatnonzero(counts[1:]) + 1
    if len(seen) == 0:
        return [], seg_entity
    uv = np.column_stack([su[seen] / counts[seen], sv[seen] / counts[seen]])
    info = [body_entity[int(bodies[i - 1])] for i in seen]
    plane = np.array([x[2] for x in info])
    if shapes:
        partial = [j for j, i in enumerate(seen)
                   if (border[i] or occluded[i] or behind[i]) and info[j][1] in shapes]
        if partial:
            c0, ok0 = pixel_rays_to_plane(uv[partial], intr, cam_pos, cam_rot, plane[partial])
            for j, p0, good in zip(partial, c0, ok0):
                if not good:
                    continue
                i = seen[j]
                _, uv[j] = fit_silhouette(lab2d == i, hidden_by[i][lab2d],
                                          shapes[info[j][1]], p0[:2], plane[j], intr, cam_pos, cam_rot)
    uv = distort_pixels(uv, intr, lens_k1)
    pts, ok = pixel_rays_to_plane(uv, intr, cam_pos, cam_rot, plane if cast_z is None else cast_z)
    dets = []
    for j, i in enumerate(seen):
        if not ok[j]:
            continue
        ent, kind, _ = info[j]
        dets.append(Detection(entity_id=int(ent), kind=int(kind), estimate_xy=pts[j, :2].copy(),
                              cut_by_border=bool(border[i]), pixel_count=int(counts[i]),
                              centroid_px=(float(uv[j, 0]), float(uv[j, 1])),
                              occluded=bool(occluded[i]), behind_entity=bool(behind[i])))
    dets.sort(key=lambda d: d.entity_id)
    return dets, seg_entity
