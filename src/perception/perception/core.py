"""The paper's perception of one trial, ROS-free: what the simulator and the perception
node both call (``perception:=internal`` and ``perception:=node`` make the same detections).

Per frame: a segmenter's regions (``labels`` or ``colour``), the estimates of
``estimate.measure`` (the table-plane cast through the lens model, the completion of
partial views), the extra noise of k > 1 (``noise.extra_noise``, drawn for every
detection of the frame in id order, the trial's stream ``noise.noise_stream``), and the
table detections: an object in a hand is no table entity (its plane estimate is wrong),
so it is dropped after the noise is drawn.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gaze_common.vocabulary import KIND_OBJECT, SIDES
from gaze_common.world_geometry import ICUB_TABLE, WorldGeometry

from . import colour as C
from . import labels as L
from . import shapes
from .association import Associator
from .estimate import Detection, measure
from .lens import Intrinsics, pixel_rays_to_plane, undistort_pixels
from .noise import extra_noise, noise_stream

#: m: a track seeds the split of a merged component only if it knows where its object is
#: to this spread (a dropped object's track, or a belief the memory has forgotten, does not)
SEED_MAX_SIGMA = 0.02


@dataclass
class Frame:
    """One eye image and the camera that took it: intrinsics, pose in ``base`` at the
    image's stamp, the fixation point; ``labels`` (a label image, labels.py) for the
    ``labels`` segmenter, ``rgb`` for ``colour``; ``depth`` (optional, nearer is smaller)
    for the occlusion flags."""

    t: float
    intrinsics: Intrinsics
    camera_position: np.ndarray
    camera_rotation: np.ndarray
    fixation_point: np.ndarray | None
    rgb: np.ndarray | None = None
    labels: np.ndarray | None = None
    depth: np.ndarray | None = None


SEGMENTERS = ("labels", "colour")


class Perception:
    """One trial's perception: the segmenter (``labels`` or ``colour``, with its
    associator), the depth plane, the lens distortion ``lens_k1``, the noise factor k
    with its model and stream, the world's outlines."""

    def __init__(self, geometry: WorldGeometry = ICUB_TABLE, segmenter: str = "labels",
                 palette: C.Palette = C.DEFAULT_PALETTE, gates: C.Gates = C.DEFAULT_GATES):
        if segmenter not in SEGMENTERS:
            raise ValueError(f"segmenter must be one of {', '.join(SEGMENTERS)}, got {segmenter!r}")
        self.segmenter, self.palette, self.gates = segmenter, palette, gates
        self.associator = Associator()
        self.set_geometry(geometry)
        self.associator.reset(n_containers=len(self.containers_xy))
        self.depth_plane, self.lens_k1, self.noise_factor = "table", 0.0, 1.0
        self.observation_model = None
        self.rng = noise_stream(0)
        self._centres = {}                 # colour: entity id -> its object's centre xy (_remember_centres)

    def set_geometry(self, geometry: WorldGeometry) -> None:
        self.geometry = geometry
        self.shapes = shapes.outlines(geometry)
        self.plane_z = shapes.plane_z(geometry)
        # the containers where the world stands them, in SIDES order: colour's fixed ids 1, 2
        self.containers_xy = np.array([geometry.container_xy(s) for s in SIDES], float)

    def in_container(self, det, frame: Frame) -> bool:
        """Whether an object detection stands in a container's footprint (with half an
        object's radius: an object standing beside a container is a radius further out).
        Its image point is cast onto the object's mid-height, where it is the object's
        centre (the table-plane cast of a standing object lands centimetres beyond it)."""
        g = self.geometry
        pts, ok = pixel_rays_to_plane(np.atleast_2d(det.centroid_px), frame.intrinsics, frame.camera_position,
                                      frame.camera_rotation, self.plane_z[det.kind])
        return bool(ok[0]) and _in_box(pts[0, :2], self.containers_xy, g.container_size / 2 + g.object_radius / 2)

    def start_trial(self, seed: int, depth_plane: str, noise_factor: float, lens_k1: float,
                    observation_model=None, geometry: WorldGeometry | None = None) -> None:
        """A new trial: its conditions, and the noise stream of its seed."""
        shapes.cast_plane_z(depth_plane, self.geometry)           # refuses an unknown plane
        if geometry is not None and geometry != self.geometry:
            self.set_geometry(geometry)
        self.depth_plane, self.noise_factor, self.lens_k1 = depth_plane, float(noise_factor), float(lens_k1)
        self.observation_model = observation_model
        self.rng = noise_stream(seed)
        self.associator.reset(n_containers=len(self.containers_xy))
        self._centres = {}

    def regions(self, frame: Frame, known=None):
        """``(regions, ids, kinds)`` of the labels segmenter (labels.segment)."""
        if frame.labels is None:
            raise ValueError("the labels segmenter needs a label image")
        return L.segment(frame.labels, known)

    def detect(self, frame: Frame, held=(), known=None, observation_model=None,
               with_noise: bool = True, held_points=(), released_points=()) -> list:
        """Every detection of the frame (sorted by id; with labels the hands' objects among
        them, ``table_detections`` drops them; colour leaves them out itself, its ids
        being its own), with the trial's extra noise. ``held``: the entity ids the hands hold;
        ``held_points`` (colour): where the held objects' centres are (base, (N, 3): the
        hand's grasp point and the grasp's known offset); ``released_points`` (colour):
        those of hands releasing their object, which falls from there.

        Extra noise (k > 1) needs an observation model, of the trial's depth plane (the
        camera that made the estimate): ``observation_model``, else the trial's; without
        one the estimates carry only the rendering error. A model that records another
        plane is refused.
        """
        model = observation_model if observation_model is not None else self.observation_model
        cast_z = shapes.cast_plane_z(self.depth_plane, self.geometry)
        if self.segmenter == "colour":
            dets = self._colour(frame, held, held_points, model, cast_z, released_points)
        else:
            regions, ids, kinds = self.regions(frame, known)
            held_regions = [int(r) + 1 for r in np.flatnonzero(np.isin(ids, list(held)))] if held else []
            dets = measure(regions, ids, kinds, frame.intrinsics, frame.camera_position, frame.camera_rotation,
                           self.plane_z, self.lens_k1, frame.depth, held=held_regions, shapes=self.shapes,
                           cast_z=cast_z)
        k, fix = self.noise_factor, frame.fixation_point
        if with_noise and dets and model is not None and k > 1.0 and fix is not None:
            model_plane = getattr(model, "depth_plane", None)
            if model_plane is not None and model_plane != self.depth_plane:
                raise ValueError(f"the extra noise of a {self.depth_plane} trial needs the {self.depth_plane} "
                                 f"observation model, not the {model_plane} one")
            est = np.array([d.estimate_xy for d in dets])
            noisy = extra_noise(model, frame.camera_position, fix, est, k, self.rng, [d.kind for d in dets])
            dets = [dataclasses.replace(d, estimate_xy=noisy[i]) for i, d in enumerate(dets)]
        return dets

    def tracked_points(self) -> np.ndarray:
        """(N, 3): the centres of the objects the associator tracks on the table (not the
        hands', spread at most ``SEED_MAX_SIGMA``), where their last view joined put them
        (``_centres``): the seeds of the split of a merged component (colour.py, step 3)."""
        a = self.associator
        pts = [self._centres[e] for e, track in sorted(a.tracks.items())
               if e in self._centres and track.kind == KIND_OBJECT and e not in a.held
               and np.linalg.eigvalsh(track.cov)[-1] <= SEED_MAX_SIGMA ** 2]
        z = self.plane_z[KIND_OBJECT]
        return np.array([[x, y, z] for x, y in pts]).reshape(-1, 3)

    def _remember_centres(self, frame: Frame, dets, ids) -> None:
        """Each joined object view's centre on its mid-height, from the image alone (the
        view's centroid, undistorted: colour.object_centre); a cut view joins a track but
        does not move it, nor its centre. The estimate is no centre: it is cast onto the
        table plane, centimetres beyond the object, and the observation model's bias of a
        cell is coarser than a view's."""
        for d, e in zip(dets, ids):
            if e <= 0 or d.cut_by_border or d.kind != KIND_OBJECT:
                continue
            uv = undistort_pixels(d.centroid_px, frame.intrinsics, self.lens_k1)[0]
            c = C.object_centre(uv, frame.intrinsics, frame.camera_position, frame.camera_rotation,
                                self.plane_z[KIND_OBJECT], self.shapes[KIND_OBJECT])
            if c is not None:
                self._centres[int(e)] = c

    def _colour(self, frame: Frame, held, held_points, model, cast_z, released_points=()) -> list:
        """The colour segmenter's regions measured as the labels', then associated
        (association.py); the regions of the hands' objects are left out."""
        if frame.rgb is None:
            raise ValueError("the colour segmenter needs an RGB image")
        seg = C.segment(frame.rgb, frame.intrinsics, frame.camera_position, frame.camera_rotation, self.plane_z,
                        self.shapes, self.palette, self.gates, held_points, self.containers_xy,
                        released_points, self.tracked_points())
        n = len(seg.kinds)
        if n == 0:
            return []
        dets = measure(seg.regions, np.arange(1, n + 1), seg.kinds, frame.intrinsics, frame.camera_position,
                       frame.camera_rotation, self.plane_z, self.lens_k1, seg.depth, held=seg.held,
                       shapes=self.shapes, cast_z=cast_z)
        free = [d for d in dets if d.entity_id not in seg.held]     # a region in a hand is no table entity
        # a container's region is that container: its identity is fixed by where the world puts it
        n_cont = len(seg.containers or ())
        fixed = [dataclasses.replace(d, entity_id=self.associator.container_id(seg.containers[d.entity_id - 1]))
                 for d in free if d.entity_id <= n_cont]
        # an object in a container has been placed: it leaves the table (the world removes it),
        # and it is no entity of the table for the memory to keep
        free = [d for d in free if d.entity_id > n_cont and not self.in_container(d, frame)]
        # ``held`` (HandState) names the world's entities; the associator's own ``held`` are
        # the beliefs the robot grasped (Associator.grasped): those tracks are no candidates
        ids = self.associator.associate(free, self.associator.held, model, frame.camera_position,
                                        frame.fixation_point, self.noise_factor, frame.t)
        self._remember_centres(frame, free, ids)
        out = fixed + [dataclasses.replace(d, entity_id=int(e)) for d, e in zip(free, ids) if e > 0]
        return sorted(out, key=lambda d: d.entity_id)


def _in_box(xy, centres, half):
    d = np.abs(np.asarray(centres, float) - np.asarray(xy, float)[None, :2])
    return bool(((d[:, 0] <= half) & (d[:, 1] <= half)).any())


def table_detections(detections, held) -> list:
    """The detections of table entities: an object in a hand is none (its plane estimate is
    wrong: it is carried above the table)."""
    held = {int(e) for e in held if e}
    return [d for d in detections if d.entity_id not in held]


__all__ = ["Detection", "Frame", "Perception", "table_detections"]
