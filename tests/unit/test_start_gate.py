"""gaze_common.start_gate: a gated process joins the graph on "go" only (no ROS)."""
import os
import subprocess
import sys
import textwrap

import pytest

from gaze_common import start_gate


def test_not_gated_is_open():
    assert start_gate.passed({})


@pytest.mark.parametrize("sent, expected", [(b"go\n", True), (b"", False), (b"no\n", False), (b"go", False)])
def test_the_gate_passes_on_go_and_a_newline_only(sent, expected):
    gate = start_gate.Gate()
    fd = os.dup(gate.read_fd)
    gate.started()
    if sent == b"":
        gate.close()
    else:
        os.write(gate._write_fd, sent)
        os.close(gate._write_fd)
        gate._write_fd = None
    assert start_gate.passed({start_gate.ENV: str(fd)}) is expected
    with pytest.raises(OSError):           # passed() closed its end
        os.fstat(fd)


def test_a_bad_variable_is_named():
    with pytest.raises(ValueError, match=start_gate.ENV):
        start_gate.passed({start_gate.ENV: "x"})


def test_a_child_waits_at_the_gate_until_it_opens():
    gate = start_gate.Gate()
    code = textwrap.dedent("""
        import sys, time
        from gaze_common import start_gate
        t = time.monotonic()
        ok = start_gate.passed()
        print(ok, time.monotonic() - t)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], pass_fds=(gate.read_fd,), env=gate.child_env(),
                         stdout=subprocess.PIPE, text=True)
    gate.started()
    import time
    time.sleep(0.5)
    assert p.poll() is None                # still waiting
    gate.open()
    out, _ = p.communicate(timeout=20)
    ok, waited = out.split()
    assert ok == "True" and float(waited) >= 0.4


def test_a_closed_gate_sends_the_child_home():
    gate = start_gate.Gate()
    p = subprocess.Popen([sys.executable, "-c", "from gaze_common import start_gate; print(start_gate.passed())"],
                         pass_fds=(gate.read_fd,), env=gate.child_env(), stdout=subprocess.PIPE, text=True)
    gate.close()
    out, _ = p.communicate(timeout=20)
    assert out.strip() == "False"
