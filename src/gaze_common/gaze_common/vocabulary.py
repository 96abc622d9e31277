"""The project's one vocabulary: entity kinds, sides, options, strategies, depth
planes and the ranges of the trial conditions. ROS-free; every other module imports these names
instead of spelling them again. The trial conditions' names are derived from their table,
gaze_common.condition_table, where a new condition is added once (a new gaze strategy is a
plugin: gaze_common.strategy_registry).

The values match the messages in ``gaze_interfaces`` (``Detection.KIND_*``,
``TrialConditions``) and the paper's names (options of Sec. 2.3).
"""
from __future__ import annotations

from gaze_common import condition_table as _T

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
#: beliefs of negligible spread: round-robin gaze on perception ground_truth (the visual
#: memory reads the simulator's ground truth; any strategy can, with that condition);
#: a reserved value of TrialConditions.strategy beside the registered names
ORACLE = "oracle"
#: the spread (m, standard deviation) of the oracle's beliefs about the true positions
ORACLE_SPREAD_M = 1e-4

# -- trial conditions (gaze_common.condition_table: one entry each; these are derived) --
#: the camera's depth plane (TrialConditions.depth_plane): where the monocular estimate casts
#: the ray through the silhouette's centroid: "table", the table top, as the paper has it;
#: "mid_height", the plane at the entity's known mid-height, a reading that removes most of
#: the depth bias (docs/readings-and-departures.md). Each has its own observation model.
DEPTH_PLANES = _T.entry("depth_plane").choices
#: what the beliefs are made of (TrialConditions.perception): the camera's estimates (the
#: paper's), or the simulator's ground truth of every entity or of those detected so far
PERCEPTIONS = _T.entry("perception").choices
ESTIMATED, GROUND_TRUTH, GROUND_TRUTH_SEEN = PERCEPTIONS
DEFAULT_DEPTH_PLANE = _T.entry("depth_plane").default
#: the plane of results recorded before the condition existed (their rows lack it)
LEGACY_DEPTH_PLANE = _T.entry("depth_plane").before
#: (field, low, high), inclusive, SI units, of the numbers a TrialConditions message is held
#: to (the seed aside: SEED_RANGE is the command lines')
CONDITION_RANGES = tuple((e.name, e.low, e.high) for e in _T.TABLE if e.numeric and e.ranged and e.message_range)
#: how a gaze decision costs task time: free (lockstep: none), measured (the decision's
#: own wall time), fixed (decision_time_s, e.g. the paper's 0.65 s); '' in a message is free
DECISION_TIME_MODES = _T.entry("decision_time_mode").choices
#: how the arbiter searches the table (TrialConditions.search; '' in a message is raster):
#: the paper's systematic raster, or the discovery map (gaze_controller.discovery)
SEARCHES = _T.entry("search").choices
#: the status of a world's answer to a Fixate or ExecuteOption request, by wire value (the
#: constants of their responses, msg_defs/srv; docs/bridge.md): unset (0: a world that does not
#: set it), accepted, duplicate (a repeat for a decision point that has its answer: the
#: first stands), stale (answers an older decision point: ignored), refused (the world cannot
#: carry it out), no_trial, busy (the arm runs an option), aborted (cut off by a reset or the
#: trial's end). The reason text beside it is for humans; the nodes read the status only.
ANSWER_STATUSES = ("unset", "accepted", "duplicate", "stale", "refused", "no_trial", "busy", "aborted")
EXECUTORS = ("single", "events")   # rclpy executors a node can spin on (gaze_common.rosnode)
PAPER_DECISION_TIME_S = _T.entry("decision_time_s").default
SEED_RANGE = (_T.entry("seed").low, _T.entry("seed").high)
#: the paper's conditions (Sec. 3): threshold 1 cm, k = 1, FoV 60 x 40 deg, 5 minutes
DEFAULT_CONDITIONS = _T.defaults()


def condition_range(name: str) -> tuple:
    """(low, high) of a numeric trial condition."""
    e = next((e for e in _T.TABLE if e.name == name), None)
    if e is None or not e.ranged:
        raise KeyError(f"no range for trial condition {name!r}")
    return e.low, e.high
