"""Issue 2: every package's console scripts are installed where `ros2 run` looks; each
node starts, joins the graph (seen through rclpy's graph API from this process)
and exits with code 0 within 2 s of SIGINT. Invalid parameters stop a node at
start with a message that names the parameter and its range."""
import ast

import pytest

from procs import INSTALL, ROOT, spin_until, start_node

NODES = [  # package, executable, node name, ros args
    ("gaze_sim", "sim", "gaze_sim", ["-p", "real_time_factor:=1.0"]),
    ("visual_memory", "visual_memory", "visual_memory", []),
    ("gaze_controller", "gaze_arbiter", "gaze_arbiter", []),
    ("arm_executive", "arm_executive", "left_arm_executive",
     ["-r", "__node:=left_arm_executive", "-p", "arm:=left"]),
    ("gaze_experiments", "rerun_logger", "rerun_logger", ["-p", "output:=nodes_probe.rrd"]),
    # on rclpy's EventsExecutor (the sweep's --executor events), which stops otherwise
    ("gaze_sim", "sim", "gaze_sim", ["-p", "real_time_factor:=1.0", "-p", "executor:=events"]),
    ("visual_memory", "visual_memory", "visual_memory", ["-p", "executor:=events"]),
    ("arm_executive", "arm_executive", "right_arm_executive",
     ["-r", "__node:=right_arm_executive", "-p", "arm:=right", "-p", "executor:=events"]),
]


def _console_scripts(package):
    """The names of setup.py's console_scripts entry points (not the other groups': a
    gaze strategy is an entry point too, but no executable)."""
    tree = ast.parse((ROOT / "src" / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if not isinstance(node, ast.Dict):
            continue
        for key, value in zip(node.keys, node.values):
            if isinstance(key, ast.Constant) and key.value == "console_scripts" and isinstance(value, ast.List):
                for item in value.elts:
                    yield item.value.split(" = ")[0].strip()


#: packages with no executable of their own: the shared core (its shell tool is ros2lite's),
#: and the reference world, which runs behind gaze_sim's node (``world:=reference``)
LIBRARIES = ("gaze_common", "ref_world")


@pytest.mark.parametrize("package", sorted(p.name for p in (ROOT / "src").iterdir()
                                           if (p / "setup.py").is_file()))
def test_console_scripts_are_installed_where_ros2_run_looks(package):
    scripts = list(_console_scripts(package))
    assert bool(scripts) != (package in LIBRARIES), \
        f"{package} declares {'no console script' if not scripts else 'console scripts, but is listed in LIBRARIES'}"
    assert (INSTALL / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    for exe in scripts:
        assert (INSTALL / "lib" / package / exe).is_file(), f"install/lib/{package}/{exe} missing"


@pytest.mark.parametrize("package,exe,name,ros_args", NODES,
                         ids=[n[1] + ("-events" if "executor:=events" in n[3] else "") for n in NODES])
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


def _start_batches():
    """(exe, case, [(spec, bad value)]): one start per node and kind of invalid value, every
    declared parameter of the node's PARAMS that the case applies to in the same start."""
    from graphprobe import CASES, NODE_MODULES, bad_values, param_specs
    for exe in NODE_MODULES:
        for case in CASES:
            batch = [(spec, bad_values(spec)[case]) for spec in param_specs(exe) if case in bad_values(spec)]
            if batch:
                yield exe, case, batch


@pytest.mark.parametrize("exe,case,batch", list(_start_batches()),
                         ids=[f"{e}-{c}" for e, c, _ in _start_batches()])
def test_invalid_parameter_is_refused_at_start_naming_it(logdir, exe, case, batch):
    """Every invalid value (out of range below and above, wrong type, bad choice) of every
    declared parameter stops the node with exit code 2 and a line naming the parameter
    and its allowed values; all the invalid parameters of one start are reported."""
    from graphprobe import NODE_MODULES, cli_value, expected_words
    package, exe_name, _, _, base = NODE_MODULES[exe]
    names = {spec.name for spec, _ in batch}
    args = [a for i, a in enumerate(base) if not (a.split(":=")[0] in names or (
        a == "-p" and i + 1 < len(base) and base[i + 1].split(":=")[0] in names))]
    for spec, value in batch:
        args += ["-p", f"{spec.name}:={cli_value(value)}"]
    proc = start_node(package, exe_name, logdir, name=f"{exe}_{case}", ros_args=args)
    proc.popen.wait(timeout=30)
    code, _ = proc.stop()
    out = proc.output()
    assert code == 2, out
    assert "Traceback" not in out, out
    lines = out.splitlines()
    missing = []
    for spec, value in batch:
        name, allowed = expected_words(spec)
        if not any(name in line and allowed in line for line in lines):
            missing.append(f"{spec.name}={value!r}: no line with {name} and {allowed!r}")
    assert not missing, "\n".join(missing) + "\n" + out
