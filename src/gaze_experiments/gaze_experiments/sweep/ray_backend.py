"""Ray as the sweep's engine: one Ray actor per graph, on any machine of a Ray cluster.

Each actor (GraphActor) runs on one Ray node and owns one sweep agent there (the same
subprocess the local backend starts: ``local.Worker``), hence one graph of the five
nodes in a ROS domain of its own on that machine. DDS never leaves the machine's
loopback; only trial requests and result rows cross Ray. The actor picks the first
domain from ``--domain-base`` upward that no agent on its machine has claimed
(``domains``); the agent claims it and checks it is empty, and if that fails the
actor moves on to the next.

The driver talks to every actor with one outstanding call at a time, ``poll``: it
carries the next request (a trial) and returns the agent's events (ready, progress,
result, error, ...) as soon as there are any, or after ``POLL_S``. So the driver's
loop is the local one (runner.Sweep), and retries are the driver's: a trial whose
actor dies (its Ray worker process is killed, its node leaves the cluster) is queued
again with its attempt count and the actor replaced; Ray itself retries nothing,
so a trial is never run twice at once and every row is written once, by the driver.

If the actor's process dies, its agent gets SIGTERM from the kernel (pdeathsig) and
stops its nodes. Every actor checks that its machine runs the same code as the
driver (``code_fingerprint``); a node that does not stops the sweep.

With no ``address`` the driver starts a Ray instance of its own, bound to 127.0.0.1
only (node address, GCS, raylet, object manager and workers; no dashboard), in a
temporary session folder removed at the end. Usage statistics are off.
"""
import hashlib
import importlib.metadata
import importlib.util
import os
import secrets
import select
import shutil
import socket
import tempfile
import time
from pathlib import Path

from gaze_experiments.sweep.domains import candidates, is_claimed
from gaze_experiments.sweep.graph_options import DEFAULT_OPTIONS, GraphOptions
from gaze_experiments.sweep.local import Worker, available_cores

POLL_S = 1.0                # longest an actor's poll call blocks
CPUS_PER_GRAPH = 1.0        # Ray CPUs an actor reserves: as many graphs per node as it has CPUs
DOMAIN_TRIES = 40           # domains an actor tries on its machine before it gives up
PACKAGES = ("gaze_common", "perception", "gaze_sim", "visual_memory", "gaze_controller", "arm_executive",
            "gaze_experiments", "gaze_interfaces")
DEPENDENCIES = ("numpy", "pybullet", "opencv-python-headless", "ray")
LOOPBACK = ("127.0.0.1", "::ffff:127.0.0.1")
#: a proxy nobody listens on (the discard port): what Ray's processes try to fetch from
#: the network fails there, on loopback
DEAD_PROXY = "http://127.0.0.1:9"


def code_fingerprint():
    """A digest of the installed code and data of our packages (Python sources, JSON,
    YAML and interface files, in site-packages and share/) and of the versions of the
    libraries the results depend on: two machines with the same digest run the same code
    (the same trial where their numerics agree too: each row's machine column)."""
    h = hashlib.sha256()
    roots = []
    for pkg in PACKAGES:
        spec = importlib.util.find_spec(pkg)
        if spec is None or not spec.submodule_search_locations:
            h.update(f"missing {pkg}\n".encode())
            continue
        roots.append((pkg, Path(next(iter(spec.submodule_search_locations)))))
        for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
            share = Path(prefix) / "share" / pkg
            if prefix and share.is_dir():
                roots.append((f"share/{pkg}", share))
                break
    for name, root in roots:
        for path in sorted(root.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and \
                    path.suffix in (".py", ".json", ".yaml", ".msg", ".srv"):
                h.update(f"{name}/{path.relative_to(root)}\n".encode())
                h.update(path.read_bytes())
    for dist in DEPENDENCIES:
        try:
            h.update(f"{dist}=={importlib.metadata.version(dist)}\n".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{dist} missing\n".encode())
    return h.hexdigest()[:16]


class GraphActor:
    """A Ray actor owning one sweep agent (and so one graph) on the machine Ray placed it on."""

    def __init__(self, index, config):
        import ray
        self.index, self.config = index, config
        node_id = ray.get_runtime_context().get_node_id()
        self.node = f"{socket.gethostname()}/{node_id[:12]}"
        # The driver's --logs folder, on this machine, one subfolder per Ray node.
        self.logdir = Path(config["logdir"]) / f"ray-{socket.gethostname()}-{node_id[:12]}"
        self.domains = iter(candidates(config["domain_base"], DOMAIN_TRIES))
        self.pending = [dict(ev="placed", node=self.node, pid=os.getpid(), fingerprint=code_fingerprint())]
        self.worker = None
        self._spawn()

    def _spawn(self):
        for d in self.domains:
            if is_claimed(d):
                continue
            self.worker = Worker(self.index, d, self.logdir, self.config["rtf"], self.config["lockstep"],
                                 self.config["hold_timeout"], GraphOptions.from_config(self.config))
            self.pending.append(dict(ev="note", text=f"agent pid {self.worker.pid} on domain {d}"))
            return
        raise RuntimeError(f"no free ROS domain on {self.node} among {DOMAIN_TRIES} from "
                           f"{self.config['domain_base']}")

    def poll(self, timeout, send=None):
        """Send ``send`` (if any) to the agent, then return its events as soon as there are
        any (or after ``timeout`` s): {"events", "domain", "exit": None or why the agent is gone}."""
        events, self.pending = self.pending, []
        if send is not None:
            self.worker.send(send)      # a dead agent shows below
        deadline = time.monotonic() + timeout
        while True:
            w = self.worker
            if not w.eof:
                select.select([w], [], [], 0 if events else max(0.0, deadline - time.monotonic()))
                got = w.read_events()
                w.busy = getattr(w, "busy", False) or any(e.get("ev") == "busy" for e in got)
                events += got
            if w.eof or not w.alive():
                if getattr(w, "busy", False):
                    # Its domain was taken after all: on to the next one.
                    w.stop()
                    self._spawn()
                    events += self.pending
                    self.pending = []
                    continue
                return dict(events=events, domain=w.domain, exit=w.dead)
            if events or time.monotonic() >= deadline:
                return dict(events=events, domain=w.domain, exit=None)

    def stop(self):
        if self.worker is not None:
            self.worker.stop()
            self.worker = None
        return True


class RayWorker:
    """The driver's handle on one GraphActor (see local.Worker for what the driver reads)."""

    def __init__(self, index, actor):
        self.index, self.actor = index, actor
        self.node, self.domain, self.actor_pid = "?", -1, None
        self.ready, self.spec, self.attempt, self.progress, self.started_trial = False, None, 0, 0.0, None
        self.pids = {}
        self.ref = None             # the outstanding poll call
        self.outbox = None          # the request the next poll carries
        self.dead = None

    def send(self, message):
        self.outbox = message
        return True

    def describe(self):
        return f"worker {self.index} (Ray actor pid {self.actor_pid} on {self.node}, domain {self.domain})"


def _is_loopback(address):
    host = address.rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def _prepare_environment(local, loopback):
    """Environment Ray reads when it is imported and started."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"       # no usage report leaves the machine
    if loopback:
        # Given 127.0.0.1, Ray replaces it by the machine's external address (and binds its
        # servers there, or on all addresses) unless it believes multi-node clusters are
        # off: this is its switch. Off for a driver of a cluster on 127.0.0.1 too, or it
        # looks for the cluster at the external address.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    if local:
        # Even with usage stats off, the dashboard process Ray starts (UsageStatsHead alone,
        # without the dashboard) asks the cloud metadata services which cloud it is on:
        # HTTP to 169.254.169.254 and a DNS lookup of metadata.google.internal. Through a
        # proxy at a closed loopback port those requests fail at once, on loopback; Ray's
        # own gRPC (which reads the same variables) stays direct to 127.0.0.1.
        for name in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY"):
            os.environ[name] = DEAD_PROXY
        for name in ("no_proxy", "NO_PROXY"):
            os.environ[name] = "127.0.0.1,localhost,::1"
    if local and os.environ.get("RAY_AUTH_MODE", "token") != "disabled":
        # Token authentication with a token of this sweep alone, kept out of ~/.ray.
        os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))


def listening_off_loopback(root_pid):
    """Listening TCP/UDP sockets of ``root_pid`` and its descendants not on 127.0.0.1."""
    import psutil
    try:
        root = psutil.Process(root_pid)
        pids = {root.pid} | {p.pid for p in root.children(recursive=True)}
    except psutil.Error:
        return []
    bad = []
    for c in psutil.net_connections(kind="inet"):
        listens = c.status == psutil.CONN_LISTEN or c.type == socket.SOCK_DGRAM
        if c.pid in pids and c.laddr and listens and c.laddr.ip not in LOOPBACK:
            bad.append((c.pid, f"{c.laddr.ip}:{c.laddr.port}"))
    return bad


class RayPool:
    """GraphActors on a Ray cluster (or on a loopback-only Ray instance of this sweep)."""

    def __init__(self, logdir, rtf, lockstep, hold_timeout=None, domain_base=None, address=None,
                 temp_dir=None, log=print, options=DEFAULT_OPTIONS):
        self.log = log
        self.local = not address
        loopback = self.local or _is_loopback(address)
        _prepare_environment(self.local, loopback)
        import ray
        from ray._private import ray_constants
        if loopback and ray_constants.ENABLE_RAY_CLUSTER:
            raise RuntimeError("ray was imported before the sweep could keep its Ray instance on "
                               "127.0.0.1; start the sweep in a fresh process")
        self.ray = ray
        self.temp_dir, self.own_temp = temp_dir, False
        if domain_base is None:
            domain_base = int(os.environ.get("ROS_DOMAIN_ID", "100") or 100)
        self.config = dict(logdir=str(Path(logdir).resolve()), rtf=rtf, lockstep=lockstep,
                           hold_timeout=hold_timeout, domain_base=int(domain_base), **options.to_config())
        candidates(domain_base)     # a bad --domain-base fails here, not on every node
        t0 = time.monotonic()
        if self.local:
            if self.temp_dir is None:
                # Short: Ray's socket paths under it must stay below 108 bytes.
                self.temp_dir, self.own_temp = tempfile.mkdtemp(prefix="gaze-ray-"), True
            ray.init(_node_ip_address="127.0.0.1", include_dashboard=False, _temp_dir=str(self.temp_dir),
                     num_cpus=available_cores(), log_to_driver=False, namespace="gaze_sweep",
                     configure_logging=False)
            addresses = {n["NodeManagerAddress"] for n in ray.nodes()}
            bad = listening_off_loopback(os.getpid())
            if addresses != {"127.0.0.1"} or bad:
                self.close()
                raise RuntimeError(f"the local Ray instance is not on 127.0.0.1 only (nodes {addresses}, "
                                   f"listening {bad}): stopped it")
            where = f"a local Ray instance on 127.0.0.1 (session folder {self.temp_dir})"
        else:
            ray.init(address=address, log_to_driver=False, namespace="gaze_sweep", configure_logging=False)
            where = f"the Ray cluster at {address}"
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        self.fingerprint = code_fingerprint()
        self.log(f"Ray {ray.__version__}: {where}, {len(nodes)} node(s), "
                 f"{ray.cluster_resources().get('CPU', 0):g} CPUs, up in {time.monotonic() - t0:.1f} s; "
                 f"code {self.fingerprint}")
        # When an actor ends (ray.kill, or its driver died) Ray SIGKILLs the actor's child
        # processes, so the agent could not stop its graph or clean /dev/shm; without
        # that, the agent gets its SIGTERM from the kernel (pdeathsig) and does both.
        self.actor_class = ray.remote(GraphActor).options(
            num_cpus=CPUS_PER_GRAPH, max_restarts=0, max_task_retries=0, scheduling_strategy="SPREAD",
            runtime_env={"env_vars": {"RAY_kill_child_processes_on_worker_exit": "0"}})

    def default_jobs(self):
        return max(1, int(self.ray.cluster_resources().get("CPU", 1) // CPUS_PER_GRAPH))

    def spawn(self, index):
        return RayWorker(index, self.actor_class.remote(index, self.config))

    def wait(self, workers, timeout):
        ray = self.ray
        for w in workers:
            if w.dead is None and w.ref is None:
                w.ref = w.actor.poll.remote(POLL_S, w.outbox)
                w.outbox = None
        refs = {w.ref: w for w in workers if w.ref is not None}
        if not refs:
            time.sleep(timeout)
            return []
        ready, rest = ray.wait(list(refs), num_returns=1, timeout=timeout)
        if ready and rest:
            more, _ = ray.wait(rest, num_returns=len(rest), timeout=0)
            ready += more
        out = []
        for ref in ready:
            w = refs[ref]
            w.ref = None
            try:
                answer = ray.get(ref)
            except ray.exceptions.RayError as err:
                first = str(err).strip().splitlines()[0] if str(err).strip() else ""
                w.dead = f"lost its Ray actor: {type(err).__name__}: {first[:300]}"
                out.append((w, []))
                continue
            w.domain = answer["domain"]
            events = []
            for ev in answer["events"]:
                if ev.get("ev") == "placed":
                    w.node, w.actor_pid = ev["node"], ev["pid"]
                    if ev["fingerprint"] != self.fingerprint:
                        raise RuntimeError(f"{w.describe()} runs other code than this driver (code "
                                           f"{ev['fingerprint']}, here {self.fingerprint}): every machine "
                                           f"needs the same checkout, built")
                    ev = dict(ev="note", text=f"placed on {w.node} (Ray actor pid {w.actor_pid})")
                events.append(ev)
            if answer["exit"]:
                w.dead = f"lost its agent: {answer['exit']}"
            out.append((w, events))
        return out

    def stop_all(self, workers):
        """Stop every agent (in parallel), then end the actors."""
        ray = self.ray
        # An actor never placed (no free CPU in the cluster) has no agent to stop.
        refs = [w.actor.stop.remote() for w in workers if w.actor_pid is not None]
        if refs:
            ray.wait(refs, num_returns=len(refs), timeout=60.0)
        for w in workers:
            try:
                ray.kill(w.actor, no_restart=True)
            except Exception:       # already gone
                pass

    def close(self):
        try:
            self.ray.shutdown()
        finally:
            if self.own_temp and self.temp_dir:
                for _ in range(10):
                    shutil.rmtree(self.temp_dir, ignore_errors=True)
                    if not os.path.exists(self.temp_dir):
                        break
                    time.sleep(0.5)
