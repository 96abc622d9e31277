"""What perception knows of each kind: its outline and mid-height, from the world's geometry.

The robot knows the sizes of the task's objects and containers (the world announces them
with every trial: TrialConditions.world, gaze_common.world_geometry). Perception uses them
to complete partial views (``silhouette.fit_silhouette``) and, at the depth plane
``mid_height``, to cast an estimate onto the entity's mid-height instead of the table top.
"""
from __future__ import annotations

import numpy as np

from gaze_common.vocabulary import DEPTH_PLANES, KIND_CONTAINER, KIND_OBJECT
from gaze_common.world_geometry import ICUB_TABLE, WorldGeometry


def plane_z(geometry: WorldGeometry = ICUB_TABLE) -> dict:
    """{kind: z} each kind's known mid-height: where its outline is centred, and the plane
    its estimates are cast onto at the depth plane ``mid_height``."""
    g = geometry
    return {KIND_OBJECT: g.table_z + g.object_height / 2, KIND_CONTAINER: g.table_z + g.container_height / 2}


def cast_plane_z(depth_plane: str, geometry: WorldGeometry = ICUB_TABLE):
    """The z estimates are cast onto at a trial's ``depth_plane``: the table top
    (``table``, the paper's: the 3D locations "are calculated using the plane of the
    table"), or None: each entity's mid-height (``plane_z``, ``mid_height``)."""
    if depth_plane not in DEPTH_PLANES:
        raise ValueError(f"depth_plane must be one of {', '.join(DEPTH_PLANES)}, got {depth_plane!r}")
    return geometry.table_z if depth_plane == "table" else None


def outline(kind: int, geometry: WorldGeometry = ICUB_TABLE) -> np.ndarray:
    """Outline points (M, 3) of an entity relative to (x, y, plane_z[kind]): the rims of a
    cylinder, the corners of a box; their projections' convex hull is its silhouette."""
    g = geometry
    if kind == KIND_OBJECT:
        a = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
        ring = np.column_stack([g.object_radius * np.cos(a), g.object_radius * np.sin(a)])
        return np.vstack([np.column_stack([ring, np.full(len(a), dz)])
                          for dz in (-g.object_height / 2, g.object_height / 2)])
    h = g.container_size / 2
    return np.array([[sx * h, sy * h, dz] for sx in (-1, 1) for sy in (-1, 1)
                     for dz in (-g.container_height / 2, g.container_height / 2)])


def outlines(geometry: WorldGeometry = ICUB_TABLE) -> dict:
    """{kind: outline} of both kinds (``estimate.measure``'s ``shapes``)."""
    return {k: outline(k, geometry) for k in (KIND_OBJECT, KIND_CONTAINER)}
