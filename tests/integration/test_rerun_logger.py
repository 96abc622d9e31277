"""The rerun logger on a real (short) trial: the .rrd holds the scene in sim time, and the
native viewer, headless on Vulkan/llvmpipe, draws it (not a blank or loading page).

One 20 s trial is recorded with ``tools/trial --record`` (the logger is stopped with SIGINT
like every node, so reading the file back with its footer also checks the logger's close()).
"""
import importlib
import importlib.util
import io
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from procs import ROOT, start_node

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

TRIAL_S = 20.0
SHM = Path("/dev/shm")


def _load_screenshot_module():
    # the bench scripts import their sibling _environment first, as they do when run
    if str(ROOT / "bench") not in sys.path:
        sys.path.insert(0, str(ROOT / "bench"))
    spec = importlib.util.spec_from_file_location("rerun_screenshot", ROOT / "bench" / "rerun_screenshot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _children():
    """{parent pid: [child pids]} of every process now."""
    kids = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        kids.setdefault(ppid, []).append(int(stat.parent.name))
    return kids


def _descendants(root):
    kids, out, todo = _children(), [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo += kids.get(pid, [])
    return out


def _shm_of(pid):
    """The /dev/shm files a process maps or holds open."""
    names = set()
    try:
        names.update(m.split()[0] for m in re.findall(r"/dev/shm/(\S+)", Path(f"/proc/{pid}/maps").read_text()))
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            target = os.readlink(fd)
            if target.startswith("/dev/shm/"):
                names.add(target[len("/dev/shm/"):])
    except OSError:
        pass
    return names


def _shm_in_use():
    used = set()
    for proc in Path("/proc").glob("[0-9]*"):
        used |= _shm_of(proc.name)
    return used


def _rerun_tmp():
    return set(Path("/tmp").glob("rerun-*"))


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rerun_trial")
    rrd, logs = tmp / "trial.rrd", tmp / "logs"
    tmp_before = _rerun_tmp()
    t0 = time.monotonic()
    out, err = tmp / "trial.out", tmp / "trial.err"
    with open(out, "w") as fo, open(err, "w") as fe:
        trial = subprocess.Popen([str(ROOT / "tools" / "trial"), "--length", str(TRIAL_S), "--record", str(rrd),
                                  "--logs", str(logs)], stdout=fo, stderr=fe, text=True)
        shm_used = set()                      # what the trial's processes mapped: theirs to clean up
        try:
            while trial.poll() is None:
                if time.monotonic() - t0 > 120:
                    trial.send_signal(signal.SIGINT)   # tools/trial stops its nodes by PID
                    trial.wait(timeout=30)
                    break
                for pid in _descendants(trial.pid)[1:]:
                    shm_used |= _shm_of(pid)
                time.sleep(0.3)
        finally:
            if trial.poll() is None:
                trial.kill()
                trial.wait()
    wall = time.monotonic() - t0
    run = subprocess.CompletedProcess(trial.args, trial.returncode, out.read_text(), err.read_text())
    assert run.returncode == 0, run.stdout + run.stderr
    time.sleep(0.2)
    # fastrtps_port<N> segments (and their mutexes) are keyed by port, not domain, and
    # shared machine-wide across network namespaces: another graph may hold them.
    shm_left = {n for n in shm_used if (SHM / n).exists() and "fastrtps_port" not in n} - _shm_in_use()
    return {"rrd": rrd, "logs": logs, "wall": wall, "stdout": run.stdout, "stderr": run.stderr,
            "shm_left": shm_left, "tmp": tmp, "tmp_left": _rerun_tmp() - tmp_before, "shm_used": shm_used}


def _contents(path):
    """{entity path: sim times (s)} of the temporal data, and the set of static paths."""
    times, static = {}, set()
    for chunk in RrdReader(str(path)).store().stream():      # store() needs the footer: a closed file
        batch = chunk.to_record_batch()
        entity = batch.schema.metadata[b"rerun:entity_path"].decode()
        if "sim_time" in batch.schema.names:
            times.setdefault(entity, []).extend(v * 1e-9 for v in batch.column("sim_time").cast("int64").to_pylist())
        else:
            static.add(entity)
    return times, static


EXPECTED = [  # entity (under /trial_1/), least number of sim-time rows in a 20 s trial
    ("world/truth/objects", 5), ("world/truth/containers", 1), ("world/hands", 20),
    ("world/camera", 10), ("world/camera/eye", 5), ("world/gaze", 20), ("world/detections", 5),
    ("gaze/gain/right", 5), ("gaze/gain/left", 5), ("gaze/decision_time", 5), ("gaze/p_f", 5), ("gaze/log", 5),
    ("score/placed_correct", 2), ("score/spawned", 2), ("arms/right/log", 2), ("arms/left/log", 2),
    ("world/robot/joints", 50),
]


def test_recording_holds_the_scene_in_sim_time(trial):
    times, static = _contents(trial["rrd"])
    p = "/trial_1"
    for entity, least in EXPECTED:
        assert len(times.get(f"{p}/{entity}", [])) >= least, (entity, len(times.get(f"{p}/{entity}", [])))
    for entity in ("world", "world/table", "conditions", "world/camera/eye"):
        assert f"{p}/{entity}" in static, entity
    # The robot: its meshes (static) and its joints moving in sim time, the arms and the neck.
    meshes = [k for k in static if k.startswith(f"{p}/iCub/visual_geometries/")]
    assert len(meshes) >= 20, sorted(static)
    assert f"{p}/world/robot/tf_static" in static
    beliefs = {k.split("/")[4] for k in times if k.startswith(f"{p}/world/beliefs/")}
    assert any(b.startswith("container_") for b in beliefs) and any(b.startswith("object_") for b in beliefs)
    for b in beliefs:
        assert f"{p}/beliefs/spread/{b}" in times, b
    # Sim time, not wall time: every stamp within the trial, and the trial covered to its end.
    every = [t for v in times.values() for t in v]
    assert min(every) >= 0.0 and max(every) <= TRIAL_S + 0.5
    assert max(times[f"{p}/score/placed_correct"]) >= TRIAL_S - 0.5
    assert not [k for k in times if not k.startswith(f"{p}/")]
    log = (trial["logs"] / "rerun_logger.log").read_text()
    assert "recording closed" in log, log[-2000:]
    assert not trial["shm_left"], f"/dev/shm leftovers: {sorted(trial['shm_left'])}; {trial['stderr'][-1500:]}"
    assert not trial["tmp_left"], trial["tmp_left"]


def _classes(png):
    from PIL import Image
    px = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    n = r.size
    return {
        "table": float(np.mean((abs(r - 184) < 45) & (abs(g - 143) < 45) & (abs(b - 97) < 45) & (r > g) & (g > b))),
        "red": int(np.sum((r > 130) & (g < 90) & (b < 90))),             # true objects
        "blue": int(np.sum((b > 130) & (r < 100) & (g < 140))),          # true containers
        "yellow": int(np.sum((r > 190) & (g > 170) & (b < 110))),        # high-weight particles, fixation
        "colours": len(np.unique((px >> 3).reshape(-1, 3), axis=0)),
        "pixels": n,
    }


def test_headless_viewer_draws_the_scene_not_an_empty_page(trial):
    shots = _load_screenshot_module()
    tmp = trial["tmp"]
    # The reference: the same blueprint and table, nothing else.
    empty = tmp / "empty.rrd"
    from types import SimpleNamespace as NS

    from gaze_experiments.scene_log import SceneLog
    rec = rr.RecordingStream("gaze_allocation", recording_id="empty")
    rec.set_sinks(rr.FileSink(str(empty)))
    SceneLog(rec).on_conditions(NS(trial_id=1, seed=0, threshold=0.01, noise_factor=1.0, fov_horizontal=1.047,
                                   fov_vertical=0.698, trial_length=TRIAL_S, initial_objects=4, strategy="reward",
                                   depth_plane="table"))
    rec.flush(timeout_sec=10.0)
    rec.disconnect()
    tmp_before = _rerun_tmp()
    t0 = time.monotonic()
    scene = _classes(shots.screenshot(str(trial["rrd"]), view="3D", window_size="1024x640"))
    base = _classes(shots.screenshot(str(empty), view="3D", window_size="1024x640"))
    render_s = time.monotonic() - t0
    print(f"trial {trial['wall']:.1f} s wall, {len(trial['shm_used'])} shm files used, "
          f"{trial['rrd'].stat().st_size / 1e6:.2f} MB; screenshots {render_s:.1f} s; scene {scene}; empty {base}")
    assert base["table"] > 0.05, base            # the reference is rendered at all (no loading page)
    assert scene["table"] > 0.03, scene
    assert scene["red"] > 100 and scene["blue"] > 100 and scene["yellow"] > 20, scene
    assert base["red"] < 20 and base["blue"] < 20, base
    assert scene["colours"] > 1.3 * base["colours"], (scene, base)
    assert render_s < 120, render_s
    assert not list(tmp.glob("*.png")) and not _rerun_tmp() - tmp_before   # no stray files


@pytest.mark.parametrize("args,reason", [
    (["-p", "connect:=rerun+http://192.168.1.7:9876/proxy"], "not loopback"),
    (["-p", "connect:=rerun+http://example.org:9876/proxy"], "not loopback"),
    (["-p", "connect:=http://127.0.0.1:9876"], "rerun+http"),
    ([], "nothing to log to"),
    (["-p", "output:=/nonexistent-folder/x.rrd"], "does not exist"),
])
def test_logger_refuses_bad_sinks_with_a_clear_message(tmp_path, args, reason):
    proc = start_node("gaze_experiments", "rerun_logger", tmp_path, ros_args=args)
    try:
        proc.popen.wait(timeout=20)
    finally:
        code, _ = proc.stop()
    out = proc.output()
    assert code == 2, out
    assert reason in out and "parameter" in out.lower(), out
    assert not list(tmp_path.glob("*.rrd"))


def test_loopback_check_of_the_connect_url():
    from gaze_experiments.rerun_logger import check_connect_url
    for ok in ("", "rerun+http://127.0.0.1:9876/proxy", "rerun+http://localhost:9877/proxy",
               "rerun+http://[::1]:9876/proxy", "rerun+http://127.0.0.2:1/proxy"):
        assert check_connect_url(ok) is None, ok
    for bad in ("rerun+http://0.0.0.0:9876/proxy", "rerun+http://10.0.0.1:9876/proxy",
                "rerun+http://127.0.0.1/proxy", "rerun+http://[fe80::1]:9876/proxy", "grpc://127.0.0.1:1"):
        assert check_connect_url(bad), bad
