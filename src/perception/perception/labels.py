"""The ``labels`` segmenter: a simulator's label image, one entity per pixel, noiselessly.

Detection is noiseless in the paper: the simulator says which entity a pixel shows, as a
segmentation camera does (pybullet's mask, Gazebo's and Isaac's instance cameras). The
label image codes the entity and its kind in one 32-bit integer per pixel,

    code = entity_id + kind * 2**KIND_SHIFT        (0: no entity)

(instance and class in one channel, as instance cameras do), so that a label image is
all the segmenter needs: ``sensor_msgs/Image`` of encoding ``32SC1``. Entity ids are
below 2**24.
"""
from __future__ import annotations

import numpy as np

KIND_SHIFT = 24
ID_MASK = (1 << KIND_SHIFT) - 1
ENCODING = "32SC1"
#: relabel: the widest range of values looked up in a table (entries) rather than searched
LOOKUP_SPAN = 1 << 16


def label_code(entity_id, kind):
    """The label of an entity of a kind (arrays broadcast)."""
    entity_id = np.asarray(entity_id, dtype=np.int64)
    if np.any((entity_id <= 0) | (entity_id > ID_MASK)):
        raise ValueError(f"entity ids must be in 1..{ID_MASK}")
    return (entity_id + (np.asarray(kind, dtype=np.int64) << KIND_SHIFT)).astype(np.int32)


def relabel(values: np.ndarray, keys, codes) -> np.ndarray:
    """An image of ``codes[i]`` where ``values == keys[i]`` and 0 elsewhere (``keys``
    sorted): a simulator's mask of body ids as a label image.

    Integer values of a narrow range (body ids: -1 and a few dozen) are looked up in a
    table of that range, one gather; other values are searched among the keys."""
    keys = np.asarray(keys, dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int32)
    if len(keys) == 0:
        return np.zeros(values.shape, np.int32)
    values = np.asarray(values)
    exact = values.dtype.kind == "i" or (values.dtype.kind == "u" and values.dtype.itemsize < 8)  # in int64
    if values.size and exact and (np.diff(keys) > 0).all():
        lo, hi = int(values.min()), int(values.max())
        if hi - lo < LOOKUP_SPAN:
            table = np.zeros(hi - lo + 1, np.int32)
            inside = (keys >= lo) & (keys <= hi)
            table[keys[inside] - lo] = codes[inside]
            return table[values.astype(np.int64, copy=False) - lo]
    flat = values.ravel().astype(np.int64)
    pos = np.clip(np.searchsorted(keys, flat), 0, len(keys) - 1)
    return np.where(keys[pos] == flat, codes[pos], 0).reshape(values.shape).astype(np.int32)


def segment(label_image: np.ndarray, known=None):
    """Regions of a label image: ``(regions, ids, kinds)``, regions (H, W) int32 with
    region r (1..n) where entity ``ids[r - 1]`` (increasing) of kind ``kinds[r - 1]`` is
    seen, 0 elsewhere.

    ``known`` (codes, optional): the entities that may be seen; a pixel of another code
    is no entity (the simulator knows its entities: this skips a sort of the image).
    Without it every code in the image is a region.
    """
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
    if lab.dtype.kind == "i" and len(np.unique(ids)) == len(ids) and ids.min() > 0 and ids.max() < LOOKUP_SPAN:
        return _regions_by_id(lab, codes, ids), ids, kinds
    by_code = np.argsort(codes, kind="stable")
    region = relabel(lab, codes[by_code], by_code + 1)     # region r = rank by entity id
    return region, ids, kinds


def _regions_by_id(lab, codes, ids) -> np.ndarray:
    """``segment``'s region image where every code has its own entity id (``ids``
    increasing, small): a pixel's region is looked up by its code's id bits, and kept
    where its whole code is the one of that id (a code of an unknown kind, or of an id
    beyond the table, clipped onto its last entry, is no entity): two gathers instead
    of a search of the codes."""
    region_of = np.zeros(int(ids[-1]) + 1, np.int32)
    i32 = np.iinfo(np.int32)
    wide = codes.min() < i32.min or codes.max() > i32.max          # a label image's codes are int32
    code_of = np.zeros(int(ids[-1]) + 1, np.int64 if wide else np.int32)
    region_of[ids] = np.arange(1, len(ids) + 1)
    code_of[ids] = codes
    pid = lab & ID_MASK if lab.dtype == np.int32 else lab.astype(np.int64) & ID_MASK   # signed ints
    region = np.take(region_of, pid, mode="clip")
    return np.where(np.take(code_of, pid, mode="clip") == lab, region, 0).astype(np.int32, copy=False)
