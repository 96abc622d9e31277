"""ArmExecutiveCore: targets, waiting and the give-up rule, on hand-made beliefs (no ROS)."""
import numpy as np

from arm_executive import smdp
from arm_executive.executive import ArmExecutiveCore, Belief, default_policy_path
from arm_executive.qlearning import QTable
from gaze_common.vocabulary import KIND_CONTAINER, KIND_OBJECT


def _core(side="right"):
    return ArmExecutiveCore(side, QTable.load(default_policy_path(side)), threshold=0.01,
                            table_centre_xy=(0.32, 0.0))


def _belief(entity_id, kind, xy, spread=0.001, n=200, seed=0):
    rng = np.random.default_rng(seed + entity_id)
    return Belief(entity_id, kind, np.asarray(xy) + rng.normal(0, spread, (n, 2)), np.full(n, 1.0 / n))


def test_waits_without_a_container_while_holding():
    core = _core()
    core.arm_position, core.hand, core.held_entity = smdp.ARM_POSITIONS.index("onTable"), \
        smdp.HAND_STATUSES.index("grasping"), 7
    d = core.decide([_belief(7, KIND_OBJECT, (0.25, -0.1))])
    assert d.option != smdp.MOVE_TO_CONTAINER and not d.admissible[smdp.MOVE_TO_CONTAINER]
    d = core.decide([_belief(7, KIND_OBJECT, (0.25, -0.1)), _belief(1, KIND_CONTAINER, (0.26, -0.3))])
    assert d.option == smdp.MOVE_TO_CONTAINER and d.target_entity == 1


def test_objects_of_the_other_side_are_not_targets_and_empty_side_is_terminal():
    core = _core("right")
    d = core.decide([_belief(5, KIND_OBJECT, (0.25, 0.1)), _belief(2, KIND_CONTAINER, (0.26, 0.3))])
    assert d.option == -1 and not d.waiting and smdp.is_terminal(d.state)


def test_reaches_the_object_and_gives_up_after_repeated_failures():
    core = _core("right")
    beliefs = [_belief(5, KIND_OBJECT, (0.25, -0.1)), _belief(6, KIND_OBJECT, (0.27, -0.15))]
    for _ in range(core.max_failures):
        d = core.decide(beliefs)
        assert d.option == smdp.MOVE_TO_OBJECT and d.target_entity == 5
        np.testing.assert_allclose(d.target_xy, (0.25, -0.1), atol=0.001)
        core.apply_outcome(d, success=False)
    d = core.decide(beliefs)
    assert d.option == smdp.MOVE_TO_OBJECT and d.target_entity == 6
    core.apply_outcome(d, success=True)
    d = core.decide(beliefs)
    assert d.option == smdp.GRASP_OBJECT and d.target_entity == 6
