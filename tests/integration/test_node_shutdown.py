"""Every node ends within 2 s of SIGINT at any moment of a trial: while it
starts (loading its world or model; also started as a shell's background job, with SIGINT
ignored until the node's entry hears it), in the middle of a running trial (options in
flight, the clock held or stepping, images rendered for a subscriber), and after the
trial's end. Exit code 0 each time; measured from the signal to the process's exit."""
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from graphprobe import Probe
from procs import GRAPH, Graph, executable, start_node

pytestmark = [pytest.mark.graph, pytest.mark.slow]

LIMIT_S = 2.0


def test_a_node_sigint_while_it_starts_ends_it_within_2s(logdir):
    took = {}
    for name in ("gaze_sim", "visual_memory", "gaze_arbiter"):
        package, exe, args = GRAPH[name]
        proc = start_node(package, exe, logdir, name=f"{name}_early", ros_args=args)
        time.sleep(0.6)            # python and rclpy up, the node still building itself
        code, took[name] = proc.stop(timeout=10.0)
        assert code in (0, -2), (name, code, proc.output())   # -2: SIGINT before rclpy took it
    print(f"stopped while starting: {({k: round(v, 2) for k, v in took.items()})}")
    assert all(t < LIMIT_S for t in took.values()), took


def _catches_sigint(pid):
    """Whether process ``pid`` has a SIGINT handler of its own (/proc's SigCgt mask)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
    except FileNotFoundError:
        pass
    return False


@pytest.mark.parametrize("after_s", [0.0, 0.3])
def test_a_node_started_as_a_background_job_stops_on_an_early_sigint(logdir, after_s):
    """A script's `ros2run gaze_sim sim &` starts the node with SIGINT ignored (POSIX); it
    was lost until rclpy.init, seconds later on a loaded machine, and the node ran until
    SIGKILL (CI, twice: the 0.6 s test above, the harness run in the background). The
    SIGINT comes ``after_s`` after the node's entry took SIGINT over, while it still loads."""
    took = {}
    for name in ("gaze_sim", "visual_memory", "gaze_arbiter", "right_arm_executive"):
        package, exe, args = GRAPH[name]
        log = open(logdir / f"{name}_background_{after_s}.log", "wb")
        proc = subprocess.Popen(["bash", "-c", 'trap "" INT; exec "$0" "$@"', str(executable(package, exe)),
                                 "--ros-args", *args], stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            deadline = time.monotonic() + 30.0
            while not _catches_sigint(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.002)
            assert proc.poll() is None and _catches_sigint(proc.pid), name
            time.sleep(after_s)
            t0 = time.monotonic()
            proc.send_signal(signal.SIGINT)
            code = proc.wait(timeout=10.0)
            took[name] = time.monotonic() - t0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            log.close()
        assert code == 0, (name, code, (logdir / f"{name}_background_{after_s}.log").read_text(errors="replace"))
    print(f"stopped as background jobs, {after_s} s after their entry: {({k: round(v, 2) for k, v in took.items()})}")
    assert all(t < LIMIT_S for t in took.values()), took


@pytest.mark.parametrize("pause_s", [0.0001, 0.0003, 0.0005] * 4)
def test_a_sigint_is_done_with_before_the_executor_goes(pause_s):
    """rclpy's signal thread triggers every registered SIGINT guard condition from a list it
    reads without a lock; an executor shut down before that thread is done with the list
    freed it under the thread: SIGSEGV in rcl_trigger_guard_condition (a gaze_sim core, 1 of
    120 starts SIGINTed 1.5-3.5 s in). Here the window is made wide: one CPU, that thread at
    SCHED_IDLE (it runs only while the main thread waits), 3000 guard conditions for it to
    trigger, and the node's close() waits ``pause_s`` (the thread starts on the list), then
    frees them all and reuses the memory. Without run_node's release_signal_thread 7 of these 12
    runs died of SIGSEGV; with it the thread is joined before anything is freed."""
    code = textwrap.dedent(f"""
        import ctypes, os, signal, time
        os.sched_setaffinity(0, {{min(os.sched_getaffinity(0))}})
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerGuardCondition
        from gaze_common.rosnode import run_node

        class Probe(Node):
            def __init__(self):
                super().__init__("sigint_thread_probe")
                self.gcs = [SignalHandlerGuardCondition() for _ in range(3000)]
                self.create_timer(0.01, self.interrupt)

            def interrupt(self):
                os.kill(os.getpid(), signal.SIGINT)
                while True:                  # busy until the KeyboardInterrupt
                    pass

            def close(self):
                time.sleep({pause_s})
                for gc in self.gcs:
                    gc.destroy()
                libc = ctypes.CDLL(None)
                libc.malloc.restype = ctypes.c_void_p
                for size in (8, 16, 24, 32, 48, 64, 96, 128, 160, 256) * 200:
                    ctypes.memset(libc.malloc(size), 0x41, size)
                time.sleep(0.3)              # the signal thread's turn, if it has work left

        def factory():
            for tid in os.listdir("/proc/self/task"):     # rclpy's signal thread among them
                if int(tid) != os.getpid():
                    os.sched_setscheduler(int(tid), os.SCHED_IDLE, os.sched_param(0))
            return Probe()
        raise SystemExit(run_node(factory, args=[]))
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, (run.returncode, run.stdout + run.stderr)


def test_a_sigint_while_the_parameters_are_declared_is_a_stop_not_a_refusal():
    """The race above, at a chosen moment: rclpy's SIGINT handler shuts the context down
    while a node declares its parameters; declaring (it publishes a parameter event) then
    fails, which once read as a refused value (CI: exit 2, "parameter 'real_time_factor'
    rejected ... publisher's context is invalid"). It is a stop: exit code 0."""
    code = textwrap.dedent("""
        import rclpy
        from gaze_common.params import Param, declare_and_validate
        from gaze_common.rosnode import run_node

        def factory():
            node = rclpy.create_node("early_stop_probe")
            rclpy.shutdown()          # what the SIGINT handler does, here at a known moment
            declare_and_validate(node, [Param("x", 1.0, "a float", 0.0, 2.0)])
            return node
        raise SystemExit(run_node(factory, args=[]))
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "rejected" not in run.stderr, run.stderr


def test_every_node_sigint_mid_trial_and_after_it_ends_within_2s(ros_node, logdir):
    from sensor_msgs.msg import Image
    probe = Probe(ros_node, hold_timeouts_allowed=True)   # two nodes are stopped mid-trial on purpose
    ros_node.create_subscription(Image, "/camera/image_raw", lambda _m: None, 2)   # images rendered
    graph = Graph(logdir)
    took = {}
    try:
        graph.wait_visible(ros_node, timeout=60.0)
        trial = probe.reset(trial_length=20.0)
        # Mid-trial: once both arms have run options and the memory holds entities.
        assert probe.spin(lambda: all(len(probe.outcomes[a]) >= 2 for a in ("right", "left")), 120.0), \
            graph.outputs()
        for name in ("visual_memory", "right_arm_executive"):
            code, took[name] = graph.procs[name].stop(timeout=10.0)
            assert code == 0, (name, graph.procs[name].output())
        # After the end of the trial (no more clock), the others.
        probe.final_score(trial, timeout=120.0)
        for name in ("gaze_sim", "gaze_arbiter", "left_arm_executive"):
            code, took[name] = graph.procs[name].stop(timeout=10.0)
            assert code == 0, (name, graph.procs[name].output())
    finally:
        graph.stop()
    print(f"stopped mid-trial / after it: {({k: round(v, 2) for k, v in took.items()})}")
    assert all(t < LIMIT_S for t in took.values()), took
