"""The right-eye camera: rendering, and the simulator's side of perception.

The paper's perception (the monocular table-plane estimate through the lens model, the
completion of partial views, the noise factor k) lives in the ``perception`` package,
ROS-free, which the perception node calls too (``perception:=node``); this module renders
the eye image with pybullet and hands perception what a segmentation camera gives: the
label image (entity id and kind per pixel, ``perception.labels``) and the depth buffer.
The rendered image is an ideal pinhole view; the lens distortion (``lens_k1``) is
applied by perception to the measured centroids, as an uncalibrated eye camera would.

Pixel convention (OpenCV): u to the right, v down, pixel centres at integer
coordinates, so ``cx = (W - 1) / 2``; camera frame x right, y down, z along the optical
axis, which is the frame of the ``r_eye`` link.
"""
from __future__ import annotations

import cv2
import numpy as np

from perception import labels as perception_labels
from perception.estimate import Detection, measure
from perception.lens import (
    Intrinsics,
    distort_pixels,
    intrinsics_from_fov,
    pixel_rays_to_plane,
    project_points,
)
from perception.noise import extra_noise
from perception.silhouette import FIT_LEVELS, fit_silhouette

from ._bullet import pb
from .scene import CameraFrame  # noqa: F401  (defined without pybullet; re-exported)
from .table_fill import DEFAULT_TABLE_RENDER, TABLE_RENDERS, TableBox, check_table_render, fill_table, pixel_rays

__all__ = ["FIT_LEVELS", "TABLE_RENDERS", "CameraFrame", "Detection", "EyeCamera", "Intrinsics", "TableBox",
           "detect", "distort_pixels", "extra_noise", "fit_silhouette", "intrinsics_from_fov", "pixel_rays_to_plane",
           "project_points"]


class EyeCamera:
    """Renders the right-eye view with ER_TINY_RENDERER from the physics client.

    The robot is not a body of the physics client (world.py keeps it kinematic), so the
    image shows table, containers and objects only: 15 ms per 320x240 frame instead of 80
    with the robot meshes. The camera sits ``offset`` m along the optical axis from the
    eye centre, as the pupil mesh would otherwise fill the image.

    ``table_render`` ``plane``: the table (its visual box moved out of every view,
    world.py) is filled in after the render where its box wins the depth test (gaze_sim.table_fill):
    about a third of the frame's cost, the same image but for a few pixels where the
    mesh render z-fights at the feet of objects and containers.
    """

    def __init__(self, hfov: float = np.radians(60.0), vfov: float = np.radians(40.0),
                 width: int = 320, height: int = 240, offset: float = 0.04,
                 near: float = 0.01, far: float = 3.0, table_render: str = DEFAULT_TABLE_RENDER):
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
        self.table_render = check_table_render(table_render)
        k = self.intrinsics
        # TinyRenderer's pixel rays, once per camera (the fill's slab test takes them each frame)
        self._rays = (pixel_rays(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
                      if self.table_render == "plane" else None)

    def pose(self, eye_pos, eye_rot) -> tuple[np.ndarray, np.ndarray]:
        """Camera position and rotation from the eye link frame."""
        eye_rot = np.asarray(eye_rot, dtype=float)
        return np.asarray(eye_pos, dtype=float) + self.offset * eye_rot[:, 2], eye_rot

    def render(self, client: int, cam_pos, cam_rot, table: TableBox | None = None, fill: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, the raw segmentation mask (H, W) of body ids (-1 none) and the
        depth buffer (H, W) float32 (nonlinear in distance, but monotonic: nearer is smaller).

        ``table``: the table's box, drawn in after the render when ``table_render`` is
        ``plane`` (the client must then hold the table with its visual out of view); a
        plane camera refuses to render without it, as the frame would have no table, unless
        ``fill`` is False (a test of what TinyRenderer alone draws)."""
        if self._rays is not None and table is None and fill:
            raise ValueError("table_render plane: render() needs the table's box (TableWorld.table_box) "
                             "to fill the table in")
        cam_rot = np.asarray(cam_rot)
        view = pb.computeViewMatrix(cameraEyePosition=list(cam_pos),
                                    cameraTargetPosition=list(np.asarray(cam_pos) + cam_rot[:, 2]),
                                    cameraUpVector=list(-cam_rot[:, 1]))
        _, _, rgba, depth, seg = pb.getCameraImage(self.width, self.height, view, self._proj,
                                               renderer=pb.ER_TINY_RENDERER, shadow=0,
                                               physicsClientId=client)
        # pybullet (numpy built in) returns fresh arrays of these types that own their
        # data: taken as they are, writable and C-contiguous for the fill to draw into
        # (np.require copies only what is not; pybullet without numpy gives lists)
        h, w = self.height, self.width
        rgba = np.require(rgba, np.uint8, ("C", "W", "O")).reshape(h, w, 4)
        seg = np.require(seg, np.int32, ("C", "W", "O")).reshape(h, w)
        depth = np.require(depth, np.float32, ("C", "W", "O")).reshape(h, w)
        if self._rays is not None and fill:
            fill_table(rgba, seg, depth, self._rays, cam_pos, cam_rot, table, self.near, self.far)
        # the RGB bytes of RGBA, C-contiguous: OpenCV's channel drop copies them a dozen
        # times faster than numpy's strided copy, byte for byte the same
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), seg, depth


def detect(seg_body: np.ndarray, body_entity: dict, intr: Intrinsics, cam_pos, cam_rot,
           lens_k1: float = 0.0, depth: np.ndarray | None = None, occluders=(), shapes=None,
           cast_z: float | None = None):
    """Detections from a raw segmentation mask of pybullet body ids, by perception's own
    estimate (``perception.estimate.measure``, which documents every step).

    ``body_entity`` maps a body id to ``(entity_id, kind, plane_z)``; ``occluders`` are
    body ids (the objects the hands hold). Returns the detections (sorted by id) and the
    mask relabelled with entity ids (0 where no entity).
    """
    bodies = sorted(body_entity)
    ents = [body_entity[b] for b in bodies]
    codes = perception_labels.label_code([e[0] for e in ents], [e[1] for e in ents]) if ents else []
    lab = perception_labels.relabel(seg_body, bodies, codes)
    regions, ids, kinds = perception_labels.segment(lab, known=codes)
    seg_entity = np.where(regions > 0, np.concatenate([[0], ids])[regions], 0).astype(np.int32)
    if len(ids) == 0:
        return [], seg_entity
    plane_z = {}
    for _, kind, z in ents:
        plane_z.setdefault(kind, z)
    held_ids = {body_entity[b][0] for b in occluders if b in body_entity}
    held = [r + 1 for r, e in enumerate(ids) if int(e) in held_ids]
    dets = measure(regions, ids, kinds, intr, cam_pos, cam_rot, plane_z, lens_k1, depth, held=held,
                   shapes=shapes, cast_z=cast_z)
    return dets, seg_entity
