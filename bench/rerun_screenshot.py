#!/usr/bin/env python3
"""Screenshot a trial recording (.rrd) in rerun's native viewer, headless (Vulkan on llvmpipe).

    tools/run python bench/rerun_screenshot.py --out docs/rerun_trial.png            # runs a 30 s trial
    tools/run python bench/rerun_screenshot.py --rrd trial.rrd --out shot.png [--view 3D]

Why not ``rerun FILE.rrd --headless --screenshot-to shot.png``: in rerun 0.41 the viewer
opens a file through its catalog and fetches chunks on demand, and ``--screenshot-to``
fires while it is still loading (time cursor at the start, text logs "Loading...").
This script starts the headless viewer bound to 127.0.0.1 on a free port, opens the file
with the viewer's control API (``rerun.experimental.ViewerClient``), moves the time cursor
to the end of sim time, and saves the screenshot once two consecutive frames agree.

The viewer runs with HOME and the XDG folders in a temporary folder (analytics disabled
there first), so nothing is written to the user's home; it is stopped by its PID.
"""
from __future__ import annotations

import _environment  # noqa: F401  (re-runs this script inside the environment when started outside it)

# isort: split
import argparse
import importlib.util
import io
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

from gaze_common.cli_types import condition, list_of, positive_float, positive_int

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: an image size WxH in pixels, as (W, H)
image_size = list_of(positive_int, sep="x", count=2)


def viewer_executable() -> str:
    """The rerun viewer binary itself (not the Python wrapper, which would be a second PID)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or not spec.origin:
        raise RuntimeError("rerun_cli is not installed (pip install rerun-sdk)")
    return os.path.join(os.path.dirname(spec.origin), "rerun")


def free_loopback_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pixels(png: bytes):
    import numpy as np
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def screenshot(rrd: str, out: str | None = None, view: str | None = None, window_size="1600x900",
               timeout: float = 60.0, settle_frames: int = 2, log_path: str | None = None):
    """Render ``rrd`` at the end of its sim time; return the PNG bytes (also written to ``out``).

    ``view``: a view class ("3D", "2D", "TimeSeries", ...) or name to capture only that view;
    None for the whole viewer window."""
    from rerun.experimental import ViewerClient
    rrd = os.path.abspath(rrd)
    with tempfile.TemporaryDirectory(prefix="rerun-shot-") as home:
        env = dict(os.environ, HOME=home, XDG_CONFIG_HOME=f"{home}/config",
                   XDG_CACHE_HOME=f"{home}/cache", XDG_DATA_HOME=f"{home}/data",
                   XDG_RUNTIME_DIR=f"{home}/run", TMPDIR=home, RUST_LOG="error")
        os.makedirs(f"{home}/run", mode=0o700)
        exe = viewer_executable()
        subprocess.run([exe, "analytics", "disable"], env=env, check=True, cwd=home,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=30)
        port = free_loopback_port()
        log = open(log_path or os.path.join(home, "viewer.log"), "wb")
        viewer = subprocess.Popen(
            [exe, "--headless", "--renderer", "vulkan", "--bind", "127.0.0.1", "--port", str(port),
             "--window-size", window_size, "--hide-welcome-screen"],
            env=env, cwd=home, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout

        def patiently(call, *args, **kwargs):
            """A viewer call, again after a TimeoutError (each waits 15 s at most; a loaded
            machine renders slowly on llvmpipe) until the deadline."""
            while True:
                try:
                    return call(*args, **kwargs)
                except TimeoutError:
                    if time.monotonic() > deadline:
                        raise
        try:
            url = f"rerun+http://127.0.0.1:{port}/proxy"
            client = None
            while client is None:
                if viewer.poll() is not None:
                    raise RuntimeError(f"viewer exited with {viewer.returncode} at start")
                try:
                    client = ViewerClient.connect(url)
                    client.get_state()
                except ConnectionError as err:
                    client = None
                    if time.monotonic() > deadline:
                        raise TimeoutError("headless viewer did not answer") from err
                    time.sleep(0.1)
            patiently(client.open, [rrd])
            state = patiently(client.get_state)
            if not state.recordings:
                raise RuntimeError(f"the viewer opened no recording from {rrd}")
            rec = state.recordings[0]
            patiently(client.set_location, rec.location)
            timelines = {t.name: t for t in rec.timelines}
            if "sim_time" in timelines:
                patiently(client.set_time, "sim_time", duration=timelines["sim_time"].end * 1e-9,
                          play_state="paused")
            view_id = None
            if view is not None:
                state = patiently(client.get_state)
                views = [v for v in state.views if view in (v.view_class, v.name)]
                if not views:
                    raise RuntimeError(f"no view {view!r}; views: {[(v.view_class, v.name) for v in state.views]}")
                view_id = views[0].view_id
            # Chunks arrive on demand: wait until the picture stops changing.
            import numpy as np
            last, same = None, 0
            while True:
                png = patiently(client.take_screenshot, view_id)
                px = _pixels(png)
                same = same + 1 if last is not None and last.shape == px.shape and np.array_equal(last, px) else 0
                if same >= settle_frames - 1 and last is not None:
                    break
                if time.monotonic() > deadline:
                    break      # the last frame is what it is
                last = px
                time.sleep(0.3)
        finally:
            if viewer.poll() is None:
                viewer.send_signal(signal.SIGTERM)
                try:
                    viewer.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    viewer.kill()
                    viewer.wait(timeout=5)
            log.close()
    if out:
        with open(out, "wb") as f:
            f.write(png)
    return png


def record_trial(rrd: str, length: float, seed: int) -> None:
    """Run one trial with tools/trial and record it to ``rrd``."""
    subprocess.run([os.path.join(ROOT, "tools", "trial"), "--length", str(length), "--seed", str(seed),
                    "--record", rrd], check=True, stdout=sys.stderr)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rrd", help="recording to draw (default: record a new trial)")
    ap.add_argument("--length", type=condition("trial_length"), default=30.0, help="sim s of the trial to record")
    ap.add_argument("--seed", type=condition("seed"), default=0)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "rerun_trial.png"))
    ap.add_argument("--view", help="capture only this view (class or name, e.g. 3D)")
    ap.add_argument("--window-size", type=image_size, default="1600x900", help="WxH pixels")
    ap.add_argument("--timeout", type=positive_float, default=180.0,
                    help="s to wait for the viewer (a loaded machine is slow)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="rerun-trial-") as tmp:
        rrd = args.rrd
        if rrd is None:
            rrd = os.path.join(tmp, "trial.rrd")
            record_trial(rrd, args.length, args.seed)
            print(f"recorded {os.path.getsize(rrd) / 1e6:.1f} MB in {time.monotonic() - t0:.1f} s",
                  file=sys.stderr)
        t1 = time.monotonic()
        screenshot(rrd, args.out, view=args.view, window_size="x".join(map(str, args.window_size)),
                   timeout=args.timeout)
    print(f"wrote {args.out} ({time.monotonic() - t1:.1f} s to render)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
