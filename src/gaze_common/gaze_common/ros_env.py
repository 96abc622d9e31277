"""Loopback-only DDS settings that every process of the graph applies before rclpy.init().

Unset, rclpy multicasts discovery traffic off the machine at once. Each node's
``main()`` calls :func:`ensure_localhost` first. It uses ``setdefault`` so that a
user who deliberately exports other values (a real robot network) keeps them.
No rclpy import here: importing this module must not start DDS.

Why the discovery range is SUBNET and not LOCALHOST: the project's Fast DDS profile
already restricts UDP to 127.0.0.1 (no shared memory either) and turns the built-in
transports off. With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` the RMW adds a
transport of its own on top, which binds one UDP socket on 0.0.0.0 and one on every
external interface; with SUBNET and the profile, every socket is on 127.0.0.1 (and
the discovery multicast group, joined on loopback) and nothing is sent on any other
interface (``tests/integration/test_loopback.py`` measures both). So LOCALHOST,
even when exported by the user, is replaced by SUBNET whenever the profile in force
is this project's own.
"""
import os
from pathlib import Path

PROFILE_FILE = Path(__file__).resolve().parent / "config" / "fastdds_localhost.xml"

LOCALHOST_DEFAULTS = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE_FILE),
    "FASTDDS_DEFAULT_PROFILES_FILE": str(PROFILE_FILE),
}


def _is_our_profile(path):
    """Whether ``path`` is this project's profile (the source copy or the installed one)."""
    if not path:
        return False
    try:
        return Path(path).resolve() == PROFILE_FILE or Path(path).read_bytes() == PROFILE_FILE.read_bytes()
    except OSError:
        return False


def ensure_localhost(environ=None):
    """Set the loopback-only DDS defaults in ``environ`` (os.environ by default).

    Returns the dict of the values now in force, for logging.
    """
    env = os.environ if environ is None else environ
    for key, value in LOCALHOST_DEFAULTS.items():
        env.setdefault(key, value)
    if (env["ROS_AUTOMATIC_DISCOVERY_RANGE"].upper() == "LOCALHOST"
            and _is_our_profile(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
            and _is_our_profile(env["FASTDDS_DEFAULT_PROFILES_FILE"])):
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"   # see the module doc
    return {key: env[key] for key in LOCALHOST_DEFAULTS}
