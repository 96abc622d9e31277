"""A node process hears SIGINT and SIGTERM from its first import, not from ``rclpy.init``.

A shell starts a background job (``ros2run gaze_sim sim &`` in a script, a test harness
run in the background) with SIGINT ignored (POSIX), and Python installs its
KeyboardInterrupt handler only where SIGINT is not ignored. rclpy.init installs its own
handler, but a node spends its first second or more (longer on a loaded machine) importing
numpy, rclpy and pybullet before that: a SIGINT then was lost, and the node started and ran
until SIGKILL (seen twice in CI: gaze_sim SIGINTed 0.6 s after its start, killed after 10 s).

A node's console script therefore points at :func:`entry`, which installs :func:`_heard`
before the node's module is imported. The handler notes the signal and raises
KeyboardInterrupt, as Python's own would; :func:`entry` and
:func:`gaze_common.rosnode.run_node` then end the process with exit code 0, also where
a library turned the interrupt into an ImportError or swallowed it. Until the console
script calls ``main`` (it is still in importlib's entry-point code then) the handler only
notes the signal, and ``main`` returns 0 first thing. What stays open: a
signal in the first tenth of a second or so, while Python and the console script start,
before any of our code runs (the script's own imports); it is still lost to a job that
started with SIGINT ignored. A harness can close it by starting the node with SIGINT at
its default (tests/integration/procs.py does).
"""
import importlib
import signal
import threading

_heard_signal = None
_raising = False     # from main()'s start on: before it, the console script's own code runs


def _heard(signum, _frame):
    global _heard_signal
    _heard_signal = signum
    # Before main() runs, the console script is still in importlib's entry-point code
    # (load(), the getattr of main): an interrupt there escaped with a traceback and exit
    # -2 (CI, a SIGINT sent the moment the handler was in). main() looks at the note first.
    if _raising:
        raise KeyboardInterrupt


def install(raise_now: bool = True) -> None:
    """Let SIGINT and SIGTERM stop this process from now on (main thread only); with
    ``raise_now`` False (:func:`entry`) a signal is only noted until its ``main`` runs."""
    global _raising
    _raising = raise_now
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _heard)


def requested() -> bool:
    """Whether a SIGINT or SIGTERM has come since :func:`install`."""
    return _heard_signal is not None


def entry(target: str):
    """A console script's ``main`` for ``"package.module:function"``: installs the handler
    now (the script imports the module that calls this first), imports the node's module
    when called, and returns exit code 0 if a signal stopped it before the node ran."""
    install(raise_now=False)
    module, _, function = target.partition(":")

    def main(args=None):
        global _raising
        try:
            _raising = True
            if requested():       # heard before main: the note only
                return 0
            run = getattr(importlib.import_module(module), function)
        except BaseException:
            if requested():       # an interrupted import (or one a library turned into an ImportError)
                return 0
            raise
        if requested():           # a library swallowed it during the imports
            return 0
        try:
            return run(args)
        except KeyboardInterrupt:
            if requested():       # between the node's own handlers (run_node catches its own)
                return 0
            raise
    return main
