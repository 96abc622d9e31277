"""The read-only ``executor`` parameter every node declares (gaze_common.params.executor_param):
its choices, and the reason a node that cannot run on EventsExecutor gives."""
from gaze_common.params import executor_param


def test_executor_param_takes_single_and_events_and_nothing_else():
    spec = executor_param()
    assert spec.default == "single" and spec.read_only
    assert spec.validate("single") is None and spec.validate("events") is None
    reason = spec.validate("multi")
    assert "parameter 'executor'" in reason and "'single', 'events'" in reason


def test_a_node_that_cannot_run_on_events_says_why():
    spec = executor_param("its option services are coroutines")
    assert spec.validate("single") is None
    reason = spec.validate("events")
    assert reason.startswith("parameter 'executor': its option services are coroutines"), reason
