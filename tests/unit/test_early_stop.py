"""A node process hears SIGINT from its first import (gaze_common.early_stop): started with
SIGINT ignored (a shell's background job), the console script's entry still stops with exit
code 0 when the signal comes while the node's modules load, also where a library turns the
interrupt into an ImportError or swallows it; and every node's console script goes through
it (a new node that did not would lose an early SIGINT again)."""
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# the module a node's entry imports: here it sends this process a SIGINT while it loads,
# then goes on loading the way a library may after one (the mode)
NODE_MODULE = textwrap.dedent("""
    import os, signal, sys
    mode = os.environ["MODE"]
    if mode == "import_error":          # pybind11 turns an exception in a module's init into this
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt as err:
            raise ImportError("initialization failed") from err
    elif mode == "swallowed":           # try: import fast_ext / except BaseException: fallback
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except BaseException:
            pass
    elif mode == "plain":
        os.kill(os.getpid(), signal.SIGINT)

    def main(args=None):
        print("the node ran")
        return 3
""")

SCRIPT = textwrap.dedent("""
    import signal, sys
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # as a shell's background job starts
    from gaze_common.early_stop import entry
    sys.exit(entry("fake_node:main")())
""")


@pytest.mark.parametrize("mode, code, ran", [("plain", 0, False), ("import_error", 0, False),
                                              ("swallowed", 0, False), ("none", 3, True)])
def test_a_sigint_while_the_node_loads_is_a_stop(tmp_path, mode, code, ran):
    (tmp_path / "fake_node.py").write_text(NODE_MODULE)
    env = {"MODE": mode, "PYTHONPATH": f"{tmp_path}:{ROOT / 'src' / 'gaze_common'}", "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == code, run.stdout + run.stderr
    assert ("the node ran" in run.stdout) == ran
    assert "Traceback" not in run.stderr, run.stderr


def test_without_the_entry_an_ignored_sigint_is_lost(tmp_path):
    """The failure the entry exists for: the same start, the module imported directly."""
    (tmp_path / "fake_node.py").write_text(NODE_MODULE)
    script = SCRIPT.replace('from gaze_common.early_stop import entry\n', 'import fake_node\n').replace(
        'entry("fake_node:main")()', 'fake_node.main()')
    env = {"MODE": "plain", "PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 3 and "the node ran" in run.stdout, run.stdout + run.stderr


#: the console scripts that run a node (rclpy spinning until a signal); the rest are CLIs
NODE_SCRIPTS = {"sim", "visual_memory", "gaze_arbiter", "arm_executive", "perception", "graph", "rerun_logger"}


def test_every_node_console_script_goes_through_the_entry():
    found = {}
    for setup in sorted((ROOT / "src").glob("*/setup.py")):
        text = setup.read_text()
        for name in NODE_SCRIPTS:
            marker = f'"{name} = '
            if marker in text:
                found[name] = text.split(marker, 1)[1].split('"', 1)[0]
    assert set(found) == NODE_SCRIPTS, set(NODE_SCRIPTS) - set(found)
    for name, target in found.items():
        module, _, attr = target.partition(":")
        assert module.endswith(".entry"), (name, target)
        source = (ROOT / "src" / module.split(".")[0] / (module.replace(".", "/") + ".py")).read_text()
        assert f"{attr} = entry(" in source, (name, target)


def test_a_sigint_before_main_runs_is_a_stop_without_a_traceback(tmp_path):
    """The console script's own code runs between entry() and main() (importlib's load(),
    the getattr of main): a SIGINT there is noted, and main() stops at once with 0 (it
    raised in importlib's code before: a traceback and exit -2 in CI)."""
    (tmp_path / "fake_node.py").write_text(NODE_MODULE)
    script = SCRIPT.replace('sys.exit(entry("fake_node:main")())',
                            'import os\nmain = entry("fake_node:main")\nos.kill(os.getpid(), signal.SIGINT)\n'
                            'after = [i for i in range(1000)]\nsys.exit(main())')
    env = {"MODE": "none", "PYTHONPATH": f"{tmp_path}:{ROOT / 'src' / 'gaze_common'}", "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "the node ran" not in run.stdout
    assert "Traceback" not in run.stderr, run.stderr
