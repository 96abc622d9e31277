"""The layering the packages promise, checked on their source (every import, lazy ones
inside functions included):

- the science lives in ROS-free modules: only *_node.py files (and the few wiring
  helpers listed here) may import rclpy, so the cores run under a unit test, a
  benchmark or a real-robot bridge alike;
- the runtime packages (what runs beside a real iCub) never import the simulator or
  the offline tools: an executive on a robot must not pull in pybullet. (The composed
  graph, gaze_experiments/graph.py, loads the simulator's node by name when it is run:
  it is the simulated graph in one process, not a runtime module.)
"""
import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
WIRING = {"gaze_common/rosnode.py", "gaze_common/params.py", "gaze_common/graphnode.py",
          "ros2lite/graph_cli.py", "ros2lite/bag_cli.py", "gaze_experiments/trial_client.py",
          "gaze_experiments/run_trial.py", "gaze_experiments/sweep/agent.py",
          "gaze_experiments/rerun_logger.py", "gaze_experiments/graph.py",
          "gaze_experiments/bridge_check.py"}      # the kit's probes; its checks: bridge_contract.py
RUNTIME_PACKAGES = ("gaze_common", "perception", "ros2lite", "visual_memory", "gaze_controller", "arm_executive",
                    "gaze_experiments")
SIMULATOR_MODULES = ("gaze_sim", "gaze_offline", "pybullet", "pybullet_data")


def _package_modules(packages=None):
    for path in sorted(SRC.glob("*/*/**/*.py")):
        pkg = path.relative_to(SRC).parts[1]
        if path.name == "setup.py" or (packages and pkg not in packages):
            continue
        yield "/".join(path.relative_to(SRC).parts[1:]), path      # gaze_experiments/sweep/agent.py


def imported_modules(source: str):
    """Every module an import statement of ``source`` names, at any depth."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def offending(source: str, forbidden) -> list:
    """The imports of ``source`` that are one of ``forbidden`` or inside one of them."""
    return sorted({m for m in imported_modules(source)
                   if any(m == f or m.startswith(f + ".") for f in forbidden)})


def _core_modules():
    for rel, path in _package_modules():
        if not (path.name.endswith("_node.py") or rel in WIRING):
            yield rel, path


@pytest.mark.parametrize("rel,path", list(_core_modules()), ids=lambda v: v if isinstance(v, str) else "")
def test_core_module_does_not_import_rclpy(rel, path):
    bad = offending(path.read_text(), ("rclpy",))
    assert not bad, f"{rel} imports {bad}"


@pytest.mark.parametrize("rel,path", list(_package_modules(RUNTIME_PACKAGES)),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_runtime_module_does_not_import_the_simulator(rel, path):
    bad = offending(path.read_text(), SIMULATOR_MODULES)
    assert not bad, f"{rel} (runtime package) imports {bad}"


def test_the_import_check_sees_lazy_and_dotted_imports():
    # the control case: what the check must catch, and what it must let pass
    caught = '''
import numpy as np

def learn():
    from gaze_sim.world import TableWorld   # a lazy import is still a dependency
    import pybullet as pb
'''
    assert offending(caught, SIMULATOR_MODULES) == ["gaze_sim.world", "pybullet"]
    assert offending("import gaze_simulator\nfrom . import gaze_sim\n", SIMULATOR_MODULES) == []
    assert offending("from rclpy.node import Node\n", ("rclpy",)) == ["rclpy.node"]


def test_every_runtime_package_is_checked():
    found = {rel.split("/")[0] for rel, _ in _package_modules(RUNTIME_PACKAGES)}
    assert found == set(RUNTIME_PACKAGES)
