"""The integration tests' marker and fixtures: every test here is marked ``graph``; a log
folder per test and an rclpy node in-process."""
import os
import signal
from pathlib import Path

import pytest

from gaze_common.ros_env import ensure_localhost

# Run as a background job, the harness starts with SIGINT ignored, and every node it starts
# would inherit that; the tests stop nodes by SIGINT as a user's Ctrl-C would, so give the
# harness (and through it each node) SIGINT's default back. The nodes' own early handler
# is tested from a background start in test_node_shutdown.py.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

_HERE = Path(__file__).resolve().parent


@pytest.hookimpl(tryfirst=True)     # before pytest's own -m selection reads the markers
def pytest_collection_modifyitems(config, items):
    """Mark every test collected under tests/integration ``graph`` (it starts real ROS 2
    processes or a real rclpy node); the hook sees the whole session's items."""
    for item in items:
        if _HERE in item.path.resolve().parents:
            item.add_marker(pytest.mark.graph)


@pytest.fixture
def logdir(tmp_path):
    return tmp_path


@pytest.fixture
def ros_node():
    """A plain rclpy node of the test itself, on its own context, spun by the test."""
    ensure_localhost()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"test_probe_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    node.executor_for_test = executor
    yield node
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def pytest_terminal_summary(terminalreporter):
    """How many finished trials the suite checked for lockstep hold timeouts."""
    try:
        from graphprobe import HOLD_LEDGER
    except ImportError:
        return
    if not HOLD_LEDGER:
        return
    bad = [r for r in HOLD_LEDGER if r[2] and not r[3]]
    allowed = sum(r[2] for r in HOLD_LEDGER if r[3])
    terminalreporter.write_line(
        f"lockstep holds: {len(HOLD_LEDGER)} finished trials checked, {len(bad)} with hold timeouts on "
        f"graphs whose nodes were not killed" + (f": {bad}" if bad else "")
        + f"; {allowed} timeouts in fault tests (nodes killed on purpose)")
