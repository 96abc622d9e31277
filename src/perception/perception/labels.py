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


def label_code(entity_id, kind):
    """The label of an entity of a kind (arrays broadcast)."""
    entity_id = np.asarray(entity_id, dtype=np.int64)
    if np.any((entity_id <= 0) | (entity_id > ID_MASK)):
        raise ValueError(f"entity ids must be in 1..{ID_MASK}")
    return (entity_id + (np.asarray(kind, dtype=np.int64) << KIND_SHIFT)).astype(np.int32)


def relabel(values: np.ndarray, keys, codes) -> np.ndarray:
    """An image of ``codes[i]`` where ``values == keys[i]`` and 0 elsewhere (``keys``
    sorted): a simulator's mask of body ids as a label image."""
    keys = np.asarray(keys, dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int32)
    if len(keys) == 0:
        return np.zeros(values.shape, np.int32)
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
    by_code = np.argsort(codes, kind="stable")
    region = relabel(lab, codes[by_code], by_code + 1)     # region r = rank by entity id
    return region, ids, kinds
