"""The YAML parameter files shipped in each package's config/ say the truth: the same
names and defaults the nodes declare, and a node started with its file runs."""
import pytest
import yaml

from procs import INSTALL, ROOT, spin_until, start_node

FILES = [("gaze_sim", "gaze_sim.sim_node"), ("visual_memory", "visual_memory.memory_node"),
         ("gaze_controller", "gaze_controller.arbiter_node"),
         ("arm_executive", "arm_executive.executive_node")]


@pytest.mark.parametrize("package,module", FILES)
def test_param_file_matches_the_declarations(package, module):
    import importlib
    params = importlib.import_module(module).PARAMS
    data = yaml.safe_load((ROOT / "src" / package / "config" / f"{package}.yaml").read_text())
    assert (INSTALL / "share" / package / "config" / f"{package}.yaml").is_file()
    for node, body in data.items():
        values = body["ros__parameters"]
        assert set(values) == {p.name for p in params} | {"use_sim_time"}, node
        for p in params:
            if p.name == "arm":
                assert values["arm"] == node.lstrip("/").split("_")[0]
            else:
                assert values[p.name] == pytest.approx(p.default) if isinstance(p.default, float) \
                    else values[p.name] == p.default, (node, p.name)


def test_executive_starts_from_its_param_file(ros_node, logdir):
    path = INSTALL / "share" / "arm_executive" / "config" / "arm_executive.yaml"
    proc = start_node("arm_executive", "arm_executive", logdir, ros_args=[
        "-r", "__node:=right_arm_executive", "--params-file", str(path)])
    try:
        assert spin_until(ros_node, lambda: "right_arm_executive" in {
            n for n, _ in ros_node.get_node_names_and_namespaces()}, 30.0), proc.output()
    finally:
        code, _ = proc.stop()
    assert code == 0, proc.output()
