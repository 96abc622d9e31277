"""Learning in the real simulator (issue 6): SimSubTaskEnv, learn_policy, the shipped policies.

Real pybullet, no mocks. The shipped greedy policy must complete each arm's sub-task
with ground-truth targets, and so must the executive core (eq. 1) fed perfect
beliefs: tight particle clouds at the true positions.
"""
import json
import os

import numpy as np
import pytest

from arm_executive import smdp
from arm_executive.executive import KIND_CONTAINER, KIND_OBJECT, ArmExecutiveCore, Belief
from arm_executive.learn import arm_path
from arm_executive.learn import main as learn_main
from arm_executive.qlearning import QTable, learn
from arm_executive.sim_env import SimSubTaskEnv
from gaze_sim.world import TABLE_CENTRE, TableWorld

PKG = os.path.join(os.path.dirname(__file__), "..", "..", "src", "arm_executive", "arm_executive")
DATA = os.path.join(PKG, "data")
CYCLE = ["moveToObject", "graspObject", "moveToContainer", "releaseObject"]


@pytest.fixture(scope="module")
def world():
    w = TableWorld()
    yield w
    w.close()


def shipped(arm):
    return QTable.load(os.path.join(DATA, f"policy_{arm}.json"))


def emptiable_env(world, side, n_min=3, n_max=4):
    """An env whose trial has n_min..n_max objects on ``side`` and never spawns again."""
    for seed in range(100):
        env = SimSubTaskEnv(world, side, seed=seed, initial_objects=7, max_objects=7,
                            spawn_period=1e9)
        env.reset()
        if n_min <= len(env.my_objects()) <= n_max:
            return env
    raise AssertionError("no seed gives 3-4 objects on one side")


def other_side_snapshot(world, side):
    other = "left" if side == "right" else "right"
    arm = world.arms[other]
    objs = {e.entity_id: world.true_xyz(e.entity_id) for e in world.objects()
            if world.true_xyz(e.entity_id)[1] * (1 if other == "left" else -1) > 0}
    return other, world.q[arm.idx].copy(), objs


def assert_other_side_untouched(world, snap):
    other, q, objs = snap
    np.testing.assert_array_equal(world.q[world.arms[other].idx], q)
    assert world.held()[other] == 0
    for i, xyz in objs.items():
        np.testing.assert_allclose(world.true_xyz(i), xyz, atol=1e-3)


@pytest.mark.parametrize("side", ["right", "left"])
def test_shipped_greedy_policy_empties_the_side_with_ground_truth(world, side):
    table = shipped(side)
    env = emptiable_env(world, side)
    n = len(env.my_objects())
    snap = other_side_snapshot(world, side)
    s, options = env.state, []
    assert smdp.decode(s).arm == smdp.OUTSIDE_TABLE
    while not smdp.is_terminal(s):
        o = table.greedy_option(s)
        s, r, tau, done, info = env.step(o)
        options.append(smdp.OPTIONS[o])
        assert r == -1.0 and tau > 0.5
        assert done == info["placed"] or smdp.is_terminal(s)
        assert len(options) <= 4 * n + 4, options
    assert options == CYCLE * n                     # no failure under ground truth
    assert world.score.correct == n and world.score.drops == 0
    assert env.my_objects() == [] and world.held()[side] == 0
    assert world.score.spawned == 7                 # nothing appeared after the reset
    assert_other_side_untouched(world, snap)


def perfect_beliefs(world, rng, n=100, sd=0.001):
    out = []
    for i, xyz in world.true_positions().items():
        kind = KIND_CONTAINER if world.entities[i].kind_name == "container" else KIND_OBJECT
        g = xyz[:2] + sd * rng.standard_normal((n, 2))
        out.append(Belief(i, kind, g, np.ones(n)))
    return out


def run_world_option(world, side, name, target_xy, entity_id):
    res = world.start_option(side, name, target_xy, entity_id)
    assert res.accepted, res.reason
    for _ in range(int(30 / world.dt)):
        for ev in world.step():
            if ev.kind == "option_done" and ev.side == side:
                return ev.outcome
    raise AssertionError(f"{name} did not end")


@pytest.mark.parametrize("side", ["right", "left"])
def test_executive_core_with_perfect_beliefs_and_the_shipped_policy_empties_the_side(world, side):
    env = emptiable_env(world, side)                # only used to set the trial up
    n = len(env.my_objects())
    snap = other_side_snapshot(world, side)
    core = ArmExecutiveCore(side, shipped(side), threshold=world.threshold,
                            table_centre_xy=TABLE_CENTRE[:2])
    rng = np.random.default_rng(0)
    options = []
    for _ in range(4 * n + 4):
        d = core.decide(perfect_beliefs(world, rng))
        if d.option < 0:
            assert not d.waiting, d.reason
            break
        name = smdp.OPTIONS[d.option]
        # eq. 1 with perfect beliefs: every option predicted to succeed, V = Q
        np.testing.assert_allclose(d.values[d.admissible], d.q_row[d.admissible])
        target = None if name == "releaseObject" else d.target_xy
        out = run_world_option(world, side, name, target, d.target_entity)
        core.apply_outcome(d, out.success, grasped_entity=out.entity_id if out.success else 0)
        options.append(name)
    else:
        raise AssertionError(f"not done after {options}")
    assert options == CYCLE * n
    assert world.score.correct == n and world.score.drops == 0
    assert env.my_objects() == []
    assert_other_side_untouched(world, snap)


def test_short_learning_run_on_the_simulator_returns_a_qtable(world, tmp_path):
    env = SimSubTaskEnv(world, "right", seed=3, max_objects=10)
    peak = []
    step = env.step

    def watched(o):
        out = step(o)
        peak.append(world.score.spawned)
        return out
    env.step = watched
    table = learn(env, 4, seed=3)
    assert isinstance(table, QTable) and table.episodes == 4
    assert table.visits.sum() == env.stats["options"] > 0
    assert np.isfinite(table.q[smdp.ADMISSIBLE]).all()
    assert table.conditions["env"].startswith("SimSubTaskEnv")
    assert max(peak) <= 10                          # at most 10 objects per trial
    assert env.stats["sim_s"] >= env.stats["option_s"] > 0
    path = tmp_path / "q.json"
    table.save(path)
    np.testing.assert_array_equal(QTable.load(path).q, table.q)


def test_learn_policy_command_writes_one_file_per_arm(tmp_path, capsys):
    out = tmp_path / "policy.json"
    assert learn_main(["--episodes", "2", "--seed", "1", "--arms", "left",
                       "--out", str(out), "--progress-every", "1"]) == 0
    path = arm_path(out, "left")
    assert path.name == "policy_left.json" and not arm_path(out, "right").exists()
    d = json.loads(path.read_text())
    meta = d["conditions"]["learning"]
    assert meta["episodes"] == 2 and meta["seed"] == 1 and meta["n_options"] > 0
    assert meta["sim_s"] > 0 and meta["wall_s"] > 0
    cap = capsys.readouterr()
    assert "| armPosition |" in cap.out and "total learning time" in cap.err


@pytest.mark.parametrize("side", ["right", "left"])
def test_shipped_policy_is_the_pick_and_place_cycle(side):
    table = shipped(side)
    meta = table.conditions["learning"]
    assert meta["arm"] == side and meta["episodes"] >= 100
    assert meta["sim_s"] > 0 and meta["wall_s"] > 0 and meta["n_options"] > 0
    assert table.conditions["threshold"] == 0.01 and table.conditions["max_objects_per_trial"] == 10
    for table_status in ("objectsOnTable", "empty"):
        pi = {f"{a}/{h}": table.policy_dict()[f"{a}/{h}/{table_status}"]
              for a in smdp.ARM_POSITIONS for h in smdp.HAND_STATUSES}
        assert pi["onObject/grasping"] == "moveToContainer"
        assert pi["onTable/grasping"] == "moveToContainer"     # after a failed carry
        assert pi["onContainer/grasping"] == "releaseObject"
        if table_status == "objectsOnTable":
            assert pi["outsideTable/empty"] == "moveToObject"
            assert pi["onObject/empty"] == "graspObject"
            assert pi["onTable/empty"] == "moveToObject"       # after a failed reach/grasp
            assert pi["onContainer/empty"] == "moveToObject"


def test_the_executive_never_imports_the_simulator():
    for name in ("executive.py", "executive_node.py", "qmdp.py", "smdp.py", "qlearning.py"):
        with open(os.path.join(PKG, name)) as f:
            assert "gaze_sim" not in f.read(), name
    with open(os.path.join(PKG, "sim_env.py")) as f:
        assert "rclpy" not in f.read()
