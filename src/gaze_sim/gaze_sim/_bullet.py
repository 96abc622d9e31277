"""Import pybullet with its build-time banner kept off stdout (it prints to fd 1)."""
import contextlib
import ctypes
import os
import sys

_libc = ctypes.CDLL(None)


def _flush_c_stdout() -> None:
    """Flush C stdio buffers, else buffered prints leak out after fd 1 is restored."""
    try:
        _libc.fflush(None)
    except (AttributeError, OSError):
        pass


@contextlib.contextmanager
def silenced_stdout():
    """Redirect file descriptor 1 to /dev/null: pybullet's C++ prints bypass sys.stdout."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdout()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


with silenced_stdout():
    import pybullet as pb  # noqa: E402

__all__ = ["pb", "silenced_stdout"]
