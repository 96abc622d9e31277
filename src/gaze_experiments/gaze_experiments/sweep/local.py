"""Local workers: sweep agents as subprocesses of this machine (plain Python, no ROS).

Each agent (gaze_experiments.sweep.agent) runs in a new session (process group) of its
own, under ``setpriv --pdeathsig TERM`` so the kernel signals it when its parent dies,
however it dies; the agent then stops its nodes. Whoever stops an agent removes what
it leaves in /dev/shm once nobody uses it. The same Worker serves the Ray backend,
where a Ray actor on each machine is the agent's parent.
"""
import itertools
import json
import os
import select
import signal
import socket
import subprocess
import sys
from pathlib import Path

from gaze_common.fastdds_shm import fastdds_files, mapped_shm, reap
from gaze_common.numerics import pinned_env
from gaze_experiments.sweep.agent import pdeathsig_prefix
from gaze_experiments.sweep.domains import candidates
from gaze_experiments.sweep.graph_options import DEFAULT_OPTIONS


def available_cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class Worker:
    """The handle on one worker agent (a subprocess in its own session).

    What the sweep's driver reads of any worker, local or remote: ``index``,
    ``domain``, ``node`` (where it runs), ``ready``, ``spec`` / ``attempt`` /
    ``progress`` (the trial it runs), ``pids`` and ``dead`` (None, or why it is gone)."""

    def __init__(self, index, domain, logdir, rtf, lockstep, hold_timeout=None, options=DEFAULT_OPTIONS):
        self.index, self.domain = index, domain
        self.node = socket.gethostname()
        self.machine = ""           # the agent's numerics.describe(), from its ready event
        self.logdir = Path(logdir) / f"w{index}"
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.rtf, self.lockstep = rtf, lockstep
        self.buf = b""
        self.ready = False
        self.spec = None            # the trial it runs
        self.attempt = 0
        self.progress = 0.0         # sim s of the running trial
        self.started_trial = None
        self.pids = {}
        self.eof = False
        config = dict(index=index, domain=domain, logdir=str(self.logdir), rtf=rtf, lockstep=lockstep,
                      hold_timeout=hold_timeout, **options.to_config())
        # the numerics pinned here too: a Ray node's worker may not come from tools/env.sh
        env = pinned_env(dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1"))
        self.log = open(self.logdir / "agent.log", "ab")
        self.proc = subprocess.Popen(
            pdeathsig_prefix("TERM") + [sys.executable, "-m", "gaze_experiments.sweep.agent",
                                        json.dumps(config)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, env=env,
            start_new_session=True, close_fds=True)
        self.pid = self.proc.pid
        os.set_blocking(self.proc.stdout.fileno(), False)

    @property
    def dead(self):
        if self.eof or not self.alive():
            try:
                self.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                pass
            return f"exited with {self.proc.poll()}; see {self.logdir}/agent.log"
        return None

    def describe(self):
        return f"worker {self.index} (pid {self.pid}, domain {self.domain})"

    def fileno(self):
        return self.proc.stdout.fileno()

    def send(self, message):
        try:
            self.proc.stdin.write((json.dumps(message) + "\n").encode())
            self.proc.stdin.flush()
            return True
        except (BrokenPipeError, OSError):
            return False

    def read_events(self):
        events = []
        while True:
            try:
                chunk = os.read(self.fileno(), 65536)
            except BlockingIOError:
                break
            except OSError:
                chunk = b""
            if not chunk:
                self.eof = True
                break
            self.buf += chunk
        while b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
            try:
                events.append(json.loads(line))
            except ValueError:
                pass
        return events

    def alive(self):
        return self.proc.poll() is None

    def stop(self, timeout=15.0):
        """Ask the agent to stop its graph and exit; SIGKILL its whole group if it does not.

        An idle agent reads 'quit'; one in a trial reads nothing until the trial ends, so
        it gets SIGTERM (it stops its nodes the same way). What an agent or node killed
        here leaves in /dev/shm is removed once nobody uses it."""
        shm = set()
        for pid in [self.pid, *self.pids.values()]:
            shm |= fastdds_files(mapped_shm(pid))
        killed = False
        if self.alive():
            if self.spec is not None:
                try:
                    os.kill(self.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
            self.send({"op": "quit"})
            try:
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.pid, signal.SIGTERM)
                    self.proc.wait(timeout=8.0)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    pass
        if self.alive() or self._group_alive():
            killed = True
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        if killed:
            removed, _ = reap(shm, timeout=2.0)
            if removed:
                self.log.write(f"[runner] agent {self.pid} SIGKILLed; removed {removed}\n".encode())
        self.log.close()

    def _group_alive(self):
        try:
            os.killpg(self.pid, 0)
            return True
        except (ProcessLookupError, PermissionError):
            return False


class LocalPool:
    """Worker agents on this machine, one ROS domain each, from ``domain_base`` upward."""

    def __init__(self, logdir, rtf, lockstep, hold_timeout=None, domain_base=None, options=DEFAULT_OPTIONS):
        self.logdir, self.rtf, self.lockstep, self.hold_timeout = logdir, rtf, lockstep, hold_timeout
        self.options = options
        if domain_base is None:
            domain_base = int(os.environ.get("ROS_DOMAIN_ID", "100") or 100)
        self._domains = itertools.cycle(candidates(domain_base))

    def default_jobs(self):
        return available_cores()

    def spawn(self, index):
        return Worker(index, next(self._domains), self.logdir, self.rtf, self.lockstep, self.hold_timeout,
                      self.options)

    def wait(self, workers, timeout):
        """[(worker, events)] of the workers that have news (events, or death) within ``timeout`` s."""
        ready, _, _ = select.select([w for w in workers if not w.eof], [], [], timeout)
        out = []
        for w in workers:
            events = w.read_events() if w in ready or not w.alive() else []
            if events or w.eof or not w.alive():
                out.append((w, events))
        return out

    def stop_all(self, workers):
        for w in workers:
            w.stop()

    def close(self):
        pass
