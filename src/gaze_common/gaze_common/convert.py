"""Conversions between gaze_interfaces messages and the cores' numpy types.

Flat float64 arrays are assigned through ``array.array('d', nd.tobytes())`` (about
2 us) rather than from numpy or lists (about 130 us), as measured on these machines.
Importing message classes does not start DDS; nothing here imports rclpy.
"""
from array import array

import numpy as np

KIND_OBJECT = 0
KIND_CONTAINER = 1
KIND_NAMES = {KIND_OBJECT: "object", KIND_CONTAINER: "container"}
#: Trial conditions accepted by every node (the simulator refuses others at reset).
CONDITION_RANGES = (("threshold", 0.001, 0.2), ("noise_factor", 1.0, 10.0),
                    ("fov_horizontal", 0.05, 2.5), ("fov_vertical", 0.05, 2.5),
                    ("trial_length", 1.0, 36000.0), ("initial_objects", 0, 20))
STRATEGIES = ("reward", "random", "round_robin")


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


def conditions_reason(c, check_trial_id=True):
    """None if a TrialConditions message is acceptable, else the first reason it is not."""
    if not all(np.isfinite([getattr(c, name) for name, _, _ in CONDITION_RANGES])):
        return "conditions must be finite numbers"
    for name, lo, hi in CONDITION_RANGES:
        value = getattr(c, name)
        if not lo <= value <= hi:
            return f"{name} must be in [{lo}, {hi}], got {value}"
    if c.strategy not in STRATEGIES:
        return f"strategy must be one of {', '.join(STRATEGIES)}, got {c.strategy[:40]!r}"
    if check_trial_id and c.trial_id == 0:
        return "trial_id 0 means no trial"
    return None


def belief_arrays(msg):
    """(particles (N, 2), weights (N,)) of a Belief message, or a reason it is malformed."""
    particles = np.frombuffer(msg.particles, dtype=np.float64) if isinstance(
        msg.particles, array) else np.asarray(msg.particles, dtype=np.float64)
    weights = np.frombuffer(msg.weights, dtype=np.float64) if isinstance(
        msg.weights, array) else np.asarray(msg.weights, dtype=np.float64)
    n = weights.shape[0]
    if n == 0 or particles.shape[0] != 2 * n:
        return None, None, f"entity {msg.entity_id}: {particles.shape[0]} particle values for {n} weights"
    if not (np.all(np.isfinite(particles)) and np.all(np.isfinite(weights))
            and np.all(weights >= 0) and weights.sum() > 0):
        return None, None, f"entity {msg.entity_id}: non-finite or negative particles/weights"
    return particles.reshape(n, 2), weights, None
