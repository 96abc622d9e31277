"""The world's table-top layout and spawn rules, defined once. ROS-free.

The simulator builds its world from these numbers and announces them with every trial
(TrialConditions.world, gaze_interfaces/WorldGeometry); the gaze arbiter (the table search,
the spawn prior of ``search:=map``) and the arm executives (the table position of
moveToTable) plan with the announced numbers, so that no node keeps a copy that could
disagree with the world (a robot's bridge announces its own table). Metres, the robot
frame ``base`` (REP-103: x forward, y left, z up; the right arm owns y < 0).

The paper's task (Nunez-Varela et al., SAB 2012, Sec. 3) fixes the roles, not the numbers:
objects appear on the table (every minute and after every placement, Sec. 3) and each arm
carries those on its side to its container. These are the numbers of our iCub world
(docs/model.md, "The world").
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class WorldGeometry:
    table_x_min: float = 0.12
    table_x_max: float = 0.52
    table_y_min: float = -0.45
    table_y_max: float = 0.45
    table_z: float = -0.12               # the table top, 12 cm below the iCub root
    object_radius: float = 0.02          # objects: cylinders
    object_height: float = 0.06
    container_size: float = 0.10         # containers: square trays of this side
    container_height: float = 0.03
    right_container_x: float = 0.26      # each arm's container centre on the table top
    right_container_y: float = -0.30
    left_container_x: float = 0.26
    left_container_y: float = 0.30
    spawn_x_min: float = 0.22            # each side's spawn rectangle (|y|: y < 0 on the right)
    spawn_x_max: float = 0.30
    spawn_abs_y_min: float = 0.04
    spawn_abs_y_max: float = 0.22
    spawn_period_s: float = 60.0         # a new object every this many sim s
    spawn_per_placement: float = 1.0     # and this many after every placement
    max_objects_on_table: int = 8        # no spawn while this many objects lie on the table

    @property
    def table_centre(self):
        return ((self.table_x_min + self.table_x_max) / 2, (self.table_y_min + self.table_y_max) / 2)

    @property
    def table_size(self):
        return (self.table_x_max - self.table_x_min, self.table_y_max - self.table_y_min)

    def container_xy(self, side: str):
        return (getattr(self, f"{side}_container_x"), getattr(self, f"{side}_container_y"))

    def as_dict(self) -> dict:
        return asdict(self)

    def msg_fields(self) -> dict:
        """The gaze_interfaces/WorldGeometry fields (WorldGeometry(**g.msg_fields()))."""
        return asdict(self)

    def reason(self):
        """None if the layout is usable, else why not (the first reason)."""
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                return f"world.{f.name} must be a finite number, got {v!r}"
        for lo, hi in (("table_x_min", "table_x_max"), ("table_y_min", "table_y_max"),
                       ("spawn_x_min", "spawn_x_max"), ("spawn_abs_y_min", "spawn_abs_y_max")):
            if not getattr(self, lo) < getattr(self, hi):
                return f"world.{lo} must be < world.{hi}, got {getattr(self, lo)} and {getattr(self, hi)}"
        for name in ("object_radius", "object_height", "container_size", "container_height", "spawn_period_s"):
            if getattr(self, name) <= 0:
                return f"world.{name} must be > 0, got {getattr(self, name)}"
        if self.spawn_abs_y_min < 0 or self.spawn_per_placement < 0 or self.max_objects_on_table < 0:
            return "world.spawn_abs_y_min, world.spawn_per_placement and world.max_objects_on_table must be >= 0"
        return None

    @classmethod
    def of_msg(cls, msg) -> "WorldGeometry":
        """The layout a gaze_interfaces/WorldGeometry message (or any object with its fields)
        announces."""
        return cls(**{f.name: (int if f.name == "max_objects_on_table" else float)(getattr(msg, f.name))
                      for f in fields(cls)})


#: the world of gaze_sim (and the default of every consumer before a trial announces one)
ICUB_TABLE = WorldGeometry()
