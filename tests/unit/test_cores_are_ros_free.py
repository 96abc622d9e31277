"""The science lives in ROS-free modules: only *_node.py files (and the few wiring
helpers listed here) may import rclpy, so the cores run under a unit test, a
benchmark or a real-robot bridge alike."""
import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
WIRING = {"gaze_common/rosnode.py", "gaze_common/params.py", "gaze_common/graphnode.py",
          "gaze_common/graph_cli.py", "gaze_common/bag_cli.py", "gaze_experiments/trial_client.py",
          "gaze_experiments/run_trial.py", "gaze_experiments/sweep.py",
          "gaze_experiments/rerun_logger.py"}


def _modules():
    for path in sorted(SRC.glob("*/*/*.py")):
        rel = f"{path.parent.name}/{path.name}"
        if path.name.endswith("_node.py") or rel in WIRING or path.name == "setup.py":
            continue
        yield rel, path


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize("rel,path", list(_modules()), ids=lambda v: v if isinstance(v, str) else "")
def test_core_module_does_not_import_rclpy(rel, path):
    bad = [m for m in _imports(path) if m == "rclpy" or m.startswith("rclpy.")]
    assert not bad, f"{rel} imports {bad}"
