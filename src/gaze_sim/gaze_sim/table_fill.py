"""The table drawn analytically into a TinyRenderer frame (``table_render`` ``plane``).

Rendering is not part of the paper (Nunez-Varela et al. 2012 take the camera as given);
this is a cost lever of the simulated eye (issue 37). ER_TINY_RENDERER's cost is per
pixel it rasterises and the table's box covers most of the eye image; a render without
it, filled in here, takes about a third of the time (bench/table_render_bench.py). With
``plane`` the table's visual box is moved out of every view, which TinyRenderer clips
(its collision body stays; world.py says why not a transparent visual or none), and
after the render every pixel where the table would win TinyRenderer's depth
test gets the table's label, depth and colour from a ray-box (slab) test. Where the
mesh render z-fights (the table top against an object's or a container's side at its
foot) the two ways can differ by a few pixels; everywhere else they agree
(tests/unit/test_table_render.py).

What is matched, measured against mesh renders of pybullet 3.2.x's TinyRenderer:

- the sample point of pixel (u, v) is (u - 0.5, v + 0.5) in the OpenCV convention of
  ``perception.lens`` (pixel centres at integers): with it a plane's depth agrees to
  ~1e-7, at the centre it is off by a constant ~1e-5;
- the depth buffer is the OpenGL one, ``far (z - near) / (z (far - near))`` of the eye
  depth z (along the optical axis);
- a flat face under TinyRenderer's fixed directional light is one colour, the same from
  every camera pose: ``TABLE_FACE_RGB`` (of the table's rgba (0.72, 0.56, 0.38, 1)).

numpy only: no pybullet here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the camera's table renderings: TinyRenderer draws the table's box (``mesh``: the
#: trials recorded before 02b0c92) or the table is filled in analytically after the
#: render (``plane``)
TABLE_RENDERS = ("mesh", "plane")
#: the default since issue 37 (mesh gives the trials recorded before it)
DEFAULT_TABLE_RENDER = "plane"

#: where TinyRenderer samples pixel (u, v), relative to its centre (measured, module docstring)
SAMPLE_SHIFT = (-0.5, 0.5)

#: the colour TinyRenderer gives each face of the table's box, measured from mesh renders:
#: (axis, sign) -> RGB, sign +1 for the face at the box's upper bound on that axis (the
#: top is (2, +1)); x forward, y left, z up (world.py's robot frame)
TABLE_FACE_RGB = {
    (0, -1): (137, 106, 72),    # front edge, x = TABLE_X[0], facing the robot
    (0, +1): (109, 85, 57),     # far edge
    (1, -1): (109, 85, 57),     # right edge (y < 0)
    (1, +1): (126, 98, 66),     # left edge
    (2, -1): (116, 90, 61),     # underside
    (2, +1): (171, 133, 90),    # top
}


def check_table_render(value: str) -> str:
    """``value`` if it is one of TABLE_RENDERS, else ValueError naming the option."""
    if value not in TABLE_RENDERS:
        raise ValueError(f"table_render must be one of {', '.join(TABLE_RENDERS)}, got {value!r}")
    return value


def pixel_rays(width: int, height: int, fx: float, fy: float, cx: float, cy: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame x (1, W) and y (H, 1) of the rays through TinyRenderer's sample
    points at unit depth (z = 1: a ray's parameter at a hit is the hit's eye depth). A
    ray's x depends on its column only and y on its row, so every affine form of the
    rays is one broadcast sum over the image. Once per camera."""
    x = (np.arange(width) + SAMPLE_SHIFT[0] - cx) / fx
    y = (np.arange(height) + SAMPLE_SHIFT[1] - cy) / fy
    return x[None, :], y[:, None]


def depth_buffer(z, near: float, far: float) -> np.ndarray:
    """OpenGL's (and TinyRenderer's) nonlinear depth buffer value of eye depth ``z``."""
    z = np.asarray(z, dtype=float)
    return far * (z - near) / (z * (far - near))


@dataclass(frozen=True)
class TableBox:
    """The table's box (world frame, axis-aligned) and the body id its pixels carry."""
    body: int
    lo: tuple
    hi: tuple


def _affine(x, y, c0: float, c1: float, c2: float) -> np.ndarray:
    """c0 x + c1 y + c2 over the broadcast of x and y (pixel_rays: one pass over the image)."""
    return c0 * x + (c1 * y + c2)


def box_hits(x, y, cam_pos, cam_rot, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Slab test of the camera rays (x, y, 1) (``pixel_rays``, or any arrays that
    broadcast) against the axis-aligned box [lo, hi].

    Returns the eye depth of each ray's entry into the box (inf where it misses, or the
    camera is inside it) and the entry face as axis * 2 + (1 if the upper-bound face)."""
    r = np.asarray(cam_rot, dtype=float)
    p = np.asarray(cam_pos, dtype=float)
    shape = np.broadcast_shapes(np.shape(x), np.shape(y))
    t_in = np.full(shape, -np.inf)
    t_out = np.full(shape, np.inf)
    face = np.zeros(shape, dtype=np.intp)
    for a in range(3):
        d = _affine(x, y, r[a, 0], r[a, 1], r[a, 2])       # world direction's axis a, eye depth 1
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
        t1 = (lo[a] - p[a]) * inv
        t2 = (hi[a] - p[a]) * inv
        if not np.all(d):
            # a ray parallel to the slab: inside it for ever, or never (0 * inf is nan)
            inside = lo[a] <= p[a] <= hi[a]
            t1 = np.where(d == 0.0, -np.inf if inside else np.inf, t1)
            t2 = np.where(d == 0.0, np.inf if inside else -np.inf, t2)
        near = np.minimum(t1, t2)
        later = near > t_in
        t_in = np.where(later, near, t_in)
        face = np.where(later, 2 * a + (d < 0.0), face)    # entering through the upper face
        np.minimum(t_out, np.maximum(t1, t2), out=t_out)
    hit = (t_in <= t_out) & (t_in > 0.0)
    return np.where(hit, t_in, np.inf), face


def sees_top_only(cam_pos, lo, hi) -> bool:
    """Whether a camera at ``cam_pos`` sees no face of the box but its top: above it and
    within its footprint (the robot's eye over the table, always)."""
    p = np.asarray(cam_pos, dtype=float)
    return bool(p[2] > hi[2] and lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1])


def top_depth(x, y, cam_pos, cam_rot, lo, hi, near: float, far: float) -> np.ndarray:
    """The depth buffer of the box's top face where the rays meet it, inf elsewhere; for
    a camera above the top (``sees_top_only``).

    On a plane the inverse eye depth w = 1 / z is affine in the ray's (x, y), and so are
    the depth buffer (a - b w) and the four edge tests of the hit point (X - p_x = D_x / w,
    so X >= lo_x is D_x - (lo_x - p_x) w >= 0 for w > 0): six broadcast sums, a third of
    the slab test's passes over the image."""
    r = np.asarray(cam_rot, dtype=float)
    p = np.asarray(cam_pos, dtype=float)
    s = 1.0 / (hi[2] - p[2])
    cw = s * r[2]                                          # w = cw . (x, y, 1), > 0 in front
    inside = _affine(x, y, *cw) > 0.0
    for a in (0, 1):
        for bound, sign in ((lo[a], 1.0), (hi[a], -1.0)):
            c = sign * (r[a] - (bound - p[a]) * cw)
            inside &= _affine(x, y, *c) >= 0.0
    a_, b_ = far / (far - near), far * near / (far - near)
    d = _affine(x, y, *(-b_ * cw + np.array([0.0, 0.0, a_])))
    return np.where(inside, d, np.inf)


#: the faces' colours as RGBA pixels (opaque) read as one uint32 each, by face code
_PALETTE = np.array([(*TABLE_FACE_RGB[(a, s)], 255) for a in range(3) for s in (-1, +1)],
                    dtype=np.uint8).view(np.uint32)[:, 0]


def fill_table(rgba: np.ndarray, seg: np.ndarray, depth: np.ndarray, rays, cam_pos, cam_rot,
               table: TableBox, near: float, far: float) -> None:
    """Draw the table into a frame TinyRenderer rendered without it, in place: every
    pixel whose ray meets the box nearer than what was drawn there (TinyRenderer's depth
    test; the empty pixels hold the clear depth ~1) takes the table's body id, its depth
    buffer value and its face's colour. ``rgba`` is TinyRenderer's (H, W, 4) uint8 image,
    C-contiguous: a pixel is written as one uint32 (per channel it costs twice the rest)."""
    x, y = rays
    if sees_top_only(cam_pos, table.lo, table.hi):
        d = top_depth(x, y, cam_pos, cam_rot, table.lo, table.hi, near, far)
        face = None
    else:
        z, face = box_hits(x, y, cam_pos, cam_rot, table.lo, table.hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(np.isfinite(z), depth_buffer(z, near, far), np.inf)
    d32 = d.astype(np.float32)
    win = d32 < depth
    # copyto with where: no gather of the (most) pixels that change
    np.copyto(seg, table.body, where=win)
    np.copyto(depth, d32, where=win)
    colour = _PALETTE[5] if face is None else _PALETTE[face]
    np.copyto(rgba.view(np.uint32)[..., 0], colour, where=win)
