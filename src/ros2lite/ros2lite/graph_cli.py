"""``ros2lite``: the everyday ``ros2`` graph verbs without ros2cli (not on PyPI).

    ros2lite node list [-a] [-c]              ros2lite node info NODE
    ros2lite topic list [-t] [-c] [--include-hidden-topics]
    ros2lite topic info TOPIC                  ros2lite topic type TOPIC
    ros2lite topic echo TOPIC [--type T] [-n N | --once] [--timeout S] [-f | -l N]
                        [--no-arr] [--no-str] [--flow-style] [--qos-*]
    ros2lite topic hz TOPIC [--type T] [-w N] [-n N | --duration S] [--timeout S]
    ros2lite topic pub TOPIC TYPE [YAML] [--once | -t N] [-r HZ] [-w N] [-p N]
    ros2lite service list [-t] [-c] [--include-hidden-services]
    ros2lite service type SERVICE
    ros2lite service call SERVICE TYPE [YAML] [--timeout S] [-r HZ]
    ros2lite interface show TYPE [--all-comments | --no-comments]
    ros2lite interface list | interface package PKG
    ros2lite param list [NODE] | param get NODE NAME | param set NODE NAME VALUE
    ros2lite param describe NODE NAME... | param dump NODE
    ros2lite bag record [-o OUT] (-a | TOPIC...) | bag info BAG | bag play BAG [-r RATE]

Output follows ros2: ``topic echo`` prints each message as YAML followed by
``---`` and, like ros2, cuts arrays and strings after 128 elements (``...``
marks the cut; ``-f/--full-length`` prints everything, ``-l N`` sets the
length). ``topic hz`` uses wall time (the DDS reception time stamp of each
message) and a raw subscription, so large messages are never deserialized.
Types are 'pkg/msg/Name' or 'pkg/Name'. Exit code 0 on success, 1 on an error
(message on stderr: unknown topic or type, service not available, bad YAML,
timeout), 2 on a bad command line. The CLI's own node is hidden
(``_ros2lite_<pid>``), like ros2's; names with a component starting with '_'
are hidden unless asked for. ``--ros-args ...`` at the end goes to rclpy.

Discovery (there is no daemon): the list and info verbs spin at least
``--spin-time`` (0.5 s, as ros2 without its daemon) and on until the graph is
complete and stable: every participant announcing itself on ``ros_discovery_info``
has had its nodes told, every endpoint asked about belongs to a known node, and
nothing changed for 0.3 s (at most 5 s more, then the list is printed with a
warning); verbs on a named topic or service wait for the name to appear (2 s, or
``--timeout``). Quiet is not complete: on a loaded machine a whole participant, or a
node's service endpoints, can reach a new participant more than 0.3 s after the rest
(a participant not heard of at all leaves nothing to wait for), so give the list and
info verbs a longer ``--spin-time`` there, as with ros2. ``param`` verbs call the node's standard parameter services
(rcl_interfaces), as ``ros2 param`` does; ``bag`` is in :mod:`ros2lite.bag_cli`.

The conversion work (types, YAML, msg <-> dict) lives in
:mod:`ros2lite.msgconv`; this module only talks to the graph. rclpy is
imported after :func:`gaze_common.ros_env.ensure_localhost`.
"""
import argparse
import contextlib
import faulthandler
import math
import os
import sys
import time
import traceback
from collections import deque

from gaze_common.cli_types import nonnegative_float, nonnegative_int, positive_float, positive_int
from gaze_common.ros_env import ensure_localhost
from gaze_common.rosnode import release_signal_thread
from ros2lite import msgconv
from ros2lite.msgconv import ConversionError, InterfaceError

PROG = "ros2lite"
DEFAULT_SPIN_TIME = 0.5      # s of discovery for the list verbs (ros2cli's --spin-time)
DEFAULT_DISCOVERY_WAIT = 2.0  # s to wait for a named topic to appear in the graph
SETTLE = 0.3                  # s without a graph change before a list is printed
MAX_EXTRA = 5.0               # s a list may wait beyond --spin-time while the graph changes
DISCOVERY_TOPIC = "ros_discovery_info"   # where every participant tells its nodes (rmw_dds_common)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
NAMED_TOPICS = ("/parameter_events", "/rosout")   # every rclpy node publishes on one of them
POLL = 0.02
#: s the DDS teardown may take once a verb is done; past it the process prints every thread's
#: stack and exits 1 (faulthandler's watchdog, a C thread: it fires with the GIL held too)
TEARDOWN_TIMEOUT = 10.0


def watchdog_header(seconds):
    """The first line faulthandler writes when ``dump_traceback_later(seconds)`` fires."""
    minutes, secs = divmod(int(seconds), 60)
    return f"Timeout ({minutes // 60}:{minutes % 60:02d}:{secs:02d})!"


TEARDOWN_HUNG = watchdog_header(TEARDOWN_TIMEOUT)


class CliError(Exception):
    """An error to report as ``ros2lite: error: ...`` with exit code ``code``."""

    def __init__(self, message, code=1):
        super().__init__(message)
        self.code = code


def out(text=""):
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    sys.stdout.flush()


def note(text):
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def expand_name(name):
    """Fully qualified name, as ros2 resolves a relative name from the root namespace."""
    name = name.strip()
    if not name:
        raise CliError("empty name", 2)
    if name.startswith("~"):
        raise CliError(f"private names like '{name}' mean nothing outside a node", 2)
    if not name.startswith("/"):
        name = "/" + name
    return name.rstrip("/") or "/"


def is_hidden(name):
    """ros2's rule: a name with any component starting with '_' is hidden."""
    return any(part.startswith("_") for part in name.split("/") if part)


class RateStats:
    """Intervals between message arrivals over a sliding window, as ``ros2 topic hz``."""

    def __init__(self, window=10000):
        self.intervals = deque(maxlen=max(1, int(window)))
        self.last = None
        self.count = 0

    def add(self, t):
        """Record an arrival at ``t`` seconds."""
        if self.last is not None:
            self.intervals.append(t - self.last)
        self.last = t
        self.count += 1

    def stats(self):
        """(rate Hz, min s, max s, std dev s, window) or None before two arrivals."""
        n = len(self.intervals)
        if n == 0:
            return None
        mean = sum(self.intervals) / n
        if mean <= 0.0:
            return None
        std = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        return 1.0 / mean, min(self.intervals), max(self.intervals), std, n

    @staticmethod
    def format(stats):
        rate, lo, hi, std, n = stats
        return (f"average rate: {rate:.3f}\n"
                f"\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s window: {n}")


# ------------------------------------------------------------------ ROS side

class Graph:
    """One hidden node of the CLI, spun with ``spin_once`` (fast, clean shutdown)."""

    def __init__(self, ros_args=()):
        ensure_localhost()
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        rclpy.init(args=[PROG, *ros_args])
        self.node = rclpy.create_node(f"_{PROG}_{os.getpid()}", enable_rosout=False,
                                      start_parameter_services=False)
        # A second node of the same DDS participant, never destroyed, so that close() can
        # take the CLI's node and its endpoints off the graph without the participant's
        # deletion, which can deadlock (see close). It also keeps the participant named on
        # /parameter_events until the peers drop it, as complete() needs of every participant.
        self._keeper = rclpy.create_node(f"_{PROG}_{os.getpid()}_keeper", enable_rosout=False,
                                         start_parameter_services=False)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def complete(self, topics=()):
        """Whether every participant announcing itself on ros_discovery_info has had its
        nodes told (one of its endpoints on /parameter_events or /rosout, which every
        rclpy node has, carries a node name), and every endpoint of ``topics`` belongs
        to a known node. Endpoint gids start with their participant's 12-byte prefix."""
        node = self.node
        writers = node.get_publishers_info_by_topic(DISCOVERY_TOPIC, no_mangle=True)
        participants = {bytes(w.endpoint_gid)[:12] for w in writers}
        named = {bytes(i.endpoint_gid)[:12]
                 for t in NAMED_TOPICS for i in node.get_publishers_info_by_topic(t)
                 if i.node_name != UNKNOWN_NODE}
        if not participants <= named:
            return False
        for topic in topics:
            infos = node.get_publishers_info_by_topic(topic) + node.get_subscriptions_info_by_topic(topic)
            if any(i.node_name == UNKNOWN_NODE for i in infos):
                return False
        return True

    def close(self, code):
        """End the process with exit status ``code`` once the CLI's node and its endpoints
        are off the graph, leaving the DDS participant to the peers' lease.

        Fast DDS 2.14 can deadlock deleting a participant: rmw_fastrtps' destroy_participant
        calls DomainParticipant::set_listener(nullptr), which spins until no listener callback
        is running, while a receive thread sits in onWriterDiscovery (a peer's endpoint going
        away) blocked on a lock (gdb, 3 of 220 rounds of five concurrent `ros2lite ... list`
        beside a peer; seen in CI as `param get` and `topic list -t` not exiting). The node is
        destroyed (its endpoints' removal is announced, so no peer matches a reader that is
        gone) and the process exits without deleting the participant, which its peers drop at
        the end of its lease. The watchdog stays: any other hang here prints every thread's
        stack and exits 1."""
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT, exit=True)
        try:
            release_signal_thread()
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            for stream in (sys.stdout, sys.stderr):
                try:
                    stream.flush()
                except (OSError, ValueError):    # a closed pipe: nothing more to say there
                    pass
            os._exit(code)

    def spin_once(self, timeout):
        self.executor.spin_once(timeout_sec=max(0.0, timeout))

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            self.spin_once(min(POLL, left))

    def interfaces(self, base, ns):
        """A node's publishers, subscribers, service servers and clients, as names and types."""
        node = self.node
        known = {(n, n_ns) for n, n_ns in node.get_node_names_and_namespaces()}
        if (base, ns) not in known:
            return None
        return tuple(sorted(lookup(base, ns)) for lookup in (
            node.get_publisher_names_and_types_by_node, node.get_subscriber_names_and_types_by_node,
            node.get_service_names_and_types_by_node, node.get_client_names_and_types_by_node))

    def snapshot(self, topics=(), nodes=()):
        node = self.node
        endpoints = [sorted((i.node_namespace, i.node_name, i.endpoint_type.name)
                            for i in node.get_publishers_info_by_topic(t)
                            + node.get_subscriptions_info_by_topic(t)) for t in topics]
        # A node's own lists, not only the graph's names: a service name another node's
        # client already made known does not change when the server's endpoints arrive.
        return (sorted(node.get_node_names_and_namespaces()),
                sorted(node.get_topic_names_and_types()),
                sorted(node.get_service_names_and_types()), endpoints,
                [self.interfaces(base, ns) for base, ns in nodes])

    def discover(self, spin_time, topics=(), nodes=()):
        """Spin at least ``spin_time`` s, then until the graph is complete (see
        :meth:`complete`) and has not changed for SETTLE s (nor have the interfaces of
        ``nodes``, (base name, namespace) pairs); at most MAX_EXTRA s more, after which a
        warning says the graph was still changing."""
        start = changed = time.monotonic()
        seen = self.snapshot(topics, nodes)
        while True:
            now = time.monotonic()
            if now - start >= spin_time:
                if now - changed >= SETTLE and self.complete(topics):
                    return True
                if now - start >= spin_time + MAX_EXTRA:
                    note(f"WARNING: the graph was still changing after {now - start:.1f} s of "
                         "discovery; the list may be incomplete")
                    return False
            self.spin_once(POLL)
            current = self.snapshot(topics, nodes)
            if current != seen:
                seen, changed = current, time.monotonic()

    def spin_until(self, predicate, timeout):
        """Spin until ``predicate()``; ``timeout`` None waits forever. Returns its value."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if deadline is not None and time.monotonic() >= deadline:
                return predicate()
            self.spin_once(POLL if deadline is None else min(POLL, deadline - time.monotonic()))

    def now(self):
        t = self.node.get_clock().now().seconds_nanoseconds()
        return int(t[0]), int(t[1])

    def topic_types(self, topic):
        return dict(self.node.get_topic_names_and_types()).get(topic)

    def service_types(self, service):
        return dict(self.node.get_service_names_and_types()).get(service)


def _discovery_wait(args):
    timeout = getattr(args, "timeout", None)
    if timeout is not None:
        return timeout
    return getattr(args, "spin_time", None) or DEFAULT_DISCOVERY_WAIT


def _topic_class(graph, topic, type_name, args):
    """The message class of ``topic``: from ``--type`` or from the graph."""
    if type_name:
        cls = msgconv.import_interface(type_name, "msg")
        wanted = msgconv.type_name_of(cls)
        # A short wait lets the publishers' QoS (and a type clash) be seen first.
        known = graph.spin_until(lambda: graph.topic_types(topic),
                                 min(0.5, _discovery_wait(args)))
        if known and wanted not in known:
            raise CliError(f"topic '{topic}' has type {', '.join(known)}, not {wanted}")
        return cls
    types = graph.spin_until(lambda: graph.topic_types(topic), _discovery_wait(args))
    if not types:
        raise CliError(f"topic '{topic}' not found in the graph after "
                       f"{_discovery_wait(args):g} s (pass --type TYPE to wait for it)")
    if len(types) > 1:
        raise CliError(f"topic '{topic}' has several types ({', '.join(types)}): "
                       "choose one with --type")
    return msgconv.import_interface(types[0], "msg")


def _qos(graph, topic, args, depth):
    """QoS matching the publishers, as ros2 echo does; --qos-* options override."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliability, durability = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE
    infos = graph.node.get_publishers_info_by_topic(topic) if graph is not None else []
    if infos:
        if any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            reliability = ReliabilityPolicy.BEST_EFFORT
        if all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            durability = DurabilityPolicy.TRANSIENT_LOCAL
    if getattr(args, "qos_reliability", None):
        reliability = ReliabilityPolicy[args.qos_reliability.upper()]
    if getattr(args, "qos_durability", None):
        durability = DurabilityPolicy[args.qos_durability.upper()]
    depth = getattr(args, "qos_depth", None) or depth
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=reliability, durability=durability)


def _interrupted(err):
    return isinstance(err, KeyboardInterrupt) or type(err).__name__ == "ExternalShutdownException"


@contextlib.contextmanager
def _until_interrupted():
    """Let a verb's loop end quietly on Ctrl-C or rclpy's shutdown (any other error goes
    on): the ending ``topic echo``, ``topic pub`` and ``service call`` share."""
    try:
        yield
    except Exception as err:  # noqa: BLE001  (Ctrl-C arrives as rclpy's own exception)
        if not _interrupted(err):
            raise
    except KeyboardInterrupt:
        pass


# ------------------------------------------------------------------- verbs

def cmd_node_list(graph, args):
    graph.discover(args.spin_time)
    names = [f"{ns.rstrip('/')}/{name}" for name, ns in graph.node.get_node_names_and_namespaces()]
    shown = sorted(n for n in set(names) if args.all or not is_hidden(n))
    if len(names) != len(set(names)):
        note("WARNING: some nodes in the graph share an exact name; this can cause problems")
    if args.count_nodes:
        out(str(len(shown)))
    else:
        for name in shown:
            out(name)
    return 0


def _split_node_name(name):
    full = expand_name(name)
    ns, _, base = full.rpartition("/")
    return full, base, ns or "/"


def _wait_for_node(graph, name, args):
    """Discover the graph and check ``name`` is in it: (full name, base name, namespace)."""
    full, base, ns = _split_node_name(name)
    graph.discover(args.spin_time, nodes=[(base, ns)])
    if graph.interfaces(base, ns) is None:
        if not graph.spin_until(lambda: graph.interfaces(base, ns) is not None, args.timeout):
            raise CliError(f"node '{full}' not found in the graph (ros2lite node list shows the nodes)")
        graph.discover(SETTLE, nodes=[(base, ns)])
    return full, base, ns


def cmd_node_info(graph, args):
    full, base, ns = _wait_for_node(graph, args.node, args)
    publishers, subscribers, servers, clients = graph.interfaces(base, ns) or ([],) * 4
    out(full)
    for title, entries in (("Subscribers", subscribers), ("Publishers", publishers),
                           ("Service Servers", servers), ("Service Clients", clients)):
        out(f"  {title}:")
        for name, types in entries:
            if args.include_hidden or not is_hidden(name):
                out(f"    {name}: {', '.join(types)}")
    out("  Action Servers:")
    out("  Action Clients:")
    return 0


# -- parameters: the standard rcl_interfaces services every node offers ---------

_PARAM_TYPE_NAMES = {1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array",
                     6: "boolean array", 7: "integer array", 8: "double array", 9: "string array"}
_PARAM_VALUE_WORDS = {1: "Boolean", 2: "Integer", 3: "Double", 4: "String", 5: "Byte array",
                      6: "Boolean array", 7: "Integer array", 8: "Double array", 9: "String array"}


def _param_call(graph, node_full, service, srv_type, request, timeout):
    name = f"{node_full.rstrip('/')}/{service}"
    client = graph.node.create_client(srv_type, name)
    try:
        if not graph.spin_until(client.service_is_ready, timeout):
            raise CliError(f"node '{node_full}' offers no {service} service (is it a ROS 2 node "
                           "with parameter services?)")
        future = client.call_async(request)
        if not graph.spin_until(future.done, timeout):
            client.remove_pending_request(future)
            raise CliError(f"no answer from {name} within {timeout:g} s")
        return future.result()
    finally:
        graph.node.destroy_client(client)


def _param_names(graph, node_full, timeout):
    from rcl_interfaces.srv import ListParameters
    result = _param_call(graph, node_full, "list_parameters", ListParameters,
                         ListParameters.Request(), timeout).result
    return sorted(result.names)


def _param_values(graph, node_full, names, timeout):
    """{name: ParameterValue} of ``names`` on the node; a CliError for an undeclared one."""
    from rcl_interfaces.srv import GetParameters
    values = _param_call(graph, node_full, "get_parameters", GetParameters,
                         GetParameters.Request(names=list(names)), timeout).values
    found = dict(zip(names, values))
    missing = [n for n in names if n not in found or found[n].type == 0]
    if missing:
        known = _param_names(graph, node_full, timeout)
        raise CliError(f"parameter {', '.join(repr(n) for n in missing)} not declared on "
                       f"'{node_full}'; it has: {', '.join(known)}")
    return found


def _plain_value(value):
    from rclpy.parameter import parameter_value_to_python
    v = parameter_value_to_python(value)
    return list(v) if isinstance(v, (tuple, bytes)) or type(v).__name__ == "array" else v


def _value_text(value):
    v = _plain_value(value)
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, str) else str(v)


def cmd_param_list(graph, args):
    if args.node:
        nodes = [_wait_for_node(graph, args.node, args)[0]]
    else:
        graph.discover(args.spin_time)
        nodes = sorted({f"{ns.rstrip('/')}/{n}" for n, ns in graph.node.get_node_names_and_namespaces()
                        if not is_hidden(f"{ns.rstrip('/')}/{n}")})
    for full in nodes:
        try:
            names = _param_names(graph, full, args.timeout)
        except CliError as err:
            note(f"{PROG}: {err}")
            continue
        types = {}
        if args.param_type and names:
            types = {n: _PARAM_TYPE_NAMES.get(v.type, "not set")
                     for n, v in _param_values(graph, full, names, args.timeout).items()}
        out(f"{full}:")
        for name in names:
            out(f"  {name} (type: {types[name]})" if name in types else f"  {name}")
    return 0


def cmd_param_get(graph, args):
    full, _, _ = _wait_for_node(graph, args.node, args)
    value = _param_values(graph, full, [args.name], args.timeout)[args.name]
    if args.hide_type:
        out(_value_text(value))
    else:
        out(f"{_PARAM_VALUE_WORDS.get(value.type, 'Unknown')} value is: {_value_text(value)}")
    return 0


def cmd_param_set(graph, args):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import get_parameter_value
    full, _, _ = _wait_for_node(graph, args.node, args)
    value = get_parameter_value(args.value)   # YAML, as ros2 param set reads it
    request = SetParameters.Request(parameters=[ParameterMsg(name=args.name, value=value)])
    result = _param_call(graph, full, "set_parameters", SetParameters, request,
                         args.timeout).results[0]
    if not result.successful:
        raise CliError(f"setting parameter '{args.name}' failed: {result.reason}")
    out("Set parameter successful")
    return 0


def cmd_param_describe(graph, args):
    from rcl_interfaces.srv import DescribeParameters
    full, _, _ = _wait_for_node(graph, args.node, args)
    values = _param_values(graph, full, args.names, args.timeout)
    descriptors = _param_call(graph, full, "describe_parameters", DescribeParameters,
                              DescribeParameters.Request(names=list(args.names)),
                              args.timeout).descriptors
    for name, d in zip(args.names, descriptors):
        out(f"Parameter name: {name}")
        out(f"  Type: {_PARAM_TYPE_NAMES.get(values[name].type, 'not set')}")
        if d.description:
            out(f"  Description: {d.description}")
        out("  Constraints:")
        if d.read_only:
            out("    Read only: true")
        if d.dynamic_typing:
            out("    Dynamic typing: true")
        if d.additional_constraints:
            out(f"    Additional constraints: {d.additional_constraints}")
        for r in list(d.integer_range) + list(d.floating_point_range):
            out(f"    Min value: {r.from_value}")
            out(f"    Max value: {r.to_value}")
            if r.step:
                out(f"    Step: {r.step}")
    return 0


def cmd_param_dump(graph, args):
    full, _, _ = _wait_for_node(graph, args.node, args)
    names = _param_names(graph, full, args.timeout)
    values = _param_values(graph, full, names, args.timeout) if names else {}
    params = {n: _plain_value(values[n]) for n in names}
    out(msgconv.dump_yaml({full: {"ros__parameters": params}}).rstrip("\n"))
    return 0


def _list_names(pairs, args, include_hidden):
    shown = sorted((n, t) for n, t in pairs if include_hidden or not is_hidden(n))
    if args.count:
        out(str(len(shown)))
        return 0
    for name, types in shown:
        out(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def cmd_topic_list(graph, args):
    graph.discover(args.spin_time)
    return _list_names(graph.node.get_topic_names_and_types(), args, args.include_hidden_topics)


def cmd_service_list(graph, args):
    graph.discover(args.spin_time)
    return _list_names(graph.node.get_service_names_and_types(), args,
                       args.include_hidden_services)


def _graph_types(graph, kind, name, args):
    """The types of the topic or service ``name`` (``kind``), waited for in the graph;
    a CliError if it does not appear. The lookup of the ``type`` verbs and ``topic info``."""
    lookup = graph.topic_types if kind == "topic" else graph.service_types
    types = graph.spin_until(lambda: lookup(name), _discovery_wait(args))
    if not types:
        raise CliError(f"{kind} '{name}' not found in the graph")
    return types


def cmd_topic_type(graph, args):
    for t in _graph_types(graph, "topic", expand_name(args.topic), args):
        out(t)
    return 0


def cmd_topic_info(graph, args):
    topic = expand_name(args.topic)
    types = _graph_types(graph, "topic", topic, args)
    graph.discover(args.spin_time, topics=(topic,))   # every endpoint, each with its node
    pubs = graph.node.get_publishers_info_by_topic(topic)
    subs = graph.node.get_subscriptions_info_by_topic(topic)
    out(f"Type: {', '.join(types)}")
    out(f"Publisher count: {len(pubs)}")
    if args.verbose:
        for info in pubs:
            out(f"  {info.node_namespace.rstrip('/')}/{info.node_name} "
                f"({info.qos_profile.reliability.name.lower()}, "
                f"{info.qos_profile.durability.name.lower()})")
    out(f"Subscription count: {len(subs)}")
    if args.verbose:
        for info in subs:
            out(f"  {info.node_namespace.rstrip('/')}/{info.node_name} "
                f"({info.qos_profile.reliability.name.lower()}, "
                f"{info.qos_profile.durability.name.lower()})")
    return 0


def _truncate_length(args):
    return None if args.full_length else args.truncate_length


def cmd_topic_echo(graph, args):
    topic = expand_name(args.topic)
    cls = _topic_class(graph, topic, args.type, args)
    wanted = 1 if args.once else args.count
    trunc = _truncate_length(args)
    received = [0]

    def callback(msg):
        if wanted and received[0] >= wanted:
            return
        received[0] += 1
        data = msgconv.message_to_dict(msg, trunc, args.no_arr, args.no_str)
        out(msgconv.dump_yaml(data, flow_style=args.flow_style).rstrip("\n"))
        out("---")

    graph.node.create_subscription(cls, topic, callback, _qos(graph, topic, args, 10))
    start = time.monotonic()
    with _until_interrupted():
        while not wanted or received[0] < wanted:
            if args.timeout is not None:
                left = start + args.timeout - time.monotonic()
                if left <= 0:
                    got = f" (got {received[0]} of {wanted})" if wanted else ""
                    raise CliError(f"timed out after {args.timeout:g} s waiting for messages "
                                   f"on '{topic}'{got}")
                graph.spin_once(min(0.1, left))
            else:
                graph.spin_once(0.1)
    return 0


def cmd_topic_hz(graph, args):
    topic = expand_name(args.topic)
    cls = _topic_class(graph, topic, args.type, args)
    stats = RateStats(args.window)

    def callback(_raw, info):
        stamp = info.get("received_timestamp") if isinstance(info, dict) else None
        stats.add(stamp * 1e-9 if stamp else time.time())

    graph.node.create_subscription(cls, topic, callback, _qos(graph, topic, args, 100),
                                   raw=True)
    start = last_print = time.monotonic()
    printed_count = 0
    finished = False
    try:
        while True:
            now = time.monotonic()
            if args.count and stats.count >= args.count:
                finished = True
                break
            if args.duration is not None and now - start >= args.duration:
                finished = True
                break
            if args.timeout is not None and stats.count == 0 and now - start >= args.timeout:
                raise CliError(f"timed out after {args.timeout:g} s: no message on '{topic}'")
            if now - last_print >= 1.0:
                last_print = now
                if stats.count > printed_count and stats.stats():
                    out(RateStats.format(stats.stats()))
                    printed_count = stats.count
                else:
                    out("no new messages")
            graph.spin_once(0.05)
    except Exception as err:  # noqa: BLE001
        if not _interrupted(err):
            raise
        finished = True
    except KeyboardInterrupt:
        finished = True
    if finished:
        result = stats.stats()
        if result is None:
            raise CliError(f"fewer than 2 messages on '{topic}': no rate")
        if stats.count != printed_count:
            out(RateStats.format(result))
    return 0


def _mentions_now(values):
    if isinstance(values, str):
        return values in ("now", "auto")
    if isinstance(values, dict):
        return any(_mentions_now(v) for v in values.values())
    if isinstance(values, list):
        return any(_mentions_now(v) for v in values)
    return False


def cmd_topic_pub(graph, args):
    topic = expand_name(args.topic)
    cls = msgconv.import_interface(args.type, "msg")
    values = msgconv.load_yaml(args.values)
    msg = msgconv.dict_to_message(cls, values, graph.now)
    restamp = _mentions_now(values)
    known = graph.spin_until(lambda: graph.topic_types(topic), 0.5)
    if known and msgconv.type_name_of(cls) not in known:
        raise CliError(f"topic '{topic}' has type {', '.join(known)}, "
                       f"not {msgconv.type_name_of(cls)}")
    times = 1 if args.once else args.times
    wait_subs = args.wait_matching_subscriptions
    if wait_subs is None:
        wait_subs = 1 if times else 0
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    qos = QoSProfile(depth=args.qos_depth or 10,
                     reliability=ReliabilityPolicy[(args.qos_reliability or "reliable").upper()],
                     durability=DurabilityPolicy[(args.qos_durability or "volatile").upper()])
    pub = graph.node.create_publisher(cls, topic, qos)
    with _until_interrupted():
        if wait_subs:
            note(f"Waiting for at least {wait_subs} matching subscription(s)...")
            if not graph.spin_until(lambda: pub.get_subscription_count() >= wait_subs,
                                    args.timeout):
                raise CliError(f"no {wait_subs} matching subscription(s) on '{topic}' "
                               f"within {args.timeout:g} s")
        out("publisher: beginning loop")
        period = 1.0 / args.rate
        next_time = time.monotonic()
        count = 0
        while True:
            if restamp:
                msg = msgconv.dict_to_message(cls, values, graph.now)
            pub.publish(msg)
            count += 1
            if args.print and count % args.print == 0:
                out(f"publishing #{count}: {msgconv.type_name_of(cls)}")
                out(msgconv.dump_yaml(msgconv.message_to_dict(msg, 128)).rstrip("\n"))
                out("")
            if times and count >= times:
                break
            next_time += period
            while time.monotonic() < next_time:
                graph.spin_once(min(0.05, next_time - time.monotonic()))
        graph.spin_for(args.keep_alive)
    return 0


def cmd_service_type(graph, args):
    for t in _graph_types(graph, "service", expand_name(args.service), args):
        out(t)
    return 0


def cmd_service_call(graph, args):
    service = expand_name(args.service)
    srv = msgconv.import_interface(args.type, "srv")
    wanted = msgconv.type_name_of(srv)
    request = msgconv.dict_to_message(srv.Request, msgconv.load_yaml(args.values), graph.now)
    # Check the type before our own client enters the graph (its type would be listed too).
    start = time.monotonic()
    known = graph.spin_until(lambda: graph.service_types(service), min(0.2, args.timeout))
    if not known:
        note("waiting for service to become available...")
        known = graph.spin_until(lambda: graph.service_types(service), args.timeout)
    if known and wanted not in known:
        raise CliError(f"service '{service}' has type {', '.join(known)}, not {wanted}")
    client = graph.node.create_client(srv, service)
    left = max(0.0, start + args.timeout - time.monotonic())
    if not known or not graph.spin_until(client.service_is_ready, left):
        raise CliError(f"service '{service}' not available after {args.timeout:g} s")
    period = 1.0 / args.rate if args.rate else None
    with _until_interrupted():
        while True:
            start = time.monotonic()
            out("requester: making request:")
            out(msgconv.dump_yaml(msgconv.message_to_dict(request)).rstrip("\n"))
            out("")
            future = client.call_async(request)
            if not graph.spin_until(future.done, args.timeout):
                client.remove_pending_request(future)
                raise CliError(f"no response from '{service}' within {args.timeout:g} s")
            if future.exception() is not None:
                raise CliError(f"the call failed: {future.exception()}")
            out("response:")
            out(msgconv.dump_yaml(msgconv.message_to_dict(future.result())).rstrip("\n"))
            out("")
            if period is None:
                return 0
            graph.spin_for(max(0.0, start + period - time.monotonic()))
    return 0


def cmd_interface_show(_graph, args):
    comments = "none" if args.no_comments else ("all" if args.all_comments else "top")
    out(msgconv.interface_definition(args.type, comments=comments))
    return 0


def _interface_index():
    """{package: ['pkg/kind/Name', ...]} from the ament index's rosidl_interfaces."""
    found = {}
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        index = os.path.join(prefix, "share", "ament_index", "resource_index",
                             "rosidl_interfaces")
        if not prefix or not os.path.isdir(index):
            continue
        for pkg in sorted(os.listdir(index)):
            if pkg in found:
                continue
            with open(os.path.join(index, pkg), encoding="utf-8") as fh:
                entries = [line.strip() for line in fh if line.strip()]
            names = sorted({f"{pkg}/{e.rsplit('.', 1)[0]}" for e in entries
                            if e.endswith((".msg", ".srv", ".action"))})
            found[pkg] = names
    return found


def cmd_interface_list(_graph, _args):
    for _pkg, names in sorted(_interface_index().items()):
        for name in names:
            out(name)
    return 0


def cmd_interface_package(_graph, args):
    names = _interface_index().get(args.package)
    if names is None:
        raise CliError(f"package '{args.package}' has no interfaces in AMENT_PREFIX_PATH")
    for name in names:
        out(name)
    return 0


# ------------------------------------------------------------------ parser

def _add_spin_time(p, default=DEFAULT_SPIN_TIME):
    p.add_argument("--spin-time", type=nonnegative_float, default=default,
                   help=f"seconds to discover the graph, at least (default {default}); "
                   "lists wait on while the graph is still changing")


def _add_qos(p):
    p.add_argument("--qos-reliability", choices=["reliable", "best_effort"],
                   help="default: match the publishers (ros2's rule)")
    p.add_argument("--qos-durability", choices=["volatile", "transient_local"],
                   help="default: match the publishers (ros2's rule)")
    p.add_argument("--qos-depth", type=positive_int, help="history depth")


def build_parser():
    parser = argparse.ArgumentParser(
        prog=PROG, description="ros2-style graph inspection without ros2cli "
        "(append --ros-args ... for rclpy).")
    commands = parser.add_subparsers(dest="command", metavar="{node,topic,service,interface,param,bag}")

    def group(name, help_text):
        p = commands.add_parser(name, help=help_text)
        sub = p.add_subparsers(dest="verb", metavar="VERB")
        p.set_defaults(func=None, parser=p)
        return sub

    def verb(sub, name, func, help_text, ros=True):
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func, ros=ros)
        return p

    def list_verb(sub, kind, func):
        """``topic list`` and ``service list``: ros2's -t, -c and hidden-name options,
        the same for both kinds but for the kind in their names."""
        p = verb(sub, "list", func, f"list the {kind}s")
        p.add_argument("-t", "--show-types", action="store_true", help=f"add each {kind}'s type")
        p.add_argument("-c", f"--count-{kind}s", dest="count", action="store_true",
                       help="print only the count")
        p.add_argument(f"--include-hidden-{kind}s", action="store_true")
        _add_spin_time(p)

    def type_verb(sub, kind, func):
        """``topic type`` and ``service type``: one name, waited for in the graph."""
        p = verb(sub, "type", func, f"print a {kind}'s type")
        p.add_argument(kind)
        _add_spin_time(p, DEFAULT_DISCOVERY_WAIT)

    nodes = group("node", "nodes of the graph")
    p = verb(nodes, "list", cmd_node_list, "list the nodes (fully qualified names)")
    p.add_argument("-a", "--all", action="store_true", help="include hidden nodes")
    p.add_argument("-c", "--count-nodes", action="store_true", help="print only the count")
    _add_spin_time(p)

    p = verb(nodes, "info", cmd_node_info, "a node's publishers, subscribers, services and clients")
    p.add_argument("node")
    p.add_argument("--include-hidden", action="store_true", help="show hidden topics and services")
    _add_spin_time(p)
    p.add_argument("--timeout", type=positive_float, default=DEFAULT_DISCOVERY_WAIT,
                   help=f"seconds to wait for the node to appear (default {DEFAULT_DISCOVERY_WAIT:g})")

    params = group("param", "parameters of a node (its rcl_interfaces services)")

    def param_verb(name, func, help_text, node_optional=False):
        p = verb(params, name, func, help_text)
        if node_optional:
            p.add_argument("node", nargs="?", help="default: every node")
        else:
            p.add_argument("node")
        _add_spin_time(p)
        p.add_argument("--timeout", type=positive_float, default=5.0,
                       help="seconds to wait for the node and each answer (default 5)")
        return p

    p = param_verb("list", cmd_param_list, "list the parameters of a node (or of every node)",
                   node_optional=True)
    p.add_argument("--param-type", action="store_true", help="add each parameter's type")
    p = param_verb("get", cmd_param_get, "print a parameter's value")
    p.add_argument("name")
    p.add_argument("--hide-type", action="store_true", help="print the value alone")
    p = param_verb("set", cmd_param_set, "set a parameter (the value is YAML, as ros2 param set)")
    p.add_argument("name")
    p.add_argument("value")
    p = param_verb("describe", cmd_param_describe, "a parameter's type, description and constraints")
    p.add_argument("names", nargs="+", metavar="name")
    param_verb("dump", cmd_param_dump, "every parameter of a node as a --params-file YAML")

    from ros2lite import bag_cli
    bag_cli.add_parser(group("bag", "record, inspect and play MCAP bags (ros2 bag's format)"),
                       verb, _add_spin_time)

    topics = group("topic", "topics of the graph")
    list_verb(topics, "topic", cmd_topic_list)
    type_verb(topics, "topic", cmd_topic_type)

    p = verb(topics, "info", cmd_topic_info, "type, publisher and subscription counts")
    p.add_argument("topic")
    p.add_argument("-v", "--verbose", action="store_true", help="list the endpoints")
    _add_spin_time(p)
    p.add_argument("--timeout", type=positive_float, default=DEFAULT_DISCOVERY_WAIT,
                   help=f"seconds to wait for the topic to appear (default {DEFAULT_DISCOVERY_WAIT:g})")

    p = verb(topics, "echo", cmd_topic_echo, "print messages as YAML, '---' after each")
    p.add_argument("topic")
    p.add_argument("type_pos", nargs="?", metavar="TYPE",
                   help="message type (as ros2: optional positional); same as --type")
    p.add_argument("--type", help="message type; default: the topic's type in the graph")
    p.add_argument("-n", "--count", type=nonnegative_int, default=0,
                   help="exit after N messages (default: run until Ctrl-C)")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--timeout", type=positive_float,
                   help="fail (exit 1) if the messages did not arrive within S seconds")
    p.add_argument("-f", "--full-length", action="store_true",
                   help="print arrays and strings in full")
    p.add_argument("-l", "--truncate-length", type=nonnegative_int,
                   default=msgconv.DEFAULT_TRUNCATE_LENGTH,
                   help="cut arrays and strings after N elements (default 128, as ros2)")
    p.add_argument("--no-arr", action="store_true", help="leave array fields out")
    p.add_argument("--no-str", action="store_true", help="leave string fields out")
    p.add_argument("--flow-style", action="store_true", help="one line per message")
    _add_qos(p)
    p.set_defaults(spin_time=None)

    p = verb(topics, "hz", cmd_topic_hz, "print the rate of a topic (wall time)")
    p.add_argument("topic")
    p.add_argument("--type", help="message type; default: the topic's type in the graph")
    p.add_argument("-w", "--window", type=positive_int, default=10000,
                   help="intervals in the sliding window (default 10000)")
    stop = p.add_mutually_exclusive_group()
    stop.add_argument("-n", "--count", type=positive_int,
                      help="exit after N messages, printing the final statistics")
    stop.add_argument("--duration", type=positive_float,
                      help="exit after S seconds, printing the final statistics")
    p.add_argument("--timeout", type=positive_float,
                   help="fail (exit 1) if no message arrives within S seconds")
    _add_qos(p)
    p.set_defaults(spin_time=None)

    p = verb(topics, "pub", cmd_topic_pub, "publish a message given as YAML")
    p.add_argument("topic")
    p.add_argument("type")
    p.add_argument("values", nargs="?", default="{}",
                   help="YAML, e.g. '{x: 1.0}'; Time fields take 'now', Header 'auto'")
    p.add_argument("-r", "--rate", type=positive_float, default=1.0, help="Hz (default 1)")
    p.add_argument("-1", "--once", action="store_true", help="publish once and exit")
    p.add_argument("-t", "--times", type=nonnegative_int, default=0,
                   help="publish N times and exit (default 0: until Ctrl-C)")
    p.add_argument("-w", "--wait-matching-subscriptions", type=nonnegative_int,
                   help="wait for N subscriptions first (default 1 with --once/--times)")
    p.add_argument("--timeout", type=positive_float,
                   help="fail if the subscriptions do not appear within S seconds")
    p.add_argument("-p", "--print", type=nonnegative_int, default=1,
                   help="print every N-th message (0: never; default 1)")
    p.add_argument("--keep-alive", type=nonnegative_float, default=0.1,
                   help="seconds to stay after the last message (default 0.1)")
    _add_qos(p)

    services = group("service", "services of the graph")
    list_verb(services, "service", cmd_service_list)
    type_verb(services, "service", cmd_service_type)

    p = verb(services, "call", cmd_service_call, "call a service; print request and response")
    p.add_argument("service")
    p.add_argument("type")
    p.add_argument("values", nargs="?", default="{}", help="request as YAML, e.g. '{a: 1}'")
    p.add_argument("--timeout", type=positive_float, default=10.0,
                   help="seconds to wait for the service, then for the response (default 10)")
    p.add_argument("-r", "--rate", type=positive_float,
                   help="repeat the call at this rate (Hz) until Ctrl-C")

    interfaces = group("interface", "message and service definitions (no ROS graph needed)")
    p = verb(interfaces, "show", cmd_interface_show, "print a .msg/.srv with nested types",
             ros=False)
    p.add_argument("type", help="pkg/msg/Name, pkg/srv/Name or pkg/Name")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--all-comments", action="store_true",
                       help="keep the comments of nested types too")
    which.add_argument("--no-comments", action="store_true", help="drop every comment")
    verb(interfaces, "list", cmd_interface_list, "list every interface type", ros=False)
    p = verb(interfaces, "package", cmd_interface_package, "list a package's interfaces",
             ros=False)
    p.add_argument("package")
    return parser


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in argv:
        at = argv.index("--ros-args")
        argv, ros_args = argv[:at], argv[at:]
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        (getattr(args, "parser", None) or parser).print_help(sys.stderr)
        return 2
    if getattr(args, "type_pos", None):
        if args.type and args.type != args.type_pos:
            parser.error("give the type once: positional TYPE or --type")
        args.type = args.type_pos
    graph = None
    code = 1
    try:
        if args.ros:
            graph = Graph(ros_args)
        code = args.func(graph, args) or 0
    except CliError as err:
        note(f"{PROG}: error: {err}")
        code = err.code
    except (InterfaceError, ConversionError) as err:
        note(f"{PROG}: error: {err}")
    except BrokenPipeError:
        # `ros2lite topic echo /x | head`: stop quietly.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 0
    except KeyboardInterrupt:
        code = 0
    except Exception as err:  # noqa: BLE001
        if _interrupted(err):
            code = 0
        elif graph is None:
            raise
        else:                   # close() ends the process: the traceback first
            traceback.print_exc()
    finally:
        if graph is not None:
            graph.close(code)   # does not return
    return code


if __name__ == "__main__":
    sys.exit(main())
