#!/usr/bin/env python3
"""Screenshot of a live trial in rerun's WEB viewer, through a real headless Chromium.

    tools/run python bench/rerun_web_screenshot.py --out docs/rerun_web_trial.png [--length 30]

What a user does with the live recipe of docs/running-experiments.md ("Watching it in
rerun"), end to end: start the rerun server bound to 127.0.0.1 (``rerun --serve-web
--bind 127.0.0.1``), run a trial whose rerun_logger streams to it (``tools/trial
--connect ...``), and open the viewer at the address that loads the data at once (``http://127.0.0.1:P1/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3AP2%2Fproxy``).
Chromium (Debian's ``chromium``: ``apt-get install chromium``) runs headless with the
flags that stop its background networking, every host name but loopback unresolvable
(the page would otherwise try analytics and version checks), driven over the DevTools
protocol on a pipe (``--remote-debugging-pipe``: no debugging port is opened). The
picture is taken once three consecutive frames agree. Prints one JSON line per figure
(render time), as the other benchmarks do.

Everything runs with HOME and the XDG folders in a temporary folder, and every process
it starts is stopped by its PID.
"""
from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
from rerun_screenshot import free_loopback_port, image_size, viewer_executable  # noqa: E402

# isort: split
from gaze_common.cli_types import condition  # noqa: E402  (on the path once rerun_screenshot entered the environment)


class DevTools:
    """The DevTools protocol over Chromium's pipe (fd 3 in, fd 4 out; NUL-terminated JSON)."""

    def __init__(self, write_fd, read_fd):
        self.w, self.r = write_fd, read_fd
        self.buf = b""
        self.next_id = 0

    def call(self, method, params=None, session=None, timeout=60.0):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" in self.buf:
                raw, self.buf = self.buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self.next_id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
            if time.monotonic() > deadline:
                raise TimeoutError(f"{method}: no answer in {timeout} s")
            import select
            ready, _, _ = select.select([self.r], [], [], 0.5)
            if ready:
                chunk = os.read(self.r, 1 << 20)
                if not chunk:
                    raise RuntimeError("Chromium closed the DevTools pipe")
                self.buf += chunk


def chromium_flags(profile, width, height):
    return ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-default-apps", "--disable-extensions", "--no-default-browser-check",
            "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
            f"--user-data-dir={profile}", f"--window-size={width},{height}",
            "--remote-debugging-pipe", "about:blank"]


def _stop(proc, sig=signal.SIGTERM, timeout=10.0):
    if proc is not None and proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def _pixels(png):
    import numpy as np
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def web_screenshot(url, width=1600, height=900, timeout=900.0, settle=3, home=None):
    """PNG bytes of ``url`` in headless Chromium once ``settle`` consecutive frames agree."""
    import numpy as np
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise RuntimeError("chromium not found: apt-get install chromium")
    profile = tempfile.mkdtemp(prefix="chromium-", dir=home)
    to_chrome_r, to_chrome_w = os.pipe()
    from_chrome_r, from_chrome_w = os.pipe()

    def fds():   # in the child: the pipe ends at fds 3 and 4 (via high copies: no clobbering)
        a, b = os.dup(to_chrome_r) + 100, os.dup(from_chrome_w) + 100
        os.dup2(to_chrome_r, a)
        os.dup2(from_chrome_w, b)
        os.dup2(a, 3)
        os.dup2(b, 4)
    env = dict(os.environ, HOME=home or profile)
    chrome = subprocess.Popen([exe, *chromium_flags(profile, width, height)], preexec_fn=fds,
                              pass_fds=(3, 4), env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(to_chrome_r)
    os.close(from_chrome_w)
    try:
        dt = DevTools(to_chrome_w, from_chrome_r)
        target = dt.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = dt.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        dt.call("Page.enable", session=session)
        dt.call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height,
                                                       "deviceScaleFactor": 1, "mobile": False},
                session=session)
        dt.call("Page.navigate", {"url": url}, session=session)
        t0 = time.monotonic()
        last, same, png = None, 0, None
        while time.monotonic() - t0 < timeout:
            time.sleep(2.0)
            # SwiftShader draws WebGL on the CPU: on a loaded machine one frame takes minutes
            png = base64.b64decode(dt.call("Page.captureScreenshot", {"format": "png"},
                                           session=session, timeout=600.0)["data"])
            px = _pixels(png)
            same = same + 1 if last is not None and np.array_equal(last, px) else 0
            last = px
            if same >= settle - 1 and time.monotonic() - t0 > 15.0:
                break
        return png, time.monotonic() - t0
    finally:
        _stop(chrome)
        for fd in (to_chrome_w, from_chrome_r):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(profile, ignore_errors=True)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "rerun_web_trial.png"))
    ap.add_argument("--length", type=condition("trial_length"), default=30.0, help="sim s of the trial")
    ap.add_argument("--seed", type=condition("seed"), default=0)
    ap.add_argument("--size", type=image_size, default="1600x900", help="WxH pixels of the page")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    width, height = args.size
    with tempfile.TemporaryDirectory(prefix="rerun-web-shot-") as home:
        env = dict(os.environ, HOME=home, XDG_CONFIG_HOME=f"{home}/config", XDG_CACHE_HOME=f"{home}/cache",
                   XDG_DATA_HOME=f"{home}/data", RUST_LOG="warn")
        exe = viewer_executable()
        subprocess.run([exe, "analytics", "disable"], env=env, check=True, cwd=home,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=30)
        web_port, grpc_port = free_loopback_port(), free_loopback_port()
        log = open(os.path.join(home, "rerun.log"), "wb")
        server = subprocess.Popen([exe, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port",
                                   str(web_port), "--port", str(grpc_port)],
                                  env=env, cwd=home, stdout=log, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 30
            while True:
                try:
                    socket.create_connection(("127.0.0.1", web_port), timeout=1).close()
                    break
                except OSError as err:
                    if server.poll() is not None or time.monotonic() > deadline:
                        raise RuntimeError(f"rerun server did not start: {open(log.name).read()[-800:]}") from err
                    time.sleep(0.2)
            connect = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
            t0 = time.monotonic()
            subprocess.run([os.path.join(ROOT, "tools", "trial"), "--length", str(args.length),
                            "--seed", str(args.seed), "--connect", connect], check=True, stdout=sys.stderr)
            print(f"trial streamed to {connect} in {time.monotonic() - t0:.1f} s", file=sys.stderr)
            url = f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(connect, safe='')}"
            print(f"opening {url}", file=sys.stderr)
            png, render_s = web_screenshot(url, width, height, home=home)
        finally:
            _stop(server)
            log.close()
    with open(args.out, "wb") as f:
        f.write(png)
    print(json.dumps({"name": "rerun.web_viewer.render_s", "value": round(render_s, 1), "unit": "s"}))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
