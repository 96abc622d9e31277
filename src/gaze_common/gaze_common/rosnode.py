"""The few lines every node's ``main()`` shares: loopback guard, init, spin, clean exit.

Follows ros2/examples: init, build the node, spin, and turn SIGINT/SIGTERM
(``KeyboardInterrupt`` / ``ExternalShutdownException``) into exit code 0. It
spins a ``SingleThreadedExecutor`` with ``spin_once`` in a loop. rclpy 7.1.6's
``experimental.EventsExecutor`` would rebuild no wait sets, but it raises "SystemError:
null argument to internal routine" for every subscription whose callback takes
``(msg, info)`` (``GraphNode.follow_trials`` and the executive's hand state do), and it
does not await coroutine service handlers (the simulator's option and fixate services).
"""
import sys

from gaze_common.ros_env import ensure_localhost


def run_node(node_factory, args=None, spin_period=0.05):
    """Create the node(s) returned by ``node_factory()`` and spin until shutdown.

    ``node_factory`` may return one node or a list of nodes (composed in one
    process on one executor, as in ros2/examples' composed.py). Returns the
    process exit code.
    """
    ensure_localhost()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=args)
    nodes = []
    code = 0
    try:
        try:
            made = node_factory()
        except ParameterError as err:
            for line in str(err).splitlines():
                print(f"[ERROR] {line}", file=sys.stderr)
            return 2
        nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=spin_period)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A signal shuts the context down under a running callback or the wait,
        # which then fails: that is a clean stop, not an error. rclpy shuts down
        # from its own signal thread, so give ok() a moment to turn false. The
        # same SIGINT's KeyboardInterrupt can land while we wait (seen in CI: exit
        # code 1 at a graph's stop): it says the same thing.
        try:
            stopping = _shutting_down(rclpy)
        except KeyboardInterrupt:
            stopping = True
        if not stopping:
            raise
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _shutting_down(rclpy, wait_s=1.0):
    import time
    deadline = time.monotonic() + wait_s
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    return not rclpy.ok()


class ParameterError(ValueError):
    """An invalid parameter value at start: the message names it and its range."""
