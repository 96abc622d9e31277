"""Issue 2: every package's console scripts are installed where `ros2 run` looks; each
node starts, joins the graph (seen through rclpy's graph API from this process)
and exits with code 0 within 2 s of SIGINT. Invalid parameters stop a node at
start with a message that names the parameter and its range."""
import ast
from pathlib import Path

import pytest

from procs import INSTALL, ROOT, spin_until, start_node

NODES = [  # package, executable, node name, ros args
    ("gaze_sim", "sim", "gaze_sim", ["-p", "real_time_factor:=1.0"]),
    ("visual_memory", "visual_memory", "visual_memory", []),
    ("gaze_controller", "gaze_arbiter", "gaze_arbiter", []),
    ("arm_executive", "arm_executive", "left_arm_executive",
     ["-r", "__node:=left_arm_executive", "-p", "arm:=left"]),
]


def _console_scripts(package):
    tree = ast.parse((ROOT / "src" / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and " = " in node.value \
                and ":" in node.value:
            yield node.value.split(" = ")[0].strip()


@pytest.mark.parametrize("package", sorted(p.name for p in (ROOT / "src").iterdir()
                                           if (p / "setup.py").is_file()))
def test_console_scripts_are_installed_where_ros2_run_looks(package):
    scripts = list(_console_scripts(package))
    assert scripts, f"{package} declares no console script"
    assert (INSTALL / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    for exe in scripts:
        assert (INSTALL / "lib" / package / exe).is_file(), f"install/lib/{package}/{exe} missing"


@pytest.mark.parametrize("package,exe,name,ros_args", NODES, ids=[n[1] for n in NODES])
def test_node_joins_the_graph_and_exits_cleanly_on_sigint(ros_node, logdir, package, exe, name,
                                                         ros_args):
    proc = start_node(package, exe, logdir, ros_args=ros_args)
    try:
        def visible():
            return name in {n for n, _ in ros_node.get_node_names_and_namespaces()}
        assert spin_until(ros_node, visible, 30.0), proc.output()
    finally:
        code, took = proc.stop(timeout=5.0)
    assert code == 0, proc.output()
    assert took < 2.0, f"{exe} took {took:.2f} s to exit after SIGINT"


@pytest.mark.parametrize("package,exe,param,value,expect", [
    ("visual_memory", "visual_memory", "n_particles", "-5", "in [10, 100000]"),
    ("gaze_controller", "gaze_arbiter", "strategy", "greedy", "one of 'reward'"),
    ("arm_executive", "arm_executive", "threshold", "0.5", "in [0.001, 0.2]"),
    ("gaze_sim", "sim", "real_time_factor", "-1.0", "in [0.0, 1000.0]"),
])
def test_invalid_parameter_is_refused_at_start_naming_it(logdir, package, exe, param, value, expect):
    proc = start_node(package, exe, logdir, name=f"{exe}_bad", ros_args=["-p", f"{param}:={value}"])
    proc.popen.wait(timeout=30)
    code, _ = proc.stop()
    out = proc.output()
    assert code != 0, out
    assert f"'{param}'" in out and expect in out, out
    assert "Traceback" not in out, out
