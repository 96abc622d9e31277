"""Offline calibration of the observation model on the simulator's own camera.

Paper Sec. 2 ("Visual Analysis", Fig. 2 A): move the gaze and an object
systematically, record (oculomotor position, fixation point, object location,
estimated location) and fit 405 bivariate Gaussians
(``gaze_common.observation_model.ObservationModel.fit``). Here everything runs in the
real pybullet world (``TableWorld``) with the real camera pipeline: ``capture()`` once
the gaze motion is done, default 60 x 40 deg FoV, noise factor k = 1, default lens.

Design (all seeded; see ``CalibrationDesign`` for the numbers):

* Fixations: a jittered grid over the table (rows along x, columns along y), one
  fixation point per grid cell, on the table plane z = TABLE_Z as the gaze arbiter
  fixates. A point the gaze cannot reach (joint limits) is redrawn inside its cell a
  few times, then the cell is skipped. Each fixation f draws everything it needs
  (its jitter, whether it is held out, its object layout) from its own stream
  ``SeedSequence(seed, spawn_key=(f,))``, and the world is reset before it, so a
  fixation's samples do not depend on which other fixations run: a run restricted
  to a few fixations (``--only-fixations``) reproduces the full run's samples for
  them bit for bit.
* Objects: a grid of object positions aligned with the gaze (depth x lateral around
  the fixation point, spacing ``obj_spacing``, random phase, per-point jitter)
  covering the field of view. Kept: positions where the object rests on the table,
  clear of the containers, whose image footprint (bounding box of the projected
  cylinder) lies inside the image and covers no container pixel (from one frame
  taken without objects at each fixation). They are packed into frames greedily so that
  no two objects' image footprints overlap (no occlusion), up to ``max_per_frame``
  objects per frame; one frame per packing, without stepping the physics between
  placing and capturing, so every object is exactly where it was put.
* Objects and containers are calibrated separately (``kind``): the error of a 10 cm
  open box 3 cm high is not that of a 4 cm cylinder 6 cm high, and the objects' cell
  means applied to containers bias their beliefs by 6-7 mm. The object pass keeps the two containers where a trial has
  them and places no object where it would overlap one in the image. The container
  pass has no objects; it moves the two containers themselves over a coarser
  gaze-aligned grid (``cont_spacing``), one or two per frame (image footprints apart),
  the unused one parked out of view. Its samples fit the model's ``kind_models
  ["container"]`` (gaze_common.observation_model, "Per-kind models"), saved in the same
  file; its digest rows are under ``fit.kind_models.container.fit.calibration``.
* Only detections not cut by the image border enter the fit: the visual memory
  treats border-cut detections separately (the model plus an extra isotropic
  variance, visual_memory/memory.py), and their centroid error (2-3 cm) would
  inflate the peripheral cells. So no object is placed where its footprint would
  cross the border (no frame space is spent on them); the flag is still recorded
  (``cut_by_border``) and any cut detection is left out of the fit.
* Hold-out: each fixation is held out with probability ``holdout`` (20 %), from
  its own stream, so training and held-out samples never share a fixation (the
  validation measures generalisation to new oculomotor states, not only new
  object positions). The held-out coverage95 and log-likelihood gain over one
  global Gaussian go to stderr and into the model file's ``fit.validation``.

* Depth plane (``--depth-plane``, default table): the plane the camera casts its
  estimates onto in the calibration trial (vocabulary.DEPTH_PLANES); each plane gets a
  model of its own, written by default to the shipped file of that plane
  (gaze_common/data/observation_model_<plane>.json) and recording its plane. The design,
  the fixations and the layouts do not depend on the plane: both planes' models are
  fitted on the same views, only the estimates differ.

The model file also records, under ``fit``: the design (``calibration``), the
baseline global Gaussian fitted on the same training samples
(``baseline_global_gaussian``, for bench/obsmodel_bench.py) and one digest row per
fixation (``calibration.fixations``: index, held out, samples used, samples cut,
fixation xy, camera xyz, mean error xy) so that tests can check that the command
with the file's seed reproduces it.

* Calibration bags (gaze_offline.calibration_bag; docs/bridge.md, "Calibration
  bags"): ``--bag-out DIR`` writes every calibration frame of the run (image, label
  image, depth, camera info, camera pose, and as visualization_msgs/MarkerArray the placed
  entities and the fixation) to a bag; ``--from-bag BAG`` fits from such a bag, or
  from one a real robot recorded (with ``--placements FILE``, a YAML of the measured
  placements per time span), without the simulator: every frame through the node's
  perception core (``--segmenter labels|colour``), each detection matched to the
  placement nearest its estimate (``match_placements``), the same samples, hold-out
  (``held_out_fixation`` of the fixation's index and ``--seed``) and fit. The
  simulator's own bag gives the model of the run that wrote it, sample for sample.

    calibrate_obsmodel [--depth-plane table|mid_height] [--seed 1] [--out PATH]
                       [--samples-out PATH.npz] [--quick] [--kind both|object|container]
                       [--bag-out DIR]
    calibrate_obsmodel --from-bag BAG [--placements FILE.yaml] [--segmenter labels|colour]
                       [--depth-plane ...] [--seed 1] [--holdout F] [--out PATH] [--kind ...]
    python -m gaze_offline.calibrate ...   (same, from the source tree)
"""
from __future__ import annotations

import argparse
import hashlib
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gaze_common.cli_types import float_in, list_of, nonnegative_int, positive_float, positive_int
from gaze_common.vocabulary import (
    DEFAULT_DEPTH_PLANE,
    DEPTH_PLANES,
    KIND_CONTAINER,
    KIND_NAMES,
    KIND_OBJECT,
    condition_range,
)

# the world's geometry from gaze_sim.scene (no pybullet): --from-bag needs no simulator;
# TableWorld is imported where a simulator run makes one (run_calibration)
from gaze_sim.scene import (
    CONTAINER_SIZE,
    CONTAINER_XY,
    OBJECT_HEIGHT,
    OBJECT_RADIUS,
    OUTLINES,
    PLANE_Z,
    TABLE_X,
    TABLE_Y,
    TABLE_Z,
)
from perception.lens import distort_pixels, project_points, rotation_of_quaternion

if TYPE_CHECKING:
    from gaze_sim.world import TableWorld

DEFAULT_SEED = 1
#: where the shipped models live in the source tree (gaze_common/data, see its README)
SHIPPED_MODEL_DIR = Path(__file__).resolve().parents[2] / "gaze_common" / "gaze_common" / "data"


def default_out_path(depth_plane: str = DEFAULT_DEPTH_PLANE) -> Path:
    """The shipped file of ``depth_plane`` in the source tree; from an installed package
    (no source tree beside it), the installed gaze_common's data file."""
    from gaze_common.observation_model import ObservationModel
    installed = ObservationModel.default_path(depth_plane)
    if SHIPPED_MODEL_DIR.is_dir():
        return SHIPPED_MODEL_DIR / installed.name
    return installed
PARK_XY = (-3.0, 0.0)          # unused calibration objects wait far behind the robot
_DIGEST_COLUMNS = ("fixation", "held_out", "n_used", "n_cut", "fix_x", "fix_y",
                   "cam_x", "cam_y", "cam_z", "mean_err_x", "mean_err_y")


@dataclass(frozen=True)
class CalibrationDesign:
    """How the gaze and the calibration objects are moved (metres)."""

    fix_x: tuple = (0.16, 0.50)          # fixation grid extent along x (depth from the robot)
    fix_y: tuple = (-0.42, 0.42)         # ... and along y
    fix_nx: int = 14                     # grid rows (along x)
    fix_ny: int = 24                     # grid columns (along y)
    fix_tries: int = 8                   # redraws of an unreachable fixation inside its cell
    obj_spacing: float = 0.025           # object grid spacing around a fixation
    obj_jitter: float = 0.3              # per-point jitter, fraction of the spacing (+-)
    obj_reach: float = 0.6               # object grid half-extent around the fixation
    max_per_frame: int = 20
    margin_px: float = 2.0               # gap between image footprints
    table_margin: float = 0.005          # object edge to table edge / container wall
    holdout: float = 0.2
    cont_spacing: float = 0.04           # container grid spacing around a fixation

    @classmethod
    def quick(cls) -> "CalibrationDesign":
        return cls(fix_nx=3, fix_ny=4)

    def n_fixations(self) -> int:
        return self.fix_nx * self.fix_ny


@dataclass
class Samples:
    """Everything recorded, one row per detected calibration object."""

    fixation: np.ndarray        # (N,) int fixation index
    frame: np.ndarray           # (N,) int frame index within the fixation
    held_out: np.ndarray        # (N,) bool
    camera_xyz: np.ndarray      # (N, 3)
    fixation_xyz: np.ndarray    # (N, 3)
    true_xy: np.ndarray         # (N, 2)
    estimate_xy: np.ndarray     # (N, 2)
    cut_by_border: np.ndarray   # (N,) bool
    pixel_count: np.ndarray     # (N,) int

    FIELDS = ("fixation", "frame", "held_out", "camera_xyz", "fixation_xyz", "true_xy",
              "estimate_xy", "cut_by_border", "pixel_count")

    @classmethod
    def concat(cls, rows: list[dict]) -> "Samples":
        empty = {"fixation": np.zeros(0, int), "frame": np.zeros(0, int),
                 "held_out": np.zeros(0, bool), "camera_xyz": np.zeros((0, 3)),
                 "fixation_xyz": np.zeros((0, 3)), "true_xy": np.zeros((0, 2)),
                 "estimate_xy": np.zeros((0, 2)), "cut_by_border": np.zeros(0, bool),
                 "pixel_count": np.zeros(0, int)}
        out = {k: np.concatenate([empty[k]] + [np.asarray(r[k]).reshape((-1,) + empty[k].shape[1:])
                                               .astype(empty[k].dtype) for r in rows])
               for k in cls.FIELDS}
        return cls(**out)

    def __len__(self) -> int:
        return len(self.fixation)

    def select(self, mask) -> "Samples":
        mask = np.asarray(mask)
        return Samples(**{k: getattr(self, k)[mask] for k in self.FIELDS})

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.FIELDS}

    def fit_set(self) -> "Samples":
        """Training samples used by the fit: not held out, not cut by the border."""
        return self.select(~self.held_out & ~self.cut_by_border)

    def validation_set(self) -> "Samples":
        """Held-out samples not cut by the border."""
        return self.select(self.held_out & ~self.cut_by_border)

    def digest(self) -> str:
        """sha256 of every array (bit-exact fingerprint)."""
        h = hashlib.sha256()
        for k in self.FIELDS:
            h.update(np.ascontiguousarray(getattr(self, k)).tobytes())
        return h.hexdigest()


@dataclass
class RunReport:
    seconds: float = 0.0
    frames: int = 0
    fixations_run: int = 0
    fixations_skipped: list = field(default_factory=list)
    candidates_dropped: int = 0        # positions that could never be packed
    missed: int = 0                    # placed in view but not detected
    unmatched: int = 0                 # (from a bag) detections of a placed kind matching no placement
    digest_rows: list = field(default_factory=list)


# ----------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------
_RING = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)


def object_boxes(xy, intr, cam_pos, cam_rot):
    """Image bounding boxes (N, 4: u0, v0, u1, v1) of upright cylinders at xy, and
    whether all of each cylinder is in front of the camera. (Its own 24-point rims, not
    world.OUTLINES' 32: the shipped file's object samples were placed with these.)"""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    ring = np.column_stack([np.cos(_RING), np.sin(_RING)]) * OBJECT_RADIUS
    pts = []
    for z in (TABLE_Z, TABLE_Z + OBJECT_HEIGHT):
        p = xy[:, None, :] + ring[None]
        pts.append(np.concatenate([p, np.full(p.shape[:2] + (1,), z)], axis=-1))
    pts = np.concatenate(pts, axis=1)                          # (N, 48, 3)
    uv, depth = project_points(pts.reshape(-1, 3), intr, cam_pos, cam_rot)
    uv = uv.reshape(len(xy), -1, 2)
    front = (depth.reshape(len(xy), -1) > 0.02).all(axis=1)
    boxes = np.concatenate([uv.min(axis=1), uv.max(axis=1)], axis=1)
    return boxes, front


def container_boxes(xy, intr, cam_pos, cam_rot):
    """Image bounding boxes (N, 4) of containers (open boxes) at xy, and whether all of
    each is in front of the camera (as object_boxes), from the outline the camera's
    completion of partial views uses (world.OUTLINES)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    corners = OUTLINES[KIND_CONTAINER] + [0.0, 0.0, PLANE_Z[KIND_CONTAINER]]
    pts = np.concatenate([xy[:, None, :] + corners[None, :, :2],
                          np.broadcast_to(corners[None, :, 2:], (len(xy), len(corners), 1))], axis=-1)
    uv, depth = project_points(pts.reshape(-1, 3), intr, cam_pos, cam_rot)
    uv = uv.reshape(len(xy), -1, 2)
    front = (depth.reshape(len(xy), -1) > 0.02).all(axis=1)
    return np.concatenate([uv.min(axis=1), uv.max(axis=1)], axis=1), front


def mask_hits(boxes, mask, margin):
    """(N,) bool: some pixel of ``mask`` (H, W) lies inside each box grown by ``margin``."""
    h, w = mask.shape
    integral = np.zeros((h + 1, w + 1), np.int64)
    integral[1:, 1:] = np.cumsum(np.cumsum(mask, axis=0), axis=1)
    u0 = np.clip(np.floor(boxes[:, 0] - margin), 0, w).astype(int)
    v0 = np.clip(np.floor(boxes[:, 1] - margin), 0, h).astype(int)
    u1 = np.clip(np.ceil(boxes[:, 2] + margin) + 1, 0, w).astype(int)
    v1 = np.clip(np.ceil(boxes[:, 3] + margin) + 1, 0, h).astype(int)
    return (integral[v1, u1] - integral[v0, u1] - integral[v1, u0] + integral[v0, u0]) > 0


def _overlap(box, boxes, margin):
    if len(boxes) == 0:
        return np.zeros(0, bool)
    return ~((boxes[:, 2] + margin < box[0]) | (box[2] + margin < boxes[:, 0])
             | (boxes[:, 3] + margin < box[1]) | (box[3] + margin < boxes[:, 1]))


def candidate_positions(design: CalibrationDesign, rng, fix_xy, cam_pos, cam_rot, intr,
                        occupied=None, kind: int = KIND_OBJECT):
    """Jittered gaze-aligned grid of object (or container) positions around the
    fixation, filtered: on the table (the whole footprint), objects clear of the
    containers, the image footprint inside the image.

    ``occupied``: (H, W) bool image of what must not be covered (the containers, from
    a frame without objects). Returns positions, image boxes, sub-lattice ids and the
    number of positions dropped because they would overlap ``occupied``."""
    d = np.asarray(fix_xy) - np.asarray(cam_pos[:2])
    u = d / max(np.hypot(*d), 1e-9)
    lat = np.array([-u[1], u[0]])
    container = kind == KIND_CONTAINER
    s = design.cont_spacing if container else design.obj_spacing
    n = int(np.ceil(design.obj_reach / s))
    phase = rng.uniform(0.0, s, 2)
    k = np.arange(-n, n + 1) * s
    gd, gl = np.meshgrid(k + phase[0], k + phase[1], indexing="ij")
    ia, ib = np.meshgrid(np.arange(2 * n + 1), np.arange(2 * n + 1), indexing="ij")
    sub = (ia.ravel() % 3) * 3 + ib.ravel() % 3      # 9 interleaved sub-lattices, 3 spacings apart
    off = np.column_stack([gd.ravel(), gl.ravel()])
    off += rng.uniform(-design.obj_jitter, design.obj_jitter, off.shape) * s
    xy = np.asarray(fix_xy) + off[:, :1] * u + off[:, 1:] * lat
    r = (CONTAINER_SIZE / 2 if container else OBJECT_RADIUS) + design.table_margin
    on_table = ((xy[:, 0] >= TABLE_X[0] + r) & (xy[:, 0] <= TABLE_X[1] - r)
                & (xy[:, 1] >= TABLE_Y[0] + r) & (xy[:, 1] <= TABLE_Y[1] - r))
    clear = np.ones(len(xy), bool)
    for cxy in () if container else CONTAINER_XY.values():
        gap = np.maximum(np.abs(xy - cxy) - CONTAINER_SIZE / 2, 0.0)
        clear &= np.hypot(gap[:, 0], gap[:, 1]) > r
    keep = on_table & clear
    xy, sub = xy[keep], sub[keep]
    boxes, front = (container_boxes if container else object_boxes)(xy, intr, cam_pos, cam_rot)
    m = design.margin_px
    in_image = (front & (boxes[:, 0] >= m) & (boxes[:, 1] >= m)
                & (boxes[:, 2] <= intr.width - 1 - m) & (boxes[:, 3] <= intr.height - 1 - m))
    xy, boxes, sub = xy[in_image], boxes[in_image], sub[in_image]
    free = (np.ones(len(xy), bool) if occupied is None or len(xy) == 0
            else ~mask_hits(boxes, occupied, m))
    return xy[free], boxes[free], sub[free], int((~free).sum())


def pack_frames(boxes, order, max_per_frame, margin):
    """Greedy packing of candidates (in ``order``) into frames without footprint overlap."""
    remaining = list(order)
    frames = []
    while remaining:
        chosen, left = [], []
        chosen_boxes = np.zeros((0, 4))
        for i in remaining:
            if len(chosen) < max_per_frame and not _overlap(boxes[i], chosen_boxes, margin).any():
                chosen.append(i)
                chosen_boxes = np.vstack([chosen_boxes, boxes[i]])
            else:
                left.append(i)
        frames.append(chosen)
        remaining = left
    return frames


# ----------------------------------------------------------------------------
# The calibration run
# ----------------------------------------------------------------------------
def fixation_stream(seed: int, index: int) -> np.random.Generator:
    """The fixation's own generator: independent of every other fixation."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index),)))


def held_out_fixation(seed: int, index: int, holdout: float) -> bool:
    """Whether fixation ``index`` is held out: the first draw of its own stream (the
    simulator run draws its layout from the same stream after it)."""
    return bool(fixation_stream(seed, index).random() < holdout)


def sample_row(f, fr, held, camera_xyz, fixation_xyz, true_xy, det) -> dict:
    """One sample (a Samples row): a calibration entity placed at ``true_xy`` and its
    detection ``det`` (perception.estimate.Detection) in frame ``fr`` of fixation ``f``."""
    return {"fixation": f, "frame": fr, "held_out": held, "camera_xyz": camera_xyz, "fixation_xyz": fixation_xyz,
            "true_xy": true_xy, "estimate_xy": det.estimate_xy, "cut_by_border": det.cut_by_border,
            "pixel_count": det.pixel_count}


def fixation_digest_row(f, held, fixation_xyz, camera_xyz, f_rows) -> list:
    """The fixation's digest row (_DIGEST_COLUMNS) of its samples ``f_rows``."""
    used = [r for r in f_rows if not r["cut_by_border"]]
    err = np.mean([r["estimate_xy"] - r["true_xy"] for r in used], axis=0) if used else np.zeros(2)
    return [int(f), bool(held), len(used), len(f_rows) - len(used), *np.asarray(fixation_xyz)[:2].tolist(),
            *np.asarray(camera_xyz).tolist(), *err.tolist()]


def run_calibration(seed: int = DEFAULT_SEED, design: CalibrationDesign | None = None,
                    only_fixations=None, world: TableWorld | None = None,
                    log=None, kind: int = KIND_OBJECT,
                    depth_plane: str = DEFAULT_DEPTH_PLANE, bag=None) -> tuple[Samples, RunReport]:
    """Drive the simulator over the design for one entity ``kind`` (objects placed
    around the fixations, or the two containers moved there), its camera casting onto
    ``depth_plane``; returns the samples and a run report. The fixations (and so the
    gaze) are the same for both kinds and both planes. ``bag``
    (calibration_bag.CalibrationBagWriter): every calibration frame is written to it
    too, with what was placed where (``samples_from_bag`` fits the same model from it)."""
    if kind not in (KIND_OBJECT, KIND_CONTAINER):
        raise ValueError(f"kind must be {KIND_OBJECT} (object) or {KIND_CONTAINER} (container)")
    if depth_plane not in DEPTH_PLANES:
        raise ValueError(f"depth_plane must be one of {', '.join(DEPTH_PLANES)}, got {depth_plane!r}")
    container = kind == KIND_CONTAINER
    design = design or CalibrationDesign()
    own_world = world is None
    if world is None:
        from gaze_sim.world import TableWorld
        world = TableWorld()
    w = world
    report = RunReport()
    rows = []
    t0 = time.perf_counter()
    indices = range(design.n_fixations()) if only_fixations is None else sorted(set(only_fixations))
    cx = np.linspace(*design.fix_x, design.fix_nx + 1)
    cy = np.linspace(*design.fix_y, design.fix_ny + 1)
    try:
        for f in indices:
            if not 0 <= f < design.n_fixations():
                raise ValueError(f"fixation index {f} outside 0..{design.n_fixations() - 1}")
            rng = fixation_stream(seed, f)
            held = bool(rng.random() < design.holdout)     # = held_out_fixation(seed, f, design.holdout)
            # the container pass draws its layout from a stream of its own, after the same
            # hold-out and fixation draws, so both passes share fixations and hold-out
            layout_rng = fixation_stream(seed + 1_000_003, f) if container else rng
            i, j = divmod(f, design.fix_ny)
            w.reset(initial_objects=0, spawn_period=1e9, trial_length=condition_range("trial_length")[1], seed=0,
                    depth_plane=depth_plane)
            fix = None
            for _ in range(design.fix_tries):
                p = np.array([rng.uniform(cx[i], cx[i + 1]), rng.uniform(cy[j], cy[j + 1]), TABLE_Z])
                if w.look_at(p).accepted:
                    fix = p
                    break
            if fix is None:
                report.fixations_skipped.append(f)
                continue
            w.run_until(lambda: w.gaze_motion_done, 5.0)
            cam_pos, cam_rot = w.camera_pose()
            intr = w.camera.intrinsics
            if container:
                occupied = None                    # no objects in this pass
            else:
                occupied = w.capture().seg != 0    # the containers' pixels, to keep clear of
                report.frames += 1
            xy, boxes, sub, dropped = candidate_positions(design, layout_rng, fix[:2], cam_pos, cam_rot,
                                                          intr, occupied, kind)
            report.candidates_dropped += dropped
            # sub-lattice by sub-lattice (in a random order), shuffled within each: far-apart
            # objects first, so the greedy packing fills frames well
            order = np.lexsort((layout_rng.random(len(xy)), layout_rng.permutation(9)[sub]))
            pool: list[int] = [c.entity_id for c in w.containers()] if container else []
            frames = pack_frames(boxes, order, len(pool) if container else design.max_per_frame,
                                 design.margin_px)
            place = w.place_container if container else (lambda e, p: w.place_object(p, e))
            park = [(PARK_XY[0] - 0.5 * slot, PARK_XY[1]) for slot in range(len(pool))] if container else None
            f_rows = []
            for fr, chosen in enumerate(frames):
                while len(pool) < len(chosen):
                    pool.append(w.place_object(PARK_XY))
                for slot, ent in enumerate(pool):
                    place(ent, xy[chosen[slot]] if slot < len(chosen) else (park[slot] if park else PARK_XY))
                frame = w.capture()
                report.frames += 1
                cam = frame.camera_position
                if bag is not None:
                    bag.write_frame(frame.rgb, frame.labels, frame.depth, frame.intrinsics, w.perception.lens_k1, cam,
                                    w.camera_quaternion(), f, fix,
                                    [(kind, pool[slot], xy[c]) for slot, c in enumerate(chosen)])
                det = {d.entity_id: d for d in frame.detections if d.kind == kind}
                for slot, c in enumerate(chosen):
                    d = det.get(pool[slot])
                    if d is None:
                        report.missed += 1
                        continue
                    f_rows.append(sample_row(f, fr, held, cam, fix, xy[c], d))
                parked = set(pool[len(chosen):]) & set(det)
                if parked:
                    raise RuntimeError(f"parked calibration entities {parked} are in view")
            rows.extend(f_rows)
            report.fixations_run += 1
            report.digest_rows.append(fixation_digest_row(f, held, fix, cam_pos, f_rows))
            if log is not None and report.fixations_run % 50 == 0:
                print(f"[calibrate] {report.fixations_run} fixations, {report.frames} frames, "
                      f"{len(rows)} samples, {time.perf_counter() - t0:.0f} s", file=log, flush=True)
    finally:
        if own_world:
            w.close()
    report.seconds = time.perf_counter() - t0
    if not rows:
        return Samples.concat([]), report
    cols = {k: [r[k] for r in rows] for k in Samples.FIELDS}
    return Samples.concat([cols]), report


#: default gate of the match of a detection to a placement (pixels): the nearest-both-ways
#: rule pairs them; the gate refuses the detection of something that was not placed (or
#: was placed elsewhere than written down). In the simulator's quick run (seed 7) a
#: full view's centroid lies within 4.7 px of its placement's projected centre, a 4 cm
#: object covers a disc 65 px across or more, and two placements are 81 px apart or more.
DEFAULT_MATCH_GATE_PX = 8.0


def placement_pixels(placements, intr, lens_k1: float, cam_pos, cam_rot, plane_z: dict):
    """Where each placement's centre (its kind's mid-height over its measured xy) appears in
    the image, through the perception's own lens model (the pinhole projection, then the
    radial distortion ``lens_k1``: what ``estimate.measure`` does to a silhouette's
    centroid), and whether it is in front of the camera."""
    if not placements:
        return np.zeros((0, 2)), np.zeros(0, bool)
    pts = np.array([[p.xy[0], p.xy[1], plane_z[p.kind]] for p in placements], float)
    uv, depth = project_points(pts, intr, cam_pos, cam_rot)
    return distort_pixels(uv, intr, lens_k1), depth > 0.0


def match_placements(detections, placements, kind: int, placement_uv, gate_px: float = DEFAULT_MATCH_GATE_PX):
    """Which detection of ``kind`` is which placed entity of ``kind`` (a real camera names
    none), in the image: each placement (its centre seen through the lens model,
    ``placement_uv``, from placement_pixels) takes the detection whose silhouette's centroid
    (``centroid_px``, the point the estimate is cast from) lies nearest, when the placement
    is also the detection's nearest and the two are within ``gate_px``. In the image, not
    on the table: there the table-plane cast's bias (up to 4-5 cm for a 6 cm object far from
    the camera) is as large as the spacing of two objects. Returns [(placement index,
    detection)] in the placements' order and the number of detections of ``kind`` left
    unmatched."""
    dets = [d for d in detections if d.kind == kind]
    idx = [i for i, p in enumerate(placements) if p.kind == kind]
    if not dets or not idx:
        return [], len(dets)
    seen = np.array([d.centroid_px for d in dets], float)
    placed = np.asarray(placement_uv, float)[idx]
    dist = np.hypot(*(placed[:, None, :] - seen[None, :, :]).transpose(2, 0, 1))     # (placements, detections)
    best_det, best_pl = dist.argmin(axis=1), dist.argmin(axis=0)
    pairs = [(idx[a], dets[b]) for a, b in enumerate(best_det)
             if best_pl[b] == a and dist[a, b] <= gate_px]
    return pairs, len(dets) - len(pairs)


def _optical_axis_on_table(cam_pos, cam_rot, table_z: float):
    """Where the optical axis meets the table plane: the fixation point of a bag that
    records none (the gaze fixates that point)."""
    axis = np.asarray(cam_rot)[:, 2]
    if axis[2] >= -1e-9:
        return None
    return np.asarray(cam_pos) + axis * (table_z - cam_pos[2]) / axis[2]


def samples_from_bag(frames, seed: int = DEFAULT_SEED, holdout: float = CalibrationDesign.holdout,
                     kind: int = KIND_OBJECT, depth_plane: str = DEFAULT_DEPTH_PLANE, segmenter: str = "labels",
                     gate_px: float = DEFAULT_MATCH_GATE_PX, log=None) -> tuple[Samples, RunReport]:
    """The samples of recorded calibration frames (calibration_bag.read_frames): each
    frame through perception.core.Perception (the node's core, ``segmenter``; k = 1, no
    hands, estimates cast onto ``depth_plane``), its detections of ``kind`` matched to
    the placements of ``kind`` (match_placements), the rows and the hold-out as the
    simulator run makes them (sample_row; held_out_fixation of the fixation's index).
    The frames of a fixation are numbered in stamp order among those with ``kind``."""
    from perception.core import Frame, Perception
    perception = Perception(segmenter=segmenter)
    perception.start_trial(0, depth_plane, 1.0, 0.0)
    fixed_containers = perception.containers_xy.copy()
    report = RunReport()
    rows, per_fix = [], {}
    t0 = time.perf_counter()
    for bf in frames:
        placed = [p for p in bf.placements if p.kind == kind]
        if not placed:
            continue
        cam_rot = rotation_of_quaternion(bf.camera_quaternion)
        fix = bf.fixation_point
        if fix is None:
            fix = _optical_axis_on_table(bf.camera_position, cam_rot, perception.geometry.table_z)
            if fix is None:
                raise ValueError(f"the frame at {bf.stamp_ns / 1e9:.9f} s records no fixation point and its "
                                 f"optical axis does not meet the table")
        f = bf.fixation_index
        if f is None:
            raise ValueError(f"the frame at {bf.stamp_ns / 1e9:.9f} s has no fixation index")
        if f not in per_fix:
            per_fix[f] = {"held": held_out_fixation(seed, f, holdout), "frames": 0, "rows": [],
                          "fix": np.asarray(fix, float), "cam": bf.camera_position}
        pf = per_fix[f]
        fr = pf["frames"]
        pf["frames"] += 1
        perception.lens_k1 = bf.lens_k1
        if segmenter == "colour":
            # the colour segmenter knows where the containers stand: where the world's geometry
            # puts them, or, in a frame that calibrates containers, where they were placed
            cont = [p.xy for p in bf.placements if p.kind == KIND_CONTAINER]
            perception.containers_xy = np.array(cont, float) if cont else fixed_containers
            perception.associator.reset(n_containers=len(perception.containers_xy))   # each view on its own
        frame = Frame(bf.stamp_ns / 1e9, bf.intrinsics, bf.camera_position, cam_rot, np.asarray(fix, float),
                      rgb=bf.rgb, labels=bf.labels, depth=bf.depth)
        dets = perception.detect(frame, with_noise=False)
        uv, _ = placement_pixels(bf.placements, bf.intrinsics, bf.lens_k1, bf.camera_position, cam_rot,
                                 perception.plane_z)
        pairs, unmatched = match_placements(dets, bf.placements, kind, uv, gate_px)
        report.frames += 1
        report.unmatched += unmatched
        report.missed += len(placed) - len(pairs)
        for i, d in pairs:
            row = sample_row(f, fr, pf["held"], bf.camera_position, pf["fix"], bf.placements[i].xy, d)
            rows.append(row)
            pf["rows"].append(row)
        if log is not None and report.frames % 500 == 0:
            print(f"[calibrate] {report.frames} frames, {len(rows)} samples, {time.perf_counter() - t0:.0f} s",
                  file=log, flush=True)
    report.fixations_run = len(per_fix)
    report.digest_rows = [fixation_digest_row(f, pf["held"], pf["fix"], pf["cam"], pf["rows"])
                          for f, pf in per_fix.items()]
    report.seconds = time.perf_counter() - t0
    if not rows:
        return Samples.concat([]), report
    return Samples.concat([{k: [r[k] for r in rows] for k in Samples.FIELDS}]), report


_SAMPLES_NOTE = {KIND_OBJECT: "objects only; detections cut by the image border excluded",
                 KIND_CONTAINER: "containers only (moved over the table, no objects); detections "
                                 "cut by the image border excluded"}


def fit_model(samples: Samples, report: RunReport, seed: int, design: CalibrationDesign,
              created_by: str = "gaze_offline.calibrate", cov_floor_m: float | None = None,
              kind: int = KIND_OBJECT, depth_plane: str = DEFAULT_DEPTH_PLANE, source: dict | None = None):
    """Fit the 405 cells on the training samples (default bin edges and fit settings of
    observation_model.py; azimuth / elevation edges = tertiles of the training gaze
    directions) and record the provenance, the baseline and the held-out validation.
    ``source``: where recorded samples came from (a bag: its file, segmenter, gate),
    recorded instead of the simulator's view."""
    from gaze_common.observation_model import DEFAULT_COV_FLOOR_M, GlobalGaussian, ObservationModel, loglik_gain
    train, valid = samples.fit_set(), samples.validation_set()
    floor = DEFAULT_COV_FLOOR_M if cov_floor_m is None else float(cov_floor_m)
    model = ObservationModel.fit(train.as_dict(), created_by=created_by, seed=int(seed),
                                 cov_floor_m=floor)
    baseline = GlobalGaussian.fit(train.as_dict())
    validation = {"n_held_out": len(valid)}
    if len(valid):
        validation.update(coverage95=model.coverage95(valid.as_dict()),
                          loglik_gain=loglik_gain(model, baseline, valid.as_dict()),
                          baseline_coverage95=baseline.coverage95(valid.as_dict()))
    rnd = lambda v: round(float(v), 7)   # noqa: E731  (um: the digest's resolution)
    model.meta.update(
        depth_plane=depth_plane,
        calibration={"design": {k: list(v) if isinstance(v, tuple) else v
                                for k, v in asdict(design).items()} if source is None
                     else {"holdout": design.holdout},          # a bag's views are its own
                     "view": (f"fov 60 x 40 deg, k = 1, lens_k1 = -0.4 (TrialConditions defaults), "
                              f"estimates cast onto the {depth_plane} plane") if source is None else
                             f"recorded (camera_info of each frame), k = 1, estimates cast onto the "
                             f"{depth_plane} plane",
                     "samples": _SAMPLES_NOTE[kind],
                     "seconds": round(report.seconds, 1), "frames": report.frames,
                     "fixations_run": report.fixations_run,
                     "fixations_skipped": report.fixations_skipped,
                     "n_recorded": len(samples), "n_cut": int(samples.cut_by_border.sum()),
                     "fixation_columns": list(_DIGEST_COLUMNS),
                     "fixations": [[r[0], bool(r[1]), r[2], r[3]] + [rnd(v) for v in r[4:]]
                                   for r in report.digest_rows],
                     **({} if source is None else {"source": source})},
        baseline_global_gaussian={"mean": baseline.mean.tolist(), "cov": baseline.cov.tolist(),
                                  "frame": "robot (x, y)"},
        validation=validation)
    return model, baseline, validation


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="calibrate_obsmodel", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--depth-plane", choices=DEPTH_PLANES, default=DEFAULT_DEPTH_PLANE,
                    help="the plane the camera casts its estimates onto (default %(default)s)")
    ap.add_argument("--seed", type=nonnegative_int, default=DEFAULT_SEED)
    ap.add_argument("--out", type=Path, default=None,
                    help="model JSON to write (default: the plane's shipped file in the source tree)")
    ap.add_argument("--samples-out", type=Path, default=None,
                    help="also write every recorded sample (with held_out / cut_by_border flags) "
                         "to this .npz")
    ap.add_argument("--quick", action="store_true", help="small run (3 x 4 fixations)")
    d = CalibrationDesign()
    ap.add_argument("--fix-nx", type=positive_int, help=f"fixation grid rows along x (default {d.fix_nx})")
    ap.add_argument("--fix-ny", type=positive_int, help=f"fixation grid columns along y (default {d.fix_ny})")
    ap.add_argument("--obj-spacing", type=positive_float, help=f"object grid spacing, m (default {d.obj_spacing})")
    ap.add_argument("--max-per-frame", type=positive_int, help=f"objects per frame (default {d.max_per_frame})")
    # 1 would hold every fixation out: nothing left to fit
    ap.add_argument("--holdout", type=float_in(0.0, 1.0, high_open=True),
                    help=f"held-out fraction of fixations (default {d.holdout})")
    ap.add_argument("--only-fixations", type=list_of(nonnegative_int), default=None,
                    help="comma-separated fixation indices: run only these (same samples as the full run)")
    ap.add_argument("--cov-floor-m", type=positive_float, default=None,
                    help="eigenvalue floor of the cell covariances, as a std dev in m "
                         "(default: observation_model.DEFAULT_COV_FLOOR_M, 1 mm)")
    ap.add_argument("--no-model", action="store_true", help="record samples only, do not fit or write the model")
    ap.add_argument("--kind", choices=("both", "object", "container"), default="both",
                    help="which entities to calibrate (default both, a fresh file); 'object' or "
                         "'container' replaces only that part of the existing --out file")
    bag = ap.add_argument_group("calibration bags (docs/bridge.md, 'Calibration bags')")
    bag.add_argument("--bag-out", type=Path, default=None, metavar="DIR",
                     help="also write every calibration frame of the simulator run (image, label image, "
                          "depth, camera info, camera pose, placements with the fixation) to this bag folder "
                          "(must not exist)")
    bag.add_argument("--from-bag", type=Path, default=None, metavar="BAG",
                     help="fit from a recorded bag (folder or .mcap) instead of running the simulator: "
                          "every frame with placements through perception.core, detections matched to "
                          "the placements")
    bag.add_argument("--placements", type=Path, default=None, metavar="FILE",
                     help="with --from-bag: a YAML file of placements per time span, used instead of "
                          "the bag's /calibration/placements")
    bag.add_argument("--segmenter", choices=("labels", "colour"), default="labels",
                     help="with --from-bag: labels (the bag's /camera/labels) or colour (the RGB image "
                          "alone, as on a real robot); default %(default)s")
    bag.add_argument("--match-gate-px", type=positive_float, default=None, metavar="PX",
                     help=f"with --from-bag: farthest a detection's centroid may lie from the placement it "
                          f"is matched to, in the image (px; default {DEFAULT_MATCH_GATE_PX})")
    return ap


def parse_args(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.from_bag is None:
        for name in ("placements", "match_gate_px"):
            if getattr(args, name) is not None:
                ap.error(f"--{name.replace('_', '-')} needs --from-bag")
        if args.segmenter != "labels":
            ap.error("--segmenter needs --from-bag (the simulator run detects with its label image)")
    else:
        given = [f"--{k.replace('_', '-')}" for k in ("bag_out", "only_fixations", "fix_nx", "fix_ny",
                                                      "obj_spacing", "max_per_frame")
                 if getattr(args, k) is not None] + (["--quick"] if args.quick else [])
        if given:
            ap.error(f"{', '.join(given)}: the simulator run's options, not --from-bag's (a bag's views are "
                     f"its own; --seed and --holdout choose the held-out fixations)")
        if args.out is None and not args.no_model:
            ap.error("--from-bag needs --out (a bag's model does not replace the shipped file)")
    if args.bag_out is not None and args.bag_out.exists():
        ap.error(f"--bag-out {args.bag_out} exists (a bag is written to a new folder)")
    n = design_from_args(args).n_fixations()
    if args.only_fixations and max(args.only_fixations) >= n:
        ap.error(f"--only-fixations: index {max(args.only_fixations)} is outside the design's 0..{n - 1}")
    return args


def design_from_args(args) -> CalibrationDesign:
    design = CalibrationDesign.quick() if args.quick else CalibrationDesign()
    over = {k: getattr(args, k) for k in ("fix_nx", "fix_ny", "obj_spacing", "max_per_frame", "holdout")
            if getattr(args, k) is not None}
    return replace(design, **over)


def samples_path(path: Path, kind: int) -> Path:
    """--samples-out for objects; containers' samples beside it with a _container suffix."""
    path = Path(path)
    return path if kind == KIND_OBJECT else path.with_name(f"{path.stem}_container{path.suffix}")


def save_samples(path: Path, samples: Samples, seed: int, design: CalibrationDesign,
                 depth_plane: str = DEFAULT_DEPTH_PLANE) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, seed=np.int64(seed), design=str(asdict(design)), depth_plane=depth_plane,
                        **samples.as_dict())
    return path


def main(argv=None) -> int:
    args = parse_args(argv)
    design = design_from_args(args)
    only = args.only_fixations
    kinds = {"both": (KIND_OBJECT, KIND_CONTAINER), "object": (KIND_OBJECT,),
             "container": (KIND_CONTAINER,)}[args.kind]
    plane = args.depth_plane
    out = args.out if args.out is not None else default_out_path(plane)
    err = sys.stderr
    base = None
    if args.kind != "both" and not args.no_model:
        from gaze_common.observation_model import ObservationModel
        try:
            base = ObservationModel.load(out, depth_plane=plane)   # the part not recalibrated is kept
        except (OSError, ValueError) as exc:
            print(f"[calibrate] --kind {args.kind} updates an existing model file: {exc}", file=err)
            return 2
    models = {}
    reader = source = bag = None
    if args.from_bag is not None:
        from gaze_offline.calibration_bag import CalibrationBagError, read_frames
        gate = DEFAULT_MATCH_GATE_PX if args.match_gate_px is None else args.match_gate_px
        try:      # every frame is checked here, before anything is fitted or written
            reader = read_frames(args.from_bag, args.segmenter, args.placements)
        except CalibrationBagError as exc:
            print(f"[calibrate] {exc}", file=err)
            return 2
        source = {"bag": Path(reader.path).name, "segmenter": args.segmenter, "match_gate_px": gate,
                  "placements": None if args.placements is None else Path(args.placements).name}
        print(f"[calibrate] bag {reader.path}: {len(reader)} frames with placements "
              f"({reader.skipped} images without), segmenter {args.segmenter}", file=err, flush=True)
    elif args.bag_out is not None:
        from gaze_offline.calibration_bag import CalibrationBagWriter
        bag = CalibrationBagWriter(args.bag_out)
    try:
        for kind in kinds:
            name = KIND_NAMES[kind]
            if reader is not None:
                print(f"[calibrate] {name}s, {plane} plane, from the bag: seed {args.seed} (hold-out)",
                      file=err, flush=True)
                try:
                    samples, report = samples_from_bag(reader, args.seed, design.holdout, kind, plane,
                                                       args.segmenter, gate, log=err)
                except ValueError as exc:
                    print(f"[calibrate] bag {reader.path}: {exc}", file=err)
                    return 2
                if not len(samples.fit_set()):
                    print(f"[calibrate] bag {reader.path}: no {name} samples to fit ({report.frames} frames "
                          f"with {name} placements, {len(samples)} samples)"
                          + ("; --kind object calibrates the objects alone" if kind == KIND_CONTAINER else ""),
                          file=err)
                    return 2
                print(f"[calibrate] {name}s: {report.seconds:.1f} s: {report.fixations_run} fixations, "
                      f"{report.frames} frames, {len(samples)} samples ({int(samples.cut_by_border.sum())} cut "
                      f"by the border, {report.missed} placements not matched, {report.unmatched} detections "
                      f"not matched), {len(samples.fit_set())} used for the fit, "
                      f"{len(samples.validation_set())} held out", file=err, flush=True)
            else:
                print(f"[calibrate] {name}s, {plane} plane: seed {args.seed}, {design.n_fixations()} fixation "
                      f"cells{'' if only is None else f' (only {len(only)})'}", file=err, flush=True)
                samples, report = run_calibration(args.seed, design, only, log=err, kind=kind, depth_plane=plane,
                                                  bag=bag)
                n_cut = int(samples.cut_by_border.sum())
                print(f"[calibrate] {name}s: {report.seconds:.1f} s: {report.fixations_run} fixations "
                      f"({len(report.fixations_skipped)} unreachable), {report.frames} frames, "
                      f"{len(samples)} samples ({n_cut} cut by the border, {report.missed} missed), "
                      f"{len(samples.fit_set())} used for the fit, {len(samples.validation_set())} held out",
                      file=err, flush=True)
            print(f"[calibrate] {name}s: samples digest {samples.digest()}", file=err)
            if args.samples_out is not None:
                path = save_samples(samples_path(args.samples_out, kind), samples, args.seed, design, plane)
                print(f"[calibrate] wrote {path}", file=err)
            if args.no_model:
                continue
            model, _, validation = fit_model(samples, report, args.seed, design, cov_floor_m=args.cov_floor_m,
                                             kind=kind, depth_plane=plane, source=source)
            print(f"[calibrate] {name}s: cells with data {int((model.fills == 'data').sum())}/405, "
                  f"with any sample {int((model.counts > 0).sum())}; held-out {validation}", file=err)
            models[kind] = model
    finally:
        if bag is not None:
            bag.close()
            print(f"[calibrate] wrote {bag.bag.folder} ({bag.frames} frames)", file=err)
    if args.no_model:
        return 0
    model = models.get(KIND_OBJECT, base)
    if KIND_OBJECT in models and base is not None:
        model.kind_models.update(base.kind_models)
    if KIND_CONTAINER in models:
        model.kind_models.pop("container", None)
        model.with_kind_model(KIND_CONTAINER, models[KIND_CONTAINER])
    path = model.save(out)
    print(f"[calibrate] wrote {path} ({path.stat().st_size / 1024:.0f} KiB)", file=err)
    return 0


if __name__ == "__main__":
    sys.exit(main())
