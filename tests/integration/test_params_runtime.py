"""Issues 10 and 22: every invalid parameter value set at run time is refused; an
accepted one takes effect (at once or from the next trial); a parameter read only at
start is read-only; an unknown name given at start stops the node.

Through rcl_interfaces/srv/SetParameters on /<node>/set_parameters, as `ros2 param
set` does: for every declared parameter of every node (generated from each node
module's PARAMS, like the start-time test in test_nodes.py), out of range below and
above, wrong type and bad choice are refused (successful false, a reason naming the
parameter and its allowed values), read-only parameters refuse any value, and the
value stays as it was (GetParameters). A refused threshold must not reach the
executive's decisions either (its ArmStatus.threshold).
"""
import pytest

from graphprobe import CASES, NODE_MODULES, Probe, bad_values, expected_words, param_specs
from procs import spin_until, start_node


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    logdir = tmp_path_factory.mktemp("params_runtime")
    procs = {}
    try:
        for exe, (package, exe_name, _, _, args) in NODE_MODULES.items():
            # free-running: these tests fixate by hand beside the arbiter, and the clock's
            # mode is read at start (lockstep would wait for answers the tests do not give)
            extra = ["-p", "real_time_factor:=1.0", "-p", "lockstep:=false"] if exe == "sim" else []
            procs[exe] = start_node(package, exe_name, logdir, name=exe, ros_args=args + extra)
        yield procs
    finally:
        codes = {n: p.stop()[0] for n, p in procs.items()}
    assert all(c == 0 for c in codes.values()), codes


def _says(reason, spec):
    name, allowed = expected_words(spec)
    if name.strip("'") not in reason:
        return False
    bounds = spec.low is not None and str(spec.low) in reason and str(spec.high) in reason
    return allowed in reason or bounds     # rclpy's own integer-range refusal: "Min: 10, Max: 100"


@pytest.mark.parametrize("exe", list(NODE_MODULES))
def test_invalid_values_set_at_run_time_are_refused_and_change_nothing(ros_node, nodes, exe):
    probe = Probe(ros_node)
    node_name = NODE_MODULES[exe][3]
    specs = param_specs(exe)
    assert spin_until(ros_node, lambda: node_name in {n for n, _ in ros_node.get_node_names_and_namespaces()},
                      30.0), nodes[exe].output()
    before = probe.get_params(node_name, [s.name for s in specs])
    problems, refused = [], 0
    for case in CASES:
        batch = [(s, bad_values(s)[case]) for s in specs if case in bad_values(s) and not s.read_only]
        if not batch:
            continue
        results = probe.set_params(node_name, {s.name: v for s, v in batch})
        for (spec, value), r in zip(batch, results):
            refused += not r.successful
            if r.successful or not _says(r.reason, spec):
                problems.append(f"{spec.name}={value!r} ({case}): successful={r.successful}, "
                                f"reason {r.reason!r}")
    # Read-only parameters refuse any value, even a valid one.
    for spec in (s for s in specs if s.read_only):
        value = spec.choices[-1] if spec.choices else (spec.default + 1 if isinstance(spec.default, int)
                                                       else "other")
        r = probe.set_params(node_name, {spec.name: value})[0]
        refused += not r.successful
        if r.successful or spec.name not in r.reason:
            problems.append(f"read-only {spec.name}={value!r}: successful={r.successful}, reason {r.reason!r}")
    after = probe.get_params(node_name, [s.name for s in specs])
    changed = {k: (before[k], after[k]) for k in before if before[k] != after[k]}
    print(f"{node_name}: {refused} invalid values refused at run time; changed: {changed or 'nothing'}")
    assert not problems, "\n".join(problems)
    assert not changed
    assert nodes[exe].alive() and "Traceback" not in nodes[exe].output()


def test_a_refused_threshold_does_not_reach_the_executive(ros_node, nodes):
    """The executive copies 'threshold' into its core when it is set: only once valid."""
    from gaze_interfaces.msg import ArmStatus
    probe = Probe(ros_node)
    statuses = []
    ros_node.create_subscription(ArmStatus, "/right_arm/status", statuses.append, 10)
    trial = probe.reset(trial_length=600.0)

    def threshold_now(timeout=10.0):
        mark = len(statuses)
        assert probe.spin(lambda: any(s.trial_id == trial for s in statuses[mark:]), timeout), \
            nodes["arm_executive"].output()
        return [s for s in statuses[mark:] if s.trial_id == trial][-1].threshold

    assert threshold_now() == pytest.approx(0.01)
    for bad in (0.5, -1.0, "ten"):
        r = probe.set_params("right_arm_executive", {"threshold": bad})[0]
        assert not r.successful and "threshold" in r.reason
        assert threshold_now() == pytest.approx(0.01), f"refused threshold {bad!r} reached the core"
    assert probe.set_params("right_arm_executive", {"threshold": 0.02})[0].successful
    assert threshold_now() == pytest.approx(0.02)


def test_a_run_time_set_takes_effect_at_once_or_from_the_next_trial(ros_node, nodes):
    """Accepted values reach what the node does, the world's and the memory's settings
    from the next trial (spawns skipped at its reset; particles per belief); the clock's
    mode, read at start (the lockstep keeps its decision points), is refused with why."""
    probe = Probe(ros_node)
    trial = probe.reset(trial_length=600.0)
    assert probe.spin(lambda: (s := probe.score(trial)) is not None and not s.lockstep, 10.0)
    refused = probe.set_params("gaze_sim", {"lockstep": True})[0]
    assert not refused.successful and "read-only" in refused.reason and "lockstep" in refused.reason
    sim_changes = {"score_rate_hz": 1.0, "max_objects_on_table": 0}
    assert all(r.successful for r in probe.set_params("gaze_sim", sim_changes))
    assert all(r.successful for r in probe.set_params("visual_memory", {"n_particles": 37}))
    try:
        trial = probe.reset(trial_length=600.0, initial_objects=3)
        assert probe.spin(lambda: probe.score(trial) is not None, 10.0)
        score = probe.score(trial)
        assert score.spawns_skipped == 3 and score.spawned == 0, score
        # The arbiter runs too and may move the gaze on before this look's frame (its
        # own looks can see nothing on an empty table): wait for any belief of the trial.
        assert all(r.successful for r in probe.set_params("gaze_sim", {"max_objects_on_table": 8}))
        trial = probe.reset(trial_length=600.0)
        probe.fixate((0.32, 0.0, -0.12), trial)
        assert probe.spin(lambda: any(b.trial_id == trial and b.beliefs for b in probe.beliefs), 30.0), \
            "no belief of the new trial"
        mine = [b for b in probe.beliefs if b.trial_id == trial and b.beliefs]
        assert {len(e.weights) for e in mine[-1].beliefs} == {37}
    finally:
        probe.set_params("gaze_sim", {"max_objects_on_table": 8})
        probe.set_params("visual_memory", {"n_particles": 500})


def test_read_only_means_read_at_start_only(nodes):
    """A read-only parameter says so in its description (ros2 param describe shows both)
    and no parameter that a node reads only at start is left settable: the specs of the
    values read in __init__ alone are read-only (checked here by name, per node)."""
    planes = ("table", "mid_height")
    read_at_start = {
        "sim": {"clock_step_s", "image_width", "image_height", "autostart", "seed", "threshold",
                "noise_factor", "fov_horizontal", "fov_vertical", "trial_length", "initial_objects",
                "strategy", "decision_time_mode", "decision_time_s", "search", "depth_plane", "perception",
                    "perception_mode", "world", "request_ids", "table_render",
                "duration_cv", "diffusion_after_s", "diffusion_interval_s", "diffusion_sigma_m", "diffusion_law",
                "lockstep", "arms", "gaze", "executor",
                *(f"observation_model_file_{p}" for p in planes)},
        "visual_memory": {"noise_factor", "publish_rate_hz", "executor", *(f"model_file_{p}" for p in planes)},
        "gaze_arbiter": {"strategy", "search", "executor", *(f"model_file_{p}" for p in planes)},
        "arm_executive": {"arm", "policy_file", "max_failures", "status_rate_hz", "executor"},
        "rerun_logger": {"output", "connect", "image_every_n", "robot"},
    }
    for exe, names in read_at_start.items():
        specs = {s.name: s for s in param_specs(exe)}
        assert {n for n, s in specs.items() if s.read_only} == names, exe


@pytest.mark.parametrize("exe", ["sim", "gaze_arbiter"])
def test_an_unknown_parameter_name_stops_the_node_listing_the_known_ones(logdir, exe):
    package, exe_name, _, _, base = NODE_MODULES[exe]
    typo = {"sim": ("lockstepp", "lockstep"), "gaze_arbiter": ("n_imaginedd", "n_imagined")}[exe]
    proc = start_node(package, exe_name, logdir, name=f"{exe}_typo",
                      ros_args=base + ["-p", f"{typo[0]}:=5"])
    proc.popen.wait(timeout=30)
    code, _ = proc.stop()
    out = proc.output()
    assert code == 2, out
    line = next((ln for ln in out.splitlines() if f"unknown parameter '{typo[0]}'" in ln), None)
    assert line is not None, out
    assert f"did you mean '{typo[1]}'" in line
    assert all(s.name in line for s in param_specs(exe)), line


@pytest.mark.parametrize("exe,name", [("visual_memory", "diffusion_after_s"),
                                      ("gaze_arbiter", "reward_timed.diffusion_sigma_m")])
def test_a_parameter_that_became_a_trial_condition_stops_the_node_saying_so(logdir, exe, name):
    """The diffusion law was the memory's parameters and copies of them in reward_timed's; it
    is the trial's conditions now (issue 31): an old parameter file must not pass silently."""
    package, exe_name, _, _, base = NODE_MODULES[exe]
    proc = start_node(package, exe_name, logdir, name=f"{exe}_moved", ros_args=base + ["-p", f"{name}:=2.0"])
    proc.popen.wait(timeout=30)
    code, _ = proc.stop()
    out = proc.output()
    assert code == 2, out
    line = next((ln for ln in out.splitlines() if f"unknown parameter '{name}'" in ln), None)
    assert line is not None and "a trial condition" in line and "--diffusion-" in line, out
