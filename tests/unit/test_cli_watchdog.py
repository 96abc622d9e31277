"""ros2lite's teardown watchdog (graph_cli.Graph.close): the line the tests look for to tell
a hung DDS teardown from an ordinary error is faulthandler's own, as this Python writes it.
No ROS."""
import subprocess
import sys

from ros2lite.graph_cli import TEARDOWN_HUNG, TEARDOWN_TIMEOUT, watchdog_header


def test_the_header_is_the_one_faulthandler_writes_when_it_fires():
    code = ("import faulthandler, time\n"
            "faulthandler.dump_traceback_later(1, exit=True)\n"
            "time.sleep(30)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=20)
    assert r.returncode == 1
    assert r.stderr.splitlines()[0] == watchdog_header(1), r.stderr
    assert "most recent call first" in r.stderr


def test_the_teardown_header_names_its_timeout():
    assert watchdog_header(75) == "Timeout (0:01:15)!"
    assert watchdog_header(3725) == "Timeout (1:02:05)!"
    assert TEARDOWN_HUNG == watchdog_header(TEARDOWN_TIMEOUT)
