"""Shared pytest set-up: the ROS-free cores import straight from src/.

Integration tests use the colcon install tree instead (see tests/integration).

Two passes (tools/test): GAZE_TEST_PASS=netns inside the loopback-only namespace runs
every test but those marked ``host_network``; GAZE_TEST_PASS=host, outside it, runs
those alone. Without tools/test (GAZE_TEST_PASS unset), ``host_network`` tests are
left out too: nothing runs outside a namespace unless tools/test says so.
"""
import os
import sys

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ("gaze_common", "gaze_sim", "visual_memory", "gaze_controller",
             "arm_executive", "gaze_experiments"):
    _path = os.path.join(_ROOT, "src", _pkg)
    if os.path.isdir(_path) and _path not in sys.path:
        sys.path.insert(0, _path)


def pytest_collection_modifyitems(config, items):
    host_pass = os.environ.get("GAZE_TEST_PASS") == "host"
    keep, drop = [], []
    for item in items:
        (keep if (item.get_closest_marker("host_network") is not None) == host_pass else drop).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
