"""The read-only ``executor`` parameter every node declares (gaze_common.params.executor_param)."""
from gaze_common.params import executor_param


def test_executor_param_takes_single_and_events_and_nothing_else():
    spec = executor_param()
    assert spec.default == "single" and spec.read_only
    assert spec.validate("single") is None and spec.validate("events") is None
    reason = spec.validate("multi")
    assert "parameter 'executor'" in reason and "'single', 'events'" in reason
