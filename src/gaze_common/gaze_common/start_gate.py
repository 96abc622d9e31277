"""A node process that loads first and joins the ROS graph when its starter says so.

A sweep worker must see its ROS domain empty before any node of its own joins it (a
node already there is another graph: the run could not be trusted). That look takes
a second of discovery, and a graph's processes spend about as long importing numpy,
rclpy and pybullet before their first DDS call. The starter can therefore start the
processes first, gated: it gives each the read end of a pipe in ``GAZE_START_GATE_FD``;
:func:`passed` (called by :func:`gaze_common.rosnode.run_node` before ``rclpy.init``)
blocks until the starter writes ``go`` and a newline, and says no when the pipe closes
without it (the domain was busy, the starter died): the process then exits 0 without
having touched DDS. Without the variable the gate is open, as for every node started by
hand, ``ros2 run`` or a test.
"""
import os

ENV = "GAZE_START_GATE_FD"
GO = b"go\n"


def passed(environ=os.environ) -> bool:
    """Whether this process may go on to join the ROS graph (True when not gated)."""
    value = environ.get(ENV)
    if not value:
        return True
    try:
        fd = int(value)
    except ValueError as err:
        raise ValueError(f"{ENV} must be a file descriptor number, got {value!r}") from err
    got = b""
    try:
        while not got.endswith(b"\n"):
            chunk = os.read(fd, len(GO))
            if not chunk:
                break
            got += chunk
    finally:
        os.close(fd)
    return got == GO


class Gate:
    """The starter's side: the pipe a gated process waits on."""

    def __init__(self):
        self.read_fd, self._write_fd = os.pipe()

    def child_env(self, env=None) -> dict:
        """The environment a gated process starts with (pass ``read_fd`` to it too)."""
        return {**(os.environ if env is None else env), ENV: str(self.read_fd)}

    def started(self) -> None:
        """The process has its copy of the read end: the starter's is closed."""
        if self.read_fd is not None:
            os.close(self.read_fd)
            self.read_fd = None

    def open(self) -> None:
        """Let the process join the graph."""
        self._finish(GO)

    def close(self) -> None:
        """Send it home without joining (it exits 0); also what the starter's death does."""
        self._finish(b"")

    def _finish(self, data: bytes) -> None:
        self.started()
        if self._write_fd is None:
            return
        try:
            if data:
                os.write(self._write_fd, data)
        except BrokenPipeError:      # the process is gone already: the agent sees it dead
            pass
        finally:
            os.close(self._write_fd)
            self._write_fd = None
