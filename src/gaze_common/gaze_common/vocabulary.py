"""The project's one vocabulary: entity kinds, sides, options, strategies, depth
planes and the ranges of the trial conditions. ROS-free; every other module imports these names
instead of spelling them again, so a new condition is added here once (a new gaze
strategy is a plugin: gaze_common.strategy_registry).

The values match the messages in ``gaze_interfaces`` (``Detection.KIND_*``,
``TrialConditions``) and the paper's names (options of Sec. 2.3).
"""
from __future__ import annotations

import math

# -- entities ------------------------------------------------------------------
KIND_OBJECT = 0              # a cylinder to sort (Detection.KIND_OBJECT)
KIND_CONTAINER = 1           # a container, one per side (Detection.KIND_CONTAINER)
KINDS = (KIND_OBJECT, KIND_CONTAINER)
KIND_NAMES = {KIND_OBJECT: "object", KIND_CONTAINER: "container"}

# -- motor systems MS (REP-103: the right arm owns y < 0) --------------------------
SIDES = ("right", "left")    # also the order eq. 2 breaks ties in (the first arm wins)

# -- options of the per-arm SMDP, in the order every array of option values follows --
OPTIONS = ("moveToObject", "moveToTable", "moveToContainer", "graspObject", "releaseObject")
N_OPTIONS = len(OPTIONS)

# -- gaze strategies (TrialConditions.strategy) --------------------------------------
# The strategies are plugins (gaze_common.strategy_registry: entry points of group
# gaze_allocation.strategies); gaze_controller registers the built-in six.
#: the paper's reward-based model (eqs. 2-4; RUG in the authors' follow-up) and its
#: baselines: the default set of sweeps and of Fig. 3
PAPER_STRATEGIES = ("reward", "random", "round_robin")
#: not a gaze strategy: the task's upper bound, in which the arms act on ground-truth
#: beliefs of negligible spread (the visual memory reads the simulator's ground truth);
#: a reserved value of TrialConditions.strategy beside the registered names
ORACLE = "oracle"
#: the spread (m, standard deviation) of the oracle's beliefs about the true positions
ORACLE_SPREAD_M = 1e-4

# -- the camera's depth plane (TrialConditions.depth_plane) ------------------------
#: where the monocular estimate casts the ray through the silhouette's centroid:
#: "table", the table top, as the paper has it ("calculated using the plane of the
#: table to obtain an estimate of the depth"); "mid_height", the horizontal plane at the
#: entity's known mid-height, a reading that removes most of the depth bias
#: (docs/readings-and-departures.md). Each plane has its own observation model.
DEPTH_PLANES = ("table", "mid_height")
DEFAULT_DEPTH_PLANE = "table"
#: the plane of results recorded before the condition existed (their rows lack it)
LEGACY_DEPTH_PLANE = "mid_height"

# -- trial conditions: (field, low, high), inclusive, SI units -----------------------
CONDITION_RANGES = (("threshold", 0.001, 0.2),        # m, reach/grasp sensitivity
                    ("noise_factor", 1.0, 10.0),      # k
                    ("fov_horizontal", 0.05, 2.5),    # rad
                    ("fov_vertical", 0.05, 2.5),      # rad
                    ("trial_length", 1.0, 36000.0),   # s of sim time
                    ("initial_objects", 0, 20),
                    ("decision_time_s", 0.0, 10.0))   # s charged per gaze decision (mode fixed)
#: how a gaze decision costs task time: free (lockstep: none), measured (the decision's
#: own wall time), fixed (decision_time_s, e.g. the paper's 0.65 s); '' in a message is free
DECISION_TIME_MODES = ("free", "measured", "fixed")
#: how the arbiter searches the table (TrialConditions.search; '' in a message is raster):
#: the paper's systematic raster, or the discovery map (gaze_controller.discovery)
SEARCHES = ("raster", "map")
EXECUTORS = ("single", "events")   # rclpy executors a node can spin on (gaze_common.rosnode)
PAPER_DECISION_TIME_S = 0.65
SEED_RANGE = (0, 2 ** 31 - 1)
#: the paper's conditions (Sec. 3): threshold 1 cm, k = 1, FoV 60 x 40 deg, 5 minutes
DEFAULT_CONDITIONS = {"seed": 0, "threshold": 0.01, "noise_factor": 1.0,
                      "fov_horizontal": math.radians(60.0), "fov_vertical": math.radians(40.0),
                      "trial_length": 300.0, "initial_objects": 4, "strategy": "reward",
                      "decision_time_mode": "free", "decision_time_s": PAPER_DECISION_TIME_S,
                      "search": "raster", "depth_plane": DEFAULT_DEPTH_PLANE}


def condition_range(name: str) -> tuple:
    """(low, high) of a numeric trial condition."""
    for field, low, high in CONDITION_RANGES:
        if field == name:
            return low, high
    if name == "seed":
        return SEED_RANGE
    raise KeyError(f"no range for trial condition {name!r}")
