"""Every script of tools/ and bench/ answers --help from any working directory, with the
project's environment entered or not: none may resolve its own path against a directory
it has left (``./bench/run-all`` once looked for bench/bench/run-all), and none may do its
work when asked for help (tools/setup, tools/demo and tools/test least of all).

Each script is started by a path relative to a fresh temporary directory (and each shell
script also as ./tools/NAME from the repository root, as the README spells it), in a clean
environment (no GAZE_ROOT, no venv or install tree on any path) and in one that entered
the project's environment by sourcing tools/env.sh. No ROS process is started.
"""
import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLEAN_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"
SOURCED = {"env.sh"}                       # sourced, not run: tested on its own below


def _scripts():
    """(path, kind) of every script of tools/ and bench/; kind is "python" or "shell"."""
    out = []
    for folder in ("tools", "bench"):
        for p in sorted((ROOT / folder).iterdir()):
            if not p.is_file() or p.name in SOURCED or p.name.startswith("_"):
                continue
            out.append((p, "python" if p.suffix == ".py" else "shell"))
    return out


SCRIPTS = _scripts()


def _clean_env():
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": CLEAN_PATH, "LANG": "C.UTF-8",
           "PYTHONDONTWRITEBYTECODE": "1"}       # no __pycache__ left in bench/
    if "ROS_DOMAIN_ID" in os.environ:            # nothing should start a node; if one did, on our domain
        env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    return env


def _relative(path, cwd):
    rel = os.path.relpath(path, cwd)
    return rel if "/" in rel else f"./{rel}"


def _run(argv, cwd, entered, timeout=120.0):
    """Run argv; a script that does its work instead of answering is stopped at the
    timeout with everything it started (its own session, killed as a group)."""
    if entered:                                  # enter the environment as a user would
        argv = ["bash", "-c", '. "$0" && exec "$@"', _relative(ROOT / "tools" / "env.sh", cwd), *argv]
    proc = subprocess.Popen(argv, cwd=cwd, env=_clean_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{' '.join(argv)} still running after {timeout:g} s (doing its work?):\n{out}\n{err}")
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def test_every_script_is_found():
    names = {p.relative_to(ROOT).as_posix() for p, _ in SCRIPTS}
    assert {"tools/setup", "tools/demo", "tools/test", "tools/run", "tools/trial", "tools/fig3", "tools/lint",
            "bench/run-all", "bench/sim_bench.py", "bench/graph_bench.py"} <= names, names
    for p, kind in SCRIPTS:
        if kind == "shell":
            assert os.access(p, os.X_OK), f"{p} is not executable"


def _check_help(script, argv, cwd, entered):
    r = _run(argv, cwd, entered)
    said = f"{' '.join(argv)} (cwd {cwd}, entered={entered}): exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    assert r.returncode == 0, said
    assert script.name in r.stdout and len(r.stdout.strip().splitlines()) >= 2, said    # a usage text
    assert "[setup]" not in r.stderr and "[test]" not in r.stderr and "[bench]" not in r.stderr, said
    assert not any(line.startswith('{"name"') for line in r.stdout.splitlines()), said  # no figures


@pytest.mark.parametrize("entered", [False, True], ids=["clean-env", "entered"])
@pytest.mark.parametrize("script,kind", SCRIPTS, ids=[p.relative_to(ROOT).as_posix() for p, _ in SCRIPTS])
def test_help_from_another_directory(script, kind, entered, tmp_path):
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    rel = _relative(script, cwd)
    if kind == "python":
        python = "python" if entered else shutil.which("python3", path=CLEAN_PATH)
        assert python, f"no python3 on {CLEAN_PATH}"
        argv = [python, rel, "--help"]
    else:
        argv = [rel, "--help"]
    _check_help(script, argv, cwd, entered)
    assert list(cwd.iterdir()) == [], f"{script.name} --help left files in its working directory"


SHELL = [p for p, kind in SCRIPTS if kind == "shell"]


@pytest.mark.parametrize("entered", [False, True], ids=["clean-env", "entered"])
@pytest.mark.parametrize("script", SHELL, ids=[p.relative_to(ROOT).as_posix() for p in SHELL])
def test_help_from_the_root_by_relative_path(script, entered):
    """``./bench/run-all`` from the root: a script that changes directory before it uses
    its own relative path fails here (deeper temporary directories can hide that)."""
    _check_help(script, [f"./{script.relative_to(ROOT).as_posix()}", "--help"], ROOT, entered)


def test_env_sh_can_be_sourced_from_another_directory(tmp_path):
    r = _run(["bash", "-c", 'printf "%s\\n" "$GAZE_ROOT" "$(command -v python)"'], tmp_path, entered=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [str(ROOT), str(ROOT / ".venv" / "bin" / "python")], r.stdout


def test_help_is_not_a_command(tmp_path):
    """The control case: a script started with an unknown argument fails, so the exit 0
    above is the scripts' answer to --help, not an exit code they give to anything."""
    for name in ("tools/setup", "tools/lint", "bench/run-all"):
        r = _run([_relative(ROOT / name, tmp_path), "--no-such-option"], tmp_path, entered=False)
        assert r.returncode == 2 and "unknown argument" in r.stderr, (name, r.returncode, r.stderr)
