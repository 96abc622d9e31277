"""Loopback-only DDS settings that every process of the graph applies before rclpy.init().

Unset, rclpy multicasts discovery traffic off the machine at once. Each node's
``main()`` calls :func:`ensure_localhost` first. It uses ``setdefault`` so that a
user who deliberately exports other values (a real robot network) keeps them.
No rclpy import here: importing this module must not start DDS.
"""
import os
from pathlib import Path

PROFILE_FILE = Path(__file__).resolve().parent / "config" / "fastdds_localhost.xml"

LOCALHOST_DEFAULTS = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE_FILE),
    "FASTDDS_DEFAULT_PROFILES_FILE": str(PROFILE_FILE),
}


def ensure_localhost(environ=None):
    """Set the loopback-only DDS defaults in ``environ`` (os.environ by default).

    Returns the dict of the values now in force, for logging.
    """
    env = os.environ if environ is None else environ
    for key, value in LOCALHOST_DEFAULTS.items():
        env.setdefault(key, value)
    return {key: env[key] for key in LOCALHOST_DEFAULTS}
