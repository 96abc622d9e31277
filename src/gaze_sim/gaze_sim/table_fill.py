"""The table drawn analytically into a TinyRenderer frame (``table_render`` ``plane``).

Rendering is not part of the paper (Nunez-Varela et al. 2012 take the camera as given);
this is a cost lever of the simulated eye (issue 37). ER_TINY_RENDERER's cost is per
pixel it rasterises and the table's box covers most of the eye image: a 320x240 frame
costs ~15 ms with the table, ~1-2 ms without. With ``plane`` the table's visual shape
is transparent, which TinyRenderer skips (its collision body stays; a body without a
visual shape would be drawn from its collision shape), and after the render every pixel where the table
would win TinyRenderer's depth test gets the table's label, depth and colour from a
ray-box (slab) test. Where the mesh render z-fights (the table top against an object's
or a container's side at its foot) the two ways can differ by a few pixels; everywhere
else they agree (tests/unit/test_table_render.py).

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

#: the camera's table renderings: TinyRenderer draws the table's box (``mesh``, the
#: default) or the table is filled in analytically after the render (``plane``)
TABLE_RENDERS = ("mesh", "plane")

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


def pixel_rays(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """(2, H*W) camera-frame x and y of the rays through TinyRenderer's sample points at
    unit depth (z = 1): a ray's parameter at a hit is the hit's eye depth. Once per camera."""
    u, v = np.meshgrid(np.arange(width) + SAMPLE_SHIFT[0], np.arange(height) + SAMPLE_SHIFT[1])
    return np.stack([((u - cx) / fx).ravel(), ((v - cy) / fy).ravel()])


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


def box_hits(rays: np.ndarray, cam_pos, cam_rot, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Slab test of the camera rays (``pixel_rays``) against the axis-aligned box [lo, hi].

    Returns the eye depth of each ray's entry into the box (inf where it misses, or the
    camera is inside it) and the entry face as axis * 2 + (1 if the upper-bound face).
    One axis at a time on flat arrays: a (N, 3) @ (3, 3) product goes through BLAS, whose
    threads cost tens of ms on a loaded machine."""
    x, y = rays
    r = np.asarray(cam_rot, dtype=float)
    p = np.asarray(cam_pos, dtype=float)
    t_in = np.full(x.shape, -np.inf)
    t_out = np.full(x.shape, np.inf)
    face = np.zeros(x.shape, dtype=np.intp)
    for a in range(3):
        d = r[a, 0] * x + r[a, 1] * y + r[a, 2]            # world direction's axis a, eye depth 1
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo[a] - p[a]) / d
            t2 = (hi[a] - p[a]) / d
        if not np.all(d):
            # a ray parallel to the slab: inside it for ever, or never (0 / 0 is nan)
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


def fill_table(rgb: np.ndarray, seg: np.ndarray, depth: np.ndarray, rays: np.ndarray, cam_pos, cam_rot,
               table: TableBox, near: float, far: float) -> None:
    """Draw the table into a frame TinyRenderer rendered without it, in place: every
    pixel whose ray meets the box nearer than what was drawn there (TinyRenderer's depth
    test; the empty pixels hold the clear depth ~1) takes the table's body id, its depth
    buffer value and its face's colour."""
    z, face = box_hits(rays, cam_pos, cam_rot, table.lo, table.hi)
    hit = np.isfinite(z)
    d = np.ones(z.shape)
    d[hit] = depth_buffer(z[hit], near, far)
    win = hit & (d.astype(np.float32) < depth.reshape(-1))
    idx = np.flatnonzero(win)
    seg.reshape(-1)[idx] = table.body
    depth.reshape(-1)[idx] = d[idx]
    palette = np.array([TABLE_FACE_RGB[(a, s)] for a in range(3) for s in (-1, +1)], dtype=np.uint8)
    rgb.reshape(-1, 3)[idx] = palette[face[idx]]
