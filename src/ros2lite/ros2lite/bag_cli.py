"""``ros2lite bag``: record, inspect and play bags in the format ``ros2 bag`` writes.

    ros2lite bag record [-o OUT] (-a | TOPIC...) [--duration S] [--include-hidden-topics]
    ros2lite bag info BAG
    ros2lite bag play BAG [-r RATE] [--topics TOPIC...] [--clock-only]

A bag is a folder OUT/ with ``OUT_0.mcap`` and ``metadata.yaml``, as ``ros2 bag
record -s mcap`` makes it: MCAP with profile ``ros2``, each channel's messages as
the CDR bytes that arrived (raw subscriptions: nothing is deserialized), each
schema the ``ros2msg`` text of the type with its nested definitions, and the
publishers' QoS in the channel's ``offered_qos_profiles``. ``ros2 bag``, Foxglove
and the ``mcap`` readers open it; ``BAG`` may be the folder or the .mcap file.

Record: ``-a`` takes every topic (hidden ones with ``--include-hidden-topics``),
and keeps discovering: a topic that appears later is recorded from then on. A
latched publisher (transient local) is recorded with a latched subscription, so
its last message is in the bag too. Each message's log time is its reception time
(wall clock, ns), its publish time the publisher's source timestamp. Ctrl-C (or
``--duration``) ends the recording; the counts per topic are printed then.

Play publishes every message at its recorded pace (``-r`` scales it), with the
recorded types and QoS; the bag's own /clock goes out with the rest, so nodes with
``use_sim_time`` follow the recorded sim time.
"""
import os
import signal
import time

from ros2lite import msgconv

PROFILE_SEP = "=" * 80
TOPIC_RESCAN_S = 0.5


def ros2msg_schema(type_name):
    """The ``ros2msg`` schema text of a message type: its .msg file, then every nested
    type once, each after a line of 80 '=' and ``MSG: pkg/Name`` (what rosbag2 writes)."""
    path, pkg, _, base = msgconv.find_interface_file(type_name)
    with open(path, encoding="utf-8") as fh:
        parts = [fh.read().rstrip("\n")]
    seen, todo = {f"{pkg}/{base}"}, [(parts[0], pkg)]
    while todo:
        text, text_pkg = todo.pop(0)
        for line in text.splitlines():
            token = msgconv._field_type_of_line(line)
            nested = None if token is None else msgconv._nested_name(token, text_pkg)
            if nested is None or nested in seen:
                continue
            seen.add(nested)
            npath, npkg, _, _ = msgconv.find_interface_file(nested.replace("/", "/msg/", 1))
            with open(npath, encoding="utf-8") as fh:
                ntext = fh.read().rstrip("\n")
            parts.append(f"{PROFILE_SEP}\nMSG: {nested}\n{ntext}")
            todo.append((ntext, npkg))
    return "\n".join(parts) + "\n"


def _duration_yaml(d):
    ns = d.nanoseconds if d is not None else 0
    if ns <= 0 or ns >= 2**63 - 1:          # "infinite", as rosbag2 writes it
        return {"sec": 2147483647, "nsec": 4294967295}
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def qos_yaml(profiles):
    """rosbag2's offered_qos_profiles (a YAML string) for a list of rclpy QoSProfiles."""
    import yaml
    rows = [{"history": int(q.history.value), "depth": int(q.depth),
             "reliability": int(q.reliability.value), "durability": int(q.durability.value),
             "deadline": _duration_yaml(q.deadline), "lifespan": _duration_yaml(q.lifespan),
             "liveliness": int(q.liveliness.value),
             "liveliness_lease_duration": _duration_yaml(q.liveliness_lease_duration),
             "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
            for q in profiles]
    return yaml.safe_dump(rows, sort_keys=False) if rows else ""


def _latched(qos_text):
    """Whether every offered profile in ``qos_text`` is transient local (durability 1)."""
    import yaml
    try:
        rows = yaml.safe_load(qos_text) or []
    except yaml.YAMLError:
        return False
    return bool(rows) and all(int(r.get("durability", 2)) == 1 for r in rows)


def _best_effort(qos_text):
    import yaml
    try:
        rows = yaml.safe_load(qos_text) or []
    except yaml.YAMLError:
        return False
    return any(int(r.get("reliability", 1)) == 2 for r in rows)


class BagWriter:
    """One bag folder being written: the .mcap file and, at close, metadata.yaml."""

    def __init__(self, folder):
        from mcap.writer import CompressionType, Writer
        self.folder = os.path.abspath(folder)
        if os.path.exists(self.folder):
            raise FileExistsError(f"output folder '{folder}' already exists")
        os.makedirs(self.folder)
        self.file_name = os.path.basename(self.folder.rstrip("/")) + "_0.mcap"
        self.path = os.path.join(self.folder, self.file_name)
        self._fh = open(self.path, "wb")
        self._writer = Writer(self._fh, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="ros2lite (ros2lite.bag_cli)")
        self.channels = {}           # topic -> (channel id, type name, qos yaml)
        self.counts = {}
        self.first = self.last = None

    def add_topic(self, topic, type_name, qos_text):
        schema = self._writer.register_schema(name=type_name, encoding="ros2msg",
                                              data=ros2msg_schema(type_name).encode())
        channel = self._writer.register_channel(topic=topic, message_encoding="cdr",
                                                schema_id=schema,
                                                metadata={"offered_qos_profiles": qos_text})
        self.channels[topic] = (channel, type_name, qos_text)
        self.counts[topic] = 0

    def write(self, topic, data, log_time_ns, publish_time_ns):
        channel = self.channels[topic][0]
        self._writer.add_message(channel_id=channel, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns or log_time_ns,
                                 sequence=self.counts[topic])
        self.counts[topic] += 1
        self.first = log_time_ns if self.first is None else min(self.first, log_time_ns)
        self.last = log_time_ns if self.last is None else max(self.last, log_time_ns)

    def close(self):
        import yaml
        self._writer.finish()
        self._fh.close()
        start = self.first or 0
        duration = (self.last - self.first) if self.first is not None else 0
        total = sum(self.counts.values())
        info = {"rosbag2_bagfile_information": {
            "version": 8, "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t, "type": ty, "serialization_format": "cdr",
                                    "offered_qos_profiles": q, "type_description_hash": ""},
                 "message_count": self.counts[t]}
                for t, (_, ty, q) in sorted(self.channels.items())],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": {"recorded_by": "ros2lite bag record"},
            "ros_distro": "jazzy"}}
        with open(os.path.join(self.folder, "metadata.yaml"), "w", encoding="utf-8") as fh:
            yaml.safe_dump(info, fh, sort_keys=False)


def mcap_path(bag):
    """The .mcap file of a bag given as its folder or as the file itself."""
    if os.path.isdir(bag):
        files = sorted(f for f in os.listdir(bag) if f.endswith(".mcap"))
        if not files:
            raise FileNotFoundError(f"no .mcap file in '{bag}'")
        return os.path.join(bag, files[0])
    if not os.path.isfile(bag):
        raise FileNotFoundError(f"no bag at '{bag}'")
    return bag


def summary(bag):
    """(path, {topic: (type, count, qos yaml)}, start ns, end ns, size bytes) from the
    file's summary section (statistics and channels)."""
    from mcap.reader import make_reader
    path = mcap_path(bag)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summ = reader.get_summary()
        if summ is None or summ.statistics is None:
            raise ValueError(f"'{path}' has no summary section (a recording cut short?)")
        stats = summ.statistics
        topics = {}
        for cid, ch in summ.channels.items():
            schema = summ.schemas.get(ch.schema_id)
            topics[ch.topic] = (schema.name if schema else "?",
                                stats.channel_message_counts.get(cid, 0),
                                ch.metadata.get("offered_qos_profiles", ""))
        return path, topics, stats.message_start_time, stats.message_end_time, os.path.getsize(path)


# ------------------------------------------------------------------ verbs

def cmd_info(_graph, args):
    from ros2lite.graph_cli import CliError, out
    try:
        path, topics, start, end, size = summary(args.bag)
    except (OSError, ValueError) as err:
        raise CliError(str(err)) from err
    total = sum(c for _, c, _ in topics.values())
    out(f"Files:             {path}")
    out(f"Bag size:          {size / 1e6:.1f} MB")
    out("Storage id:        mcap")
    out(f"Duration:          {(end - start) * 1e-9 if total else 0.0:.3f}s")
    out(f"Start:             {time.strftime('%b %d %Y %H:%M:%S', time.localtime(start * 1e-9))}"
        f".{start % 10**9:09d} ({start * 1e-9:.9f})")
    out(f"End:               {time.strftime('%b %d %Y %H:%M:%S', time.localtime(end * 1e-9))}"
        f".{end % 10**9:09d} ({end * 1e-9:.9f})")
    out(f"Messages:          {total}")
    width = max((len(t) for t in topics), default=0)
    for i, (topic, (type_name, count, _)) in enumerate(sorted(topics.items())):
        head = "Topic information: " if i == 0 else " " * 19
        out(f"{head}Topic: {topic:<{width}} | Type: {type_name} | Count: {count} | "
            "Serialization Format: cdr")
    return 0


def _record_qos(graph, topic):
    """The recorder's QoS for ``topic`` (latched if every publisher is) and the publishers'
    profiles as rosbag2's YAML."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    profiles = [i.qos_profile for i in graph.node.get_publishers_info_by_topic(topic)]
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if profiles and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
        else DurabilityPolicy.VOLATILE)
    reliability = (ReliabilityPolicy.BEST_EFFORT if any(
        p.reliability == ReliabilityPolicy.BEST_EFFORT for p in profiles)
        else ReliabilityPolicy.RELIABLE)
    return (QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=reliability,
                       durability=durability), qos_yaml(profiles))


def cmd_record(graph, args):
    from ros2lite.graph_cli import CliError, expand_name, is_hidden, note, out
    if not args.all and not args.topics:
        raise CliError("name the topics to record, or -a for all of them", 2)
    wanted = {expand_name(t) for t in args.topics}
    folder = args.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    try:
        bag = BagWriter(folder)
    except OSError as err:
        raise CliError(str(err)) from err
    subs = {}
    ignored = set()
    stop = {"now": False}

    def on_signal(_signum, _frame):
        stop["now"] = True
    # Ctrl-C ends the recording, it does not abort it: the file must be finished.
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}

    def subscribe_new():
        for topic, types in graph.node.get_topic_names_and_types():
            if topic in subs or topic in ignored:
                continue
            if not ((args.all and (args.include_hidden_topics or not is_hidden(topic)))
                    or topic in wanted):
                continue
            if not graph.node.get_publishers_info_by_topic(topic):
                continue              # a subscriber alone: its QoS is not known yet
            if len(types) != 1:
                note(f"{topic}: several types ({', '.join(types)}); not recorded")
                ignored.add(topic)
                continue
            try:
                cls = msgconv.import_interface(types[0], "msg")
                qos, qos_text = _record_qos(graph, topic)
                bag.add_topic(topic, types[0], qos_text)
            except (msgconv.InterfaceError, OSError) as err:
                note(f"{topic}: {err}; not recorded")
                ignored.add(topic)
                continue

            def callback(data, info, topic=topic):
                received = int(info.get("received_timestamp") or time.time_ns())
                bag.write(topic, bytes(data), received, int(info.get("source_timestamp") or 0))
            subs[topic] = graph.node.create_subscription(cls, topic, callback, qos, raw=True)
            note(f"Subscribed to topic '{topic}'")

    try:
        graph.discover(args.spin_time)
        subscribe_new()
        missing = wanted - set(subs)
        if missing:
            note(f"waiting for {', '.join(sorted(missing))} to appear")
        out(f"Recording to '{bag.folder}'... (Ctrl-C ends it)")
        start = last_scan = time.monotonic()
        while not stop["now"]:
            now = time.monotonic()
            if args.duration is not None and now - start >= args.duration:
                break
            if now - last_scan >= TOPIC_RESCAN_S:
                last_scan = now
                subscribe_new()
            graph.spin_once(0.05)
        # What is already in the reader's queue belongs to the recording.
        for _ in range(20):
            graph.spin_once(0.0)
    except Exception as err:  # noqa: BLE001  (rclpy's shutdown exception ends it too)
        if type(err).__name__ != "ExternalShutdownException":
            bag.close()
            raise
    finally:
        for s, h in old.items():
            if h is not None:        # a handler rclpy installed in C reads back as None
                signal.signal(s, h)
    bag.close()
    total = sum(bag.counts.values())
    out(f"Recorded {total} messages on {len(bag.counts)} topics to {bag.path}")
    for topic, count in sorted(bag.counts.items()):
        out(f"  {topic}: {count} ({bag.channels[topic][1]})")
    return 0


def cmd_play(graph, args):
    from mcap.reader import make_reader
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from ros2lite.graph_cli import CliError, expand_name, note, out
    try:
        path, topics, start, end, _ = summary(args.bag)
    except (OSError, ValueError) as err:
        raise CliError(str(err)) from err
    only = {expand_name(t) for t in args.topics} if args.topics else None
    if args.clock_only:
        only = {"/clock"}
    pubs = {}
    for topic, (type_name, _, qos_text) in topics.items():
        if only is not None and topic not in only:
            continue
        try:
            cls = msgconv.import_interface(type_name, "msg")
        except msgconv.InterfaceError as err:
            note(f"{topic}: {err}; not played")
            continue
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=(ReliabilityPolicy.BEST_EFFORT if _best_effort(qos_text)
                                      else ReliabilityPolicy.RELIABLE),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if _latched(qos_text)
                                     else DurabilityPolicy.VOLATILE))
        pubs[topic] = graph.node.create_publisher(cls, topic, qos)
    if not pubs:
        raise CliError("nothing to play (no topic of the bag selected)")
    # Give subscribers a moment to match the new publishers before the first message.
    graph.spin_for(args.delay)
    out(f"Playing {path} ({len(pubs)} topics, rate {args.rate:g})")
    played = {t: 0 for t in pubs}
    t0_wall = time.monotonic()
    from ros2lite.graph_cli import _until_interrupted
    with _until_interrupted():
        with open(path, "rb") as fh:
            for _schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                pub = pubs.get(channel.topic)
                if pub is None:
                    continue
                due = t0_wall + (message.log_time - start) * 1e-9 / args.rate
                while True:
                    left = due - time.monotonic()
                    if left <= 0:
                        break
                    graph.spin_once(min(0.05, left))
                pub.publish(message.data)
                played[channel.topic] += 1
        graph.spin_for(0.2)
    out(f"Played {sum(played.values())} messages")
    for topic, count in sorted(played.items()):
        out(f"  {topic}: {count}")
    return 0


def add_parser(sub, verb, add_spin_time):
    """The ``bag`` verbs on ros2lite's parser (``verb`` and ``add_spin_time`` are its helpers)."""
    from gaze_common.cli_types import nonnegative_float, positive_float
    p = verb(sub, "record", cmd_record, "record topics to an MCAP bag (Ctrl-C to stop)")
    p.add_argument("topics", nargs="*", metavar="TOPIC")
    p.add_argument("-a", "--all", action="store_true", help="record every topic, also later ones")
    p.add_argument("-o", "--output", help="bag folder to create (default rosbag2_<date>-<time>)")
    p.add_argument("--include-hidden-topics", action="store_true")
    p.add_argument("--duration", type=positive_float, help="stop after S seconds (wall)")
    add_spin_time(p)
    p = verb(sub, "info", cmd_info, "print a bag's duration, topics and message counts", ros=False)
    p.add_argument("bag", help="bag folder or .mcap file")
    p = verb(sub, "play", cmd_play, "publish a bag's messages at their recorded pace")
    p.add_argument("bag", help="bag folder or .mcap file")
    p.add_argument("-r", "--rate", type=positive_float, default=1.0, help="pace factor (default 1)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument("--clock-only", action="store_true", help="play the bag's /clock alone")
    p.add_argument("--delay", type=nonnegative_float, default=0.5,
                   help="seconds to wait for subscribers to match before playing (default 0.5)")
