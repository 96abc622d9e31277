"""The sweep's ROS-free parts: ROS domain claims between processes, the results layouts,
and the code digest the Ray actors compare with the driver's."""
import subprocess
import sys
import textwrap

import pytest

from gaze_experiments.conditions import make_conditions
from gaze_experiments.sweep import domains, ray_backend
from gaze_experiments.sweep.results import (
    COLUMNS,
    COLUMNS_V1,
    COLUMNS_V3,
    COLUMNS_V4,
    ResultsFile,
    encode_row,
    read_results,
)


def test_a_claimed_domain_is_refused_to_another_process_until_its_holder_ends(tmp_path):
    lock = tmp_path / "domains.lock"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        sys.path[:0] = {sys.path!r}
        from gaze_experiments.sweep import domains
        c = domains.claim(84, {str(lock)!r})
        print("held" if c else "refused", flush=True)
        sys.stdin.read()
        """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert domains.is_claimed(84, lock)
        assert domains.claim(84, lock) is None
        other = domains.claim(85, lock)          # other domains stay free
        assert other is not None
        other.release()
    finally:
        holder.stdin.close()
        holder.wait(timeout=10)
    mine = domains.claim(84, lock)               # the kernel dropped the dead holder's claim
    assert mine is not None
    # Within one process too, a second claim of a held domain is refused.
    assert domains.claim(84, lock) is None
    mine.release()
    assert not domains.is_claimed(84, lock)


def test_domain_candidates_wrap_and_refuse_bad_bases():
    assert domains.candidates(231, 4) == [231, 232, 1, 2]
    with pytest.raises(ValueError, match="domain-base"):
        domains.candidates(233)
    with pytest.raises(ValueError):
        domains.claim(-1)


def _row(columns, key):
    # the layouts before the depth_plane column hold trials of the mid-height plane only
    c = make_conditions({"depth_plane": "mid_height"})
    row = {k: 0 for k in columns}
    row.update(c.as_dict())
    row.update(key=key, lockstep=True, finished_at="t")
    return row


def test_a_file_in_the_previous_layout_is_read_and_continued_in_it(tmp_path):
    path = tmp_path / "old.csv"
    path.write_bytes(encode_row({c: c for c in COLUMNS_V1}, COLUMNS_V1) + encode_row(_row(COLUMNS_V1, "a"), COLUMNS_V1))
    state = read_results(path)
    assert state.columns == COLUMNS_V1 and [r["key"] for r in state.rows] == ["a|plane=mid_height"]
    assert state.rows[0]["node"] == ""
    f = ResultsFile(path)
    f.open(resume=True)
    assert f.columns == COLUMNS_V1
    f.append(_row(COLUMNS, "b") | {"node": "host/abc"})
    f.close()
    state = read_results(path)
    assert state.bad_lines == 0 and [r["key"] for r in state.rows] == ["a|plane=mid_height", "b|plane=mid_height"]
    f = ResultsFile(path)
    f.open(resume=True)
    with pytest.raises(ValueError, match="predates the depth_plane column"):
        f.append(_row(COLUMNS, "t") | {"depth_plane": "table"})
    f.close()
    new = tmp_path / "new.csv"
    f = ResultsFile(new)
    f.open(resume=False)
    f.append(_row(COLUMNS, "c") | {"node": "host/abc"})
    f.close()
    assert read_results(new).rows[0]["node"] == "host/abc"
    with pytest.raises(ValueError, match="header"):
        read_results(new, columns=COLUMNS_V1)


def test_a_file_from_before_the_machine_column_continues_without_it(tmp_path):
    """results/fig3 is in COLUMNS_V3: resumed, its new rows keep its layout; a new file
    records each row's machine."""
    path = tmp_path / "v3.csv"
    path.write_bytes(encode_row({c: c for c in COLUMNS_V3}, COLUMNS_V3) + encode_row(_row(COLUMNS_V3, "a"), COLUMNS_V3))
    f = ResultsFile(path)
    f.open(resume=True)
    assert f.columns == COLUMNS_V3 and COLUMNS[:len(COLUMNS_V3) + 3] == COLUMNS_V3 + ["machine", "reset_s", "gap_s"]
    f.append(_row(COLUMNS, "b") | {"machine": "x86_64 CPU; numpy 2 X86_V3; openblas Haswell"})
    f.close()
    state = read_results(path)
    assert state.bad_lines == 0 and [r["machine"] for r in state.rows] == ["", ""]
    new = tmp_path / "new.csv"
    f = ResultsFile(new)
    f.open(resume=False)
    f.append(_row(COLUMNS, "c") | {"machine": "x86_64 CPU; numpy 2 X86_V3; openblas Haswell"})
    f.close()
    assert read_results(new).rows[0]["machine"].endswith("openblas Haswell")


def test_rows_record_the_wall_time_between_trials(tmp_path):
    """reset_s and gap_s are columns of a new file and read back as numbers; a row of a
    simulator's first trial has no gap (empty), and a COLUMNS_V4 file continues without them."""
    new = tmp_path / "new.csv"
    f = ResultsFile(new)
    f.open(resume=False)
    f.append(_row(COLUMNS, "a") | {"reset_s": 0.0123, "gap_s": ""})
    f.append(_row(COLUMNS, "b") | {"reset_s": 0.01, "gap_s": 0.2345})
    f.close()
    rows = read_results(new).rows
    assert [(r["reset_s"], r["gap_s"]) for r in rows] == [(0.0123, ""), (0.01, 0.2345)]
    old = tmp_path / "v4.csv"
    old.write_bytes(encode_row({c: c for c in COLUMNS_V4}, COLUMNS_V4))
    f = ResultsFile(old)
    f.open(resume=True)
    f.append(_row(COLUMNS, "c") | {"reset_s": 0.01, "gap_s": 0.2})
    f.close()
    state = read_results(old)
    assert state.columns == COLUMNS_V4 and state.bad_lines == 0 and state.rows[0]["gap_s"] == ""


def test_the_code_digest_changes_with_a_source_file(tmp_path, monkeypatch):
    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("x = 1\n")
    (pkg / "data.json").write_text("{}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(ray_backend, "PACKAGES", ("fakepkg",))
    a = ray_backend.code_fingerprint()
    assert a == ray_backend.code_fingerprint()
    (pkg / "data.json").write_text('{"k": 2}\n')
    b = ray_backend.code_fingerprint()
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "x.pyc").write_bytes(b"junk")
    assert ray_backend.code_fingerprint() == b != a
    monkeypatch.setattr(ray_backend, "PACKAGES", ("fakepkg", "no_such_package_here"))
    assert ray_backend.code_fingerprint() != b
