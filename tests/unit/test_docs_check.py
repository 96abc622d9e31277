"""tools/docs-check finds what breaks a user's reading: a link or an image that points at
nothing, a command the repository does not have, a README over its length budget; and
passes what is there. Documents are written to tmp_path; commands resolve against this
repository, the `--help` runs through an injected runner (one real `tools/test --help`
shows the default runner's answer), so the test takes well under a second of work."""
import importlib.machinery
import importlib.util
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load():
    loader = importlib.machinery.SourceFileLoader("docs_check", str(ROOT / "tools" / "docs-check"))
    spec = importlib.util.spec_from_loader("docs_check", loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


dc = _load()


class Runner:
    """Every command's --help exits 0, except those named in fail; records what ran."""

    def __init__(self, fail=()):
        self.fail, self.ran = set(fail), []

    def __call__(self, argv, cwd):
        self.ran.append([Path(argv[0]).name, *argv[1:]])
        return 1 if Path(argv[0]).name in self.fail else 0


def _fake_install(tmp_path):
    """An install tree where ros2run finds one package with one executable."""
    prefix = tmp_path / "install"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True, exist_ok=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "gaze_sim").write_text("")
    exe = prefix / "lib" / "gaze_sim" / "sim"
    exe.parent.mkdir(parents=True, exist_ok=True)
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    return {"AMENT_PREFIX_PATH": str(prefix), "PATH": os.environ.get("PATH", "")}


def _check(tmp_path, text, runner=None, env=None, name="page.md", readme=False):
    doc = tmp_path / name
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text, encoding="utf-8")
    checker = dc.Checker(ROOT, runner=runner or Runner(), env=env if env is not None else _fake_install(tmp_path))
    findings, stats = dc.check([doc], checker, readme=doc if readme else None)
    return [f.replace(f"{tmp_path}/", "") for f in findings], stats, checker


def test_a_broken_link_and_a_missing_image_are_found(tmp_path):
    (tmp_path / "there.md").write_text("# A page\n\n## Its section\n")
    (tmp_path / "fig.png").write_bytes(b"\x89PNG")
    text = ("See [the page](there.md), [its section](there.md#its-section) and ![a figure](fig.png).\n"
            "Broken: [gone](docs/gone.md), [no such section](there.md#nowhere), ![missing](img/missing.png).\n"
            "Not links: `[x](inline-code.md)`, [the web](https://example.org/nowhere.md), `a code span\n"
            "over two lines [x](nowhere.md)`.\n"
            "A link over a line break: [a broken\n"
            "one](gone-too.md).\n"
            "```\n[in a code block](nowhere.md)\n```\n")
    findings, stats, _ = _check(tmp_path, text)
    assert len(findings) == 4, findings
    assert "page.md:2: link target docs/gone.md does not exist" in findings
    assert "page.md:5: link target gone-too.md does not exist" in findings
    assert any("page.md:2: link there.md#nowhere: no heading #nowhere" in f for f in findings), findings
    assert "page.md:2: image target img/missing.png does not exist" in findings
    assert stats["links"] == 7


def test_an_unknown_command_fails_and_a_real_one_passes(tmp_path):
    runner = Runner()
    text = ("```bash\n"
            "tools/nosuch --flag        # not in the repository\n"
            "tools/test -k memory -x\n"
            "./tools/test\n"
            "ros2run gaze_sim sim --ros-args -p real_time_factor:=1.0\n"
            "ros2run gaze_sim nosuch_node\n"
            "ros2run nosuch_pkg sim\n"
            "tools/run python bench/nosuch_bench.py\n"
            "ROS_DOMAIN_ID=61 unshare -n bash -c 'ip link set lo up; exec tools/nosuch2 --x'\n"
            "ros2lite topic echo /score --once\n"
            ". tools/env.sh\n"
            "cat results.csv | head   # not checked\n"
            "```\n")
    findings, stats, _ = _check(tmp_path, text, runner=runner)
    said = "\n".join(findings)
    assert len(findings) == 5, said
    assert "page.md:2: tools/nosuch: no such script" in said
    assert "page.md:6: ros2run gaze_sim nosuch_node: package gaze_sim has no executable nosuch_node" in said
    assert "page.md:7: ros2run nosuch_pkg sim: package nosuch_pkg not found" in said
    assert "page.md:8: tools/run python bench/nosuch_bench.py: no such file" in said
    assert "page.md:9: tools/nosuch2: no such script" in said
    assert ["test", "--help"] in runner.ran and ["ros2lite", "topic", "echo", "--help"] in runner.ran
    assert runner.ran.count(["test", "--help"]) == 1                  # each --help runs once
    assert not any(r[0] == "sim" for r in runner.ran)                 # a node is never started
    assert stats["commands"] == 10


def test_a_command_whose_help_fails_is_found(tmp_path):
    findings, _, _ = _check(tmp_path, "```\ntools/trial --length 60\n```\n", runner=Runner(fail={"trial"}))
    assert findings == ["page.md:2: `tools/trial --help` exited 1: tools/trial --length 60"]


def test_the_real_runner_passes_a_real_help_and_fails_a_missing_script(tmp_path):
    text = "```bash\ntools/test --help\ntools/nosuch --help\n```\n"
    findings, _, checker = _check(tmp_path, text, runner=dc.run_quietly)
    assert findings == ["page.md:3: tools/nosuch: no such script: tools/nosuch --help"], findings
    assert list(checker.helped.values()) == [0]


def test_continued_lines_heredocs_and_other_languages(tmp_path):
    text = ("```bash\n"
            "tools/run ros2run gaze_sim sim \\\n"
            "    --ros-args -p x:=1\n"
            "ros2lite service call /gaze_sim/reset_trial gaze_interfaces/srv/ResetTrial \\\n"
            "  '{conditions: {seed: 3,\n"
            "    depth_plane: table}}'\n"
            "cat > /tmp/x.yaml <<'EOF'\n"
            "tools/nosuch_inside_a_heredoc\n"
            "EOF\n"
            "```\n"
            "```python\ntools/nosuch = 1\n```\n"
            "```yaml\nros2run: nosuch\n```\n")
    runner = Runner()
    findings, stats, _ = _check(tmp_path, text, runner=runner)
    assert findings == [], findings
    assert stats["commands"] == 2
    assert ["ros2lite", "service", "call", "--help"] in runner.ran


def test_the_readme_budget(tmp_path):
    budget = dc.README_BUDGET + dc.README_TOLERANCE
    ok, stats, _ = _check(tmp_path, "line\n" * budget, name="README.md", readme=True)
    assert ok == [] and stats["readme_lines"] == budget
    over, _, _ = _check(tmp_path, "line\n" * (budget + 1), name="README.md", readme=True)
    assert over == [f"README.md: {budget + 1} lines, over its budget of {budget} "
                    f"({dc.README_BUDGET} and a tolerance of {dc.README_TOLERANCE})"]
    other, _, _ = _check(tmp_path, "line\n" * (budget + 1), name="docs/long.md")
    assert other == []                                               # only the README has a budget


@pytest.mark.parametrize("heading,anchor", [
    ("Readings and departures", "readings-and-departures"),
    ("Inspecting the graph: `ros2lite`", "inspecting-the-graph-ros2lite"),
    ("Where a trial's CPU goes", "where-a-trials-cpu-goes"),
    ("Sweeps on Ray: one machine or a cluster", "sweeps-on-ray-one-machine-or-a-cluster"),
    ("The world (gaze_sim)", "the-world-gaze_sim"),
])
def test_slugs_as_github_makes_them(heading, anchor):
    assert dc.slug(heading) == anchor
