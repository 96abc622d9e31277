"""Conversions between gaze_interfaces messages and the cores' numpy types.

Flat float64 arrays are assigned through ``array.array('d', nd.tobytes())`` (about
2 us) rather than from numpy or lists (about 130 us), as measured on these machines.
Importing message classes does not start DDS; nothing here imports rclpy.
"""
from array import array

import numpy as np

from gaze_common import condition_table
from gaze_common.vocabulary import KIND_NAMES, N_OPTIONS, condition_range

#: Positions in messages (robot frame) farther than this from the robot are refused:
#: the iCub's table top lies within 1 m, so anything beyond is a fault, not a place.
MAX_RANGE_M = 10.0
#: Q-values (sums of -1 per option, discounted) beyond this are not Q-values.
MAX_ABS_Q = 1e6


def flat(nd) -> array:
    """A numpy array as the array.array('d') that rosidl takes for float64[] fields."""
    return array("d", np.ascontiguousarray(nd, dtype=np.float64).tobytes())


def time_to_s(stamp) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_time(t: float):
    from builtin_interfaces.msg import Time
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def ns_to_time(ns: int):
    """builtin_interfaces/Time of integer nanoseconds (a system clock's ``time.time_ns()``)."""
    from builtin_interfaces.msg import Time
    return Time(sec=int(ns) // 1_000_000_000, nanosec=int(ns) % 1_000_000_000)


def time_to_ns(stamp) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (exact: no float seconds)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def point_xyz(point) -> np.ndarray:
    return np.array([point.x, point.y, point.z], dtype=float)


def to_point(xyz):
    from geometry_msgs.msg import Point
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def belief_msg(entity_id, kind, particles, weights, mean, cov, ess, last_seen_s):
    from gaze_interfaces.msg import Belief
    msg = Belief(entity_id=int(entity_id), kind=int(kind), mean_x=float(mean[0]),
                 mean_y=float(mean[1]), effective_sample_size=float(ess),
                 last_seen=s_to_time(max(0.0, last_seen_s)))
    msg.covariance = np.asarray(cov, dtype=float).reshape(4)
    msg.particles = flat(particles)
    msg.weights = flat(weights)
    return msg


def point_reason(point, what):
    """None if a geometry_msgs/Point is finite and within MAX_RANGE_M, else why not."""
    xyz = (point.x, point.y, point.z)
    if not all(np.isfinite(xyz)):
        return f"{what} {xyz} is not finite"
    if max(abs(v) for v in xyz) > MAX_RANGE_M:
        return f"{what} {xyz} is more than {MAX_RANGE_M:g} m from the robot"
    return None


def conditions_reason(c, check_trial_id=True):
    """None if a TrialConditions message is acceptable, else the first reason it is not:
    the table's ranges and choices (gaze_common.condition_table.message_reason; '' is
    the default of the conditions whose entry says so, refused for the depth plane: a
    client that does not set it was written for another camera)."""
    why = condition_table.message_reason(c)
    if why:
        return why
    if check_trial_id and c.trial_id == 0:
        return "trial_id 0 means no trial"
    if check_trial_id and getattr(c, "world", None) is not None:
        # the world's layout, announced with the trial (a reset request's is the world's to set)
        return world_of_msg(c.world).reason()
    return None


def world_of_msg(msg):
    """The gaze_common.world_geometry.WorldGeometry a gaze_interfaces/WorldGeometry announces."""
    from gaze_common.world_geometry import WorldGeometry
    return WorldGeometry.of_msg(msg)


def world_msg(g):
    """The gaze_interfaces/WorldGeometry of a WorldGeometry ``g``."""
    from gaze_interfaces.msg import WorldGeometry as WorldGeometryMsg
    return WorldGeometryMsg(**g.msg_fields())


def search_of(c) -> str:
    """The search a TrialConditions message asks for ("" means "raster")."""
    return condition_table.message_value(c, "search")


def conditions_msg(c):
    """The TrialConditions message of conditions ``c`` (any object with the table's names as
    attributes: gaze_experiments.conditions.Conditions, another message)."""
    from gaze_interfaces.msg import TrialConditions
    return TrialConditions(**condition_table.message_fields(c))


def conditions_of_msg(msg) -> dict:
    """{condition: value} of a TrialConditions message, '' read as what it means and an
    implied condition as its value (condition_table.settled: the oracle's perception is
    ground_truth). ValueError for a message message_reason refuses that way."""
    return condition_table.settled({e.name: condition_table.message_value(msg, e.name)
                                    for e in condition_table.TABLE})


def arm_status_reason(msg, arm):
    """None if an ArmStatus received on ``arm``'s topic is sound, else why not."""
    if msg.arm != arm:
        return f"status on the {arm} arm's topic says arm {msg.arm[:40]!r}"
    if not (len(msg.q_values) == len(msg.option_targets) == len(msg.option_admissible) == N_OPTIONS):
        return f"option arrays must have {N_OPTIONS} entries"
    lo, hi = condition_range("threshold")
    if not (np.isfinite(msg.threshold) and lo <= msg.threshold <= hi):
        return f"threshold {msg.threshold} m is not in [{lo}, {hi}]"
    q = np.asarray(msg.q_values, dtype=float)
    if not np.all((q == -np.inf) | (np.isfinite(q) & (np.abs(q) <= MAX_ABS_Q))):
        return f"Q-values must be within +-{MAX_ABS_Q:g} (or -inf: inadmissible), got {q.tolist()}"
    v = float(msg.object_value)
    if not (v == -np.inf or (np.isfinite(v) and abs(v) <= MAX_ABS_Q)):
        return f"object_value must be within +-{MAX_ABS_Q:g} (or -inf), got {v}"
    return None


def beliefs_from_msg(msg):
    """[(entity_id, kind, particles (N, 2), weights (N,))] of a Beliefs message, and the
    reasons the beliefs left out were refused (each names its entity)."""
    out, reasons, seen = [], [], set()
    for b in msg.beliefs:
        particles, weights, reason = belief_arrays(b)
        if reason is None and b.entity_id in seen:
            reason = f"entity {b.entity_id}: a second belief in the same message"
        if reason:
            reasons.append(reason)
            continue
        seen.add(b.entity_id)
        out.append((int(b.entity_id), int(b.kind), particles, weights))
    return out, reasons


def belief_arrays(msg):
    """(particles (N, 2), weights (N,)) of a Belief message, or a reason it is malformed:
    id 0 or an unknown kind, 2N particle values for N weights, finite values within
    MAX_RANGE_M, non-negative weights of a positive finite sum."""
    if msg.entity_id == 0:
        return None, None, "entity 0: id 0 means none"
    if msg.kind not in KIND_NAMES:
        return None, None, f"entity {msg.entity_id}: unknown kind {msg.kind}"
    particles = np.frombuffer(msg.particles, dtype=np.float64) if isinstance(
        msg.particles, array) else np.asarray(msg.particles, dtype=np.float64)
    weights = np.frombuffer(msg.weights, dtype=np.float64) if isinstance(
        msg.weights, array) else np.asarray(msg.weights, dtype=np.float64)
    n = weights.shape[0]
    if n == 0 or particles.shape[0] != 2 * n:
        return None, None, f"entity {msg.entity_id}: {particles.shape[0]} particle values for {n} weights"
    if not (np.all(np.isfinite(particles)) and np.all(np.isfinite(weights))):
        return None, None, f"entity {msg.entity_id}: non-finite particles or weights"
    if not np.all(weights >= 0):
        return None, None, f"entity {msg.entity_id}: negative weights"
    with np.errstate(over="ignore"):
        total = weights.sum()
    if not (np.isfinite(total) and total > 0):
        return None, None, f"entity {msg.entity_id}: weights sum to {total}, not a positive number"
    if np.abs(particles).max() > MAX_RANGE_M:
        return None, None, f"entity {msg.entity_id}: particles more than {MAX_RANGE_M:g} m from the robot"
    return particles.reshape(n, 2), weights, None
