"""Shared pytest set-up: the ROS-free cores import straight from src/.

Integration tests use the colcon install tree instead (see tests/integration).
"""
import os
import sys

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ("gaze_common", "gaze_sim", "visual_memory", "gaze_controller",
             "arm_executive", "gaze_experiments"):
    _path = os.path.join(_ROOT, "src", _pkg)
    if os.path.isdir(_path) and _path not in sys.path:
        sys.path.insert(0, _path)
