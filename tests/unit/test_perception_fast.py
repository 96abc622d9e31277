"""Issue 37's cheaper frame makes the very numbers of the code before it: the label image
(labels.relabel), the regions (labels.segment), the completion of partial views
(silhouette.fit_silhouette) and every Detection field (estimate.measure), bit for bit,
against the old code kept verbatim in _perception_reference.py, on synthetic frames
(overlapping discs at random depths, a held one, some cut by the border) and on frames
the simulator renders; and the camera's RGB is the bytes of pybullet's RGBA."""

import numpy as np
import pytest
from _perception_reference import reference_fit_silhouette, reference_measure, reference_relabel, reference_segment

from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT
from gaze_common.world_geometry import ICUB_TABLE
from perception import labels as L
from perception import shapes as S
from perception.estimate import measure
from perception.lens import intrinsics_from_fov, project_points
from perception.silhouette import fit_silhouette

INTR = intrinsics_from_fov(np.radians(60), np.radians(40), 320, 240)
CAM_POS = np.array([0.0, 0.0, 0.5])
CAM_ROT = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])   # looking straight down
SHAPES = S.outlines(ICUB_TABLE)
PLANE_Z = S.plane_z(ICUB_TABLE)


def bits(dets):
    """Every field of every detection, floats by their exact bits."""
    out = []
    for d in dets:
        row = []
        for k in d.__dataclass_fields__:
            v = getattr(d, k)
            row.append((v.dtype.str, v.tobytes()) if isinstance(v, np.ndarray)
                       else tuple(float.hex(x) for x in v) if isinstance(v, tuple) else (type(v).__name__, v))
        out.append(tuple(row))
    return out


def synthetic_frame(rng, n=6):
    """A label-code image of ``n`` discs (objects and containers, their ids random), each
    at its own depth, drawn far to near so that nearer ones hide farther ones, some cut by
    the border; with the depth buffer (nearer is smaller)."""
    h, w = INTR.height, INTR.width
    vv, uu = np.mgrid[0:h, 0:w]
    ids = rng.choice(np.arange(1, 40), n, replace=False)
    kinds = rng.choice([KIND_OBJECT, KIND_CONTAINER], n)
    codes = L.label_code(ids, kinds)
    lab = np.zeros((h, w), np.int32)
    depth = np.full((h, w), 0.99, np.float32)
    for i in np.argsort(-rng.uniform(0.5, 0.9, n)):      # far to near
        c = rng.uniform([-20, -20], [w + 20, h + 20])
        r = rng.uniform(6, 40)
        disc = (uu - c[0]) ** 2 + (vv - c[1]) ** 2 <= r * r
        lab[disc] = codes[i]
        depth[disc] = np.float32(0.5 + 0.01 * i)
    return lab, depth, codes


@pytest.mark.parametrize("seed", range(12))
def test_measure_makes_the_old_detections_on_synthetic_frames(seed):
    rng = np.random.default_rng(seed)
    lab, depth, codes = synthetic_frame(rng)
    known = codes if seed % 2 else None
    regions, ids, kinds = L.segment(lab, known)
    r0, i0, k0 = reference_segment(lab, known)
    assert regions.dtype == r0.dtype and np.array_equal(regions, r0)
    assert np.array_equal(ids, i0) and np.array_equal(kinds, k0)
    held = [int(rng.integers(1, len(ids) + 1))] if seed % 3 else []
    for k1, cast_z in ((0.0, None), (-0.4, 0.0)):
        for dep in (depth, None):
            new = measure(regions, ids, kinds, INTR, CAM_POS, CAM_ROT, PLANE_Z, k1, dep, held=held,
                          shapes=SHAPES, cast_z=cast_z)
            old = reference_measure(regions, ids, kinds, INTR, CAM_POS, CAM_ROT, PLANE_Z, k1, dep, held=held,
                                    shapes=SHAPES, cast_z=cast_z)
            assert bits(new) == bits(old)


@pytest.mark.parametrize("sliver", [3, 6, 10])
def test_measure_makes_the_old_detections_of_an_object_mostly_hidden(sliver):
    """An object hidden but for a sliver by a nearer container (held or not): its fit looks
    at the window of both, far wider than the sliver's (silhouette.fit_window)."""
    h, w = INTR.height, INTR.width
    vv, uu = np.mgrid[0:h, 0:w]
    codes = L.label_code([3, 8], [KIND_OBJECT, KIND_CONTAINER])
    lab = np.zeros((h, w), np.int32)
    depth = np.full((h, w), 0.99, np.float32)
    obj = (uu - 150) ** 2 + (vv - 120) ** 2 <= 16 ** 2
    cont = (uu - 150 - 16 - 60 + sliver) ** 2 + (vv - 118) ** 2 <= 60 ** 2
    lab[obj], depth[obj] = codes[0], 0.6
    lab[cont], depth[cont] = codes[1], 0.5
    regions, ids, kinds = L.segment(lab, codes)
    for held in ([], [2]):
        args = (regions, ids, kinds, INTR, CAM_POS, CAM_ROT, PLANE_Z, -0.4, depth)
        new, old = measure(*args, held=held, shapes=SHAPES), reference_measure(*args, held=held, shapes=SHAPES)
        assert bits(new) == bits(old)
        assert new[0].occluded == bool(held) and new[0].behind_entity != bool(held)


def test_the_synthetic_frames_hold_every_kind_of_partial_view():
    """The frames above test what they are meant to: views cut, hidden by the held disc,
    and behind another, each completed by a fit."""
    seen = set()
    for seed in range(12):
        rng = np.random.default_rng(seed)
        lab, depth, codes = synthetic_frame(rng)
        regions, ids, kinds = L.segment(lab, codes if seed % 2 else None)
        held = [int(rng.integers(1, len(ids) + 1))] if seed % 3 else []
        for d in measure(regions, ids, kinds, INTR, CAM_POS, CAM_ROT, PLANE_Z, 0.0, depth, held=held,
                         shapes=SHAPES):
            seen |= {k for k in ("cut_by_border", "occluded", "behind_entity") if getattr(d, k)}
    assert seen == {"cut_by_border", "occluded", "behind_entity"}


def test_relabel_and_segment_make_the_old_images_whatever_the_values():
    rng = np.random.default_rng(5)
    keys = np.array([-1, 2, 3, 7, 40])
    codes = L.label_code([5, 9, 1, 4, 2], [KIND_OBJECT, KIND_CONTAINER, KIND_OBJECT, KIND_OBJECT, KIND_CONTAINER])
    for values in (rng.integers(-3, 45, (24, 32)).astype(np.int32), rng.integers(-3, 45, (7, 5)),
                   rng.integers(0, 45, (6, 6)).astype(np.uint8),
                   rng.integers(-(1 << 20), 1 << 20, (16, 16)).astype(np.int32),     # too wide for a table
                   np.full((3, 4), 99, np.int32), np.zeros((0, 3), np.int32)):
        for k, c in ((keys, codes), (keys[:1], codes[:1]), ([], [])):
            new, old = L.relabel(values, k, c), reference_relabel(values, k, c)
            assert new.dtype == old.dtype and new.shape == old.shape and np.array_equal(new, old)
    # label images with codes of other kinds, unknown ids, two codes of one id (the search's case)
    lab = rng.choice(np.concatenate([codes, [0, 0, 0], L.label_code([5, 77], [KIND_CONTAINER, KIND_OBJECT])]),
                     (24, 32)).astype(np.int32)
    twin = np.concatenate([codes, L.label_code([5], [KIND_CONTAINER])])
    for known in (None, codes, codes[:2], twin):
        for img in (lab, lab.astype(np.int64)):
            new, old = L.segment(img, known), reference_segment(img, known)
            for a, b in zip(new, old):
                assert a.dtype == b.dtype and np.array_equal(a, b)


def test_fit_silhouette_makes_the_old_fit():
    """The fit on its window (what measure calls) and on the whole image: the old fit's
    position and centroid, bit for bit."""
    h = 0.05
    offsets = np.array([[sx * h, sy * h, dz] for sx in (-1, 1) for sy in (-1, 1) for dz in (-0.015, 0.015)])
    uu, vv = np.meshgrid(np.arange(320), np.arange(240))
    for true_xy in ([0.031, -0.012], [0.2, 0.05], [-0.05, 0.29]):      # the last ones cut by the border
        corners, _ = project_points(np.column_stack([np.add(true_xy, offsets[:, :2]), offsets[:, 2]]),
                                    INTR, CAM_POS, CAM_ROT)
        full = ((uu >= corners[:, 0].min()) & (uu <= corners[:, 0].max())
                & (vv >= corners[:, 1].min()) & (vv <= corners[:, 1].max()))
        hidden = full & (uu < np.median(uu[full]))
        for unknown in (hidden, np.zeros_like(full)):
            args = (full & ~hidden, unknown, offsets, np.add(true_xy, [0.015, -0.01]), 0.0, INTR, CAM_POS, CAM_ROT)
            (xy, c), (xy0, c0) = fit_silhouette(*args), reference_fit_silhouette(*args)
            assert xy.tobytes() == xy0.tobytes() and c.tobytes() == c0.tobytes()


def test_rendered_frames_make_the_old_images_and_detections(monkeypatch):
    """Frames the simulator renders (both depth planes, looks across the table and to its
    edges): the camera's RGB is pybullet's RGBA without its alpha, the label image and
    the detections are the old code's, and so is each one with a region taken as held."""
    import pybullet

    from gaze_sim.table_fill import fill_table
    from gaze_sim.world import TABLE_Z, TableWorld
    real, raw = pybullet.getCameraImage, {}

    def keep(*a, **kw):
        out = real(*a, **kw)
        raw["rgba"], raw["depth"], raw["seg"] = (np.array(a, copy=True) for a in out[2:5])
        return out

    monkeypatch.setattr(pybullet, "getCameraImage", keep)
    n_partial = n_frames = 0
    with TableWorld() as w:
        for seed, plane in ((3, "table"), (4, "mid_height")):
            w.reset(seed=seed, depth_plane=plane)
            for x, y in ((0.26, 0.0), (0.2, 0.25), (0.32, -0.3), (0.2, -0.2), (0.34, 0.3)):
                if not w.look_at([x, y, TABLE_Z]).accepted:
                    continue
                n_frames += 1
                w.run_until(lambda: w.gaze_motion_done, 3.0)
                pos, rot = w.camera_pose()
                rgb, seg, depth = w.camera.render(w.client, pos, rot, w.table_box)
                # the old conversion of pybullet's buffers: copies, the fill, numpy's strided RGB
                rgba0, seg0, depth0 = np.array(raw["rgba"]), np.array(raw["seg"]), np.array(raw["depth"])
                fill_table(rgba0, seg0, depth0, w.camera._rays, pos, rot, w.table_box, w.camera.near, w.camera.far)
                assert rgb.flags.c_contiguous and rgb.dtype == np.uint8
                assert np.array_equal(rgb, np.ascontiguousarray(rgba0[:, :, :3]))
                assert seg.tobytes() == seg0.tobytes() and depth.tobytes() == depth0.tobytes()
                bodies = sorted(w._body_entity)
                codes = w._label_codes(bodies)
                assert np.array_equal(L.relabel(seg, bodies, codes), reference_relabel(seg, bodies, codes))
                f = w.capture(with_noise=False)
                assert f.seg.dtype == np.int32
                assert np.array_equal(f.seg, np.where(f.labels > 0, f.labels & L.ID_MASK, 0))
                regions, ids, kinds = L.segment(f.labels, codes)
                r0, i0, k0 = reference_segment(f.labels, codes)
                assert np.array_equal(regions, r0) and np.array_equal(ids, i0) and np.array_equal(kinds, k0)
                p = w.perception
                cast = S.cast_plane_z(plane, ICUB_TABLE)
                for held in ([], *([r] for r in range(1, len(ids) + 1))):
                    args = (regions, ids, kinds, f.intrinsics, f.camera_position, f.camera_rotation, p.plane_z,
                            p.lens_k1, f.depth)
                    kw = {"held": held, "shapes": p.shapes, "cast_z": cast}
                    new, old = measure(*args, **kw), reference_measure(*args, **kw)
                    assert bits(new) == bits(old)
                    n_partial += sum(d.cut_by_border or d.occluded or d.behind_entity for d in new)
    assert n_frames >= 8 and n_partial > 10
