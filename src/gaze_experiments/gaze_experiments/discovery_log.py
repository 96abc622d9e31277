"""The discovery map (search:=map) in rerun, without ROS: a coloured grid on the table.

:class:`DiscoveryMapLog` takes /gaze/discovery_map messages (gaze_interfaces/DiscoveryMap,
or any object with its fields) and logs, in the scene's sim time and trial subtree
(``P`` = ``trial_N``, :mod:`gaze_experiments.scene_log`)::

    P/world/discovery_map            Boxes3D: one flat box per cell where the map expects an
                                     unknown object, 2 mm above the table; transparent yellow
                                     (little) to opaque red (``full_per_m2`` or more expected
                                     objects per square metre); cleared when none is expected
    P/search/expected/<arm>          Scalars: expected unknown objects on each arm's side
"""
from __future__ import annotations

import numpy as np
import rerun as rr

ARMS = ("right", "left")
_LOW, _HIGH = np.array([255, 230, 60, 50], float), np.array([230, 30, 20, 230], float)


def map_cells(msg, full_per_m2: float = 100.0):
    """(centres (K, 3), half sizes (K, 3), colours (K, 4) uint8) of the cells with an
    expected unknown object; K may be 0."""
    nx, ny, cell = int(msg.nx), int(msg.ny), float(msg.cell_size)
    e = np.asarray(msg.expected_objects, dtype=float)
    if e.shape != (nx * ny,) or not np.all(np.isfinite(e)) or not cell > 0:
        raise ValueError(f"discovery map of {e.shape[0]} cells for nx {nx} x ny {ny}, cell {cell}")
    k = np.flatnonzero(e > 0.0)
    ix, iy = np.divmod(k, ny)
    centres = np.column_stack([float(msg.origin_x) + (ix + 0.5) * cell,
                               float(msg.origin_y) + (iy + 0.5) * cell,
                               np.full(len(k), float(msg.table_z) + 0.002)])
    half = np.tile([cell / 2, cell / 2, 0.0005], (len(k), 1))
    level = np.clip(e[k] / (cell * cell) / full_per_m2, 0.0, 1.0)[:, None]
    colours = (_LOW + (_HIGH - _LOW) * level).round().astype(np.uint8)
    return centres, half, colours


class DiscoveryMapLog:
    """Logs discovery maps into a :class:`~gaze_experiments.scene_log.SceneLog`'s recording."""

    def __init__(self, scene, full_per_m2: float = 100.0):
        self.scene = scene
        self.full_per_m2 = float(full_per_m2)

    def on_discovery_map(self, msg) -> None:
        if not self.scene._accept(msg.trial_id):
            return
        self.scene._at(msg.header.stamp)
        p = f"trial_{msg.trial_id}"
        centres, half, colours = map_cells(msg, self.full_per_m2)
        rec = self.scene.rec
        if len(centres):
            rec.log(f"{p}/world/discovery_map", rr.Boxes3D(centers=centres, half_sizes=half,
                                                           colors=colours, fill_mode="solid"))
        else:
            rec.log(f"{p}/world/discovery_map", rr.Clear(recursive=False))
        for arm in ARMS:
            rec.log(f"{p}/search/expected/{arm}", rr.Scalars(float(getattr(msg, f"expected_{arm}"))))
        self.scene._count("discovery_maps")
