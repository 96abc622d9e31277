"""The few lines every node's ``main()`` shares: loopback guard, init, spin, clean exit.

Follows ros2/examples: init, build the node, spin, and turn SIGINT/SIGTERM
(``KeyboardInterrupt`` / ``ExternalShutdownException``) into exit code 0. It spins
with ``spin_once`` in a loop on the executor the node's read-only ``executor``
parameter names (:func:`gaze_common.params.executor_param`): ``single``, rclpy's
``SingleThreadedExecutor`` (the default), which rebuilds its wait set (every
subscription, timer, service and QoS event of the node) for each callback it runs;
or ``events``, rclpy 7.1.6's ``experimental.EventsExecutor``, which dispatches from a
C++ event queue. The latter hands a subscription callback no message info (a
callback taking ``(msg, info)`` fails with "SystemError: null argument to internal
routine", so the graph's messages carry the stamps it needs) and does not await
coroutine service handlers (the simulator's option services then answer when the
option starts, not when it ends).
"""
import sys

from gaze_common import start_gate
from gaze_common.ros_env import ensure_localhost


def run_node(node_factory, args=None, spin_period=0.05):
    """Create the node(s) returned by ``node_factory()`` and spin until shutdown.

    A process started gated (:mod:`gaze_common.start_gate`) waits for its gate before
    ``rclpy.init``, and exits 0 without joining the graph if the gate closes.

    ``node_factory`` may return one node or a list of nodes (composed in one
    process on one executor, as in ros2/examples' composed.py). Returns the
    process exit code.
    """
    from gaze_common import early_stop
    ensure_localhost()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    if early_stop.requested():       # a SIGINT while the node's modules loaded: a stop
        return 0
    try:
        if not start_gate.passed():  # a sweep worker's gate closed: never join the graph
            return 0
    except KeyboardInterrupt:
        return 0
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 0
    if early_stop.requested():       # heard before rclpy's own handler took over
        _try_shutdown(rclpy)
        return 0
    nodes = []
    executor = None
    code = 0
    try:
        try:
            made = node_factory()
        except ParameterError as err:
            if not rclpy.ok():
                # a SIGINT while the node declared its parameters: rclpy's handler shut the
                # context down, and declaring (which publishes a parameter event) failed on
                # it: a stop, not a refused value (seen in CI: exit 2 "real_time_factor
                # rejected ... publisher's context is invalid")
                return 0
            for line in str(err).splitlines():
                print(f"[ERROR] {line}", file=sys.stderr)
            return 2
        nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        try:
            executor = make_executor(nodes)
        except ParameterError as err:
            print(f"[ERROR] {err}", file=sys.stderr)
            return 2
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
        release_signal_thread()
        _shutdown_executor(executor)
        close_nodes(nodes)
        _try_shutdown(rclpy)
    return code


def release_signal_thread():
    """Join rclpy's signal thread; call it before an executor is shut down.

    On SIGINT, rclpy's C handler wakes a thread of its own, which triggers every executor's
    SIGINT guard condition from a list it reads without a lock. An executor shut down
    before that thread is done with the list frees its guard condition (and the list) under
    it, and the process dies of SIGSEGV in ``rcl_trigger_guard_condition`` (gdb on the core
    of a gaze_sim SIGINTed 3.4 s after its start, 1 of 120 such starts; its main thread was
    already in ``pb.disconnect``). ``uninstall_signal_handlers`` wakes and joins that thread,
    and gives SIGINT back to the handler rclpy's passed it on to (the node's early_stop
    handler, or Python's). rclpy.shutdown calls it too, but after the executor is gone."""
    from rclpy.signals import uninstall_signal_handlers
    try:
        uninstall_signal_handlers()
    except Exception as err:     # never keep the nodes from closing
        print(f"[WARN] rclpy's signal handlers: {err}", file=sys.stderr)


def _shutdown_executor(executor):
    """Take every node off the executor before the nodes are destroyed, while their entities
    still exist: rclpy's EventsExecutor registers a callback in rcl for each entity and
    aborts the process ("Destroying callback manager with callbacks remaining") if it is
    destroyed with any left, which a node destroyed first and a garbage collection of the
    executor at exit could leave to chance (seen once in CI, visual_memory on events,
    exit -6 after a SIGINT). A failure here must not keep the nodes from closing."""
    if executor is None:
        return
    try:
        executor.shutdown(timeout_sec=1.0)
    except Exception as err:     # the context is down, a handle gone: log it, go on
        print(f"[WARN] executor shutdown: {err}", file=sys.stderr)


def _try_shutdown(rclpy):
    """``rclpy.try_shutdown()``, which races rclpy's own signal handler: a SIGINT that shuts
    the context down between try_shutdown's check and its rcl_shutdown makes it raise
    "rcl_shutdown already called" (seen in CI, a SIGINT while the simulator was starting).
    Shut down is what was asked for: only an error that leaves the context up is raised."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    try:
        rclpy.try_shutdown()
    except _rclpy.RCLError:
        if rclpy.ok():
            raise


def close_nodes(nodes):
    """Release each node's own resources (its ``close()``, if it has one) and destroy it."""
    for node in nodes:
        close = getattr(node, "close", None)
        if close is not None:
            close()
        node.destroy_node()


def make_executor(nodes):
    """The executor the nodes' ``executor`` parameter names (``single`` if none declares it)."""
    kinds = {n.get_parameter("executor").value for n in nodes if n.has_parameter("executor")}
    if len(kinds) > 1:
        raise ParameterError(f"parameter 'executor': nodes composed in one process must agree, got "
                             f"{', '.join(sorted(kinds))}")
    return executor_of(kinds.pop() if kinds else "single")


def executor_of(kind):
    """A new executor of ``kind`` (gaze_common.vocabulary.EXECUTORS): ``events``, rclpy's
    EventsExecutor, else SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def _shutting_down(rclpy, wait_s=1.0):
    import time
    deadline = time.monotonic() + wait_s
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    return not rclpy.ok()


class ParameterError(ValueError):
    """An invalid parameter value at start: the message names it and its range."""
