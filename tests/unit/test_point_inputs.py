"""Which inputs a node decides on at a decision point (gaze_common.point_inputs): in lockstep
those of the point alone; free-running those of it or of a later point, and after the
point's short wait the latest (issue 33: no wait that assumes a held clock)."""
from gaze_common.params import free_running_wait_param
from gaze_common.point_inputs import FREE_RUNNING_WAIT_S, newest_at_or_after, newest_per_key, wait_s


def test_lockstep_takes_only_the_points_own_inputs():
    table = {3: "b3", 5: "b5"}
    assert newest_at_or_after(table, 3, lockstep=True) == (3, "b3")
    assert newest_at_or_after(table, 4, lockstep=True) is None      # later ones are another point's
    assert newest_at_or_after(table, 6, lockstep=True) is None


def test_free_running_takes_the_newest_at_or_after_the_point():
    table = {3: "b3", 5: "b5", 2: "b2"}
    assert newest_at_or_after(table, 3) == (5, "b5")
    assert newest_at_or_after(table, 4) == (5, "b5")
    assert newest_at_or_after(table, 5) == (5, "b5")
    assert newest_at_or_after(table, 6) is None                     # older inputs never pass for it
    assert newest_at_or_after({}, 1) is None


def test_per_arm_the_newest_status_of_each_arm():
    table = {4: {"right": "r4", "left": "l4"}, 5: {"right": "r5"}, 3: {"left": "l3"}}
    assert newest_per_key(table, 4, ("right", "left")) == {"right": "r5", "left": "l4"}
    assert newest_per_key(table, 5, ("right", "left")) == {"right": "r5"}
    assert newest_per_key(table, 4, ("right", "left"), lockstep=True) == {"right": "r4", "left": "l4"}
    assert newest_per_key(table, 5, ("left",), lockstep=True) == {}
    assert newest_per_key(table, 3, ("left",)) == {"left": "l4"}


def test_the_wait_of_a_point_and_its_parameter():
    assert wait_s(True, 10.0, 0.25) == 10.0
    assert wait_s(False, 10.0, 0.25) == 0.25
    spec = free_running_wait_param("its frame")
    assert spec.name == "free_running_wait_s" and spec.default == FREE_RUNNING_WAIT_S < 1.0
    assert spec.validate(0.1) is None
    assert "free_running_wait_s" in spec.validate(-1.0) and "free_running_wait_s" in spec.validate(60.0)
