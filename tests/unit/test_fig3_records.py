"""A Fig. 3 record's files: DIR/runs.csv (one line per part; a log from before the machine
column upgraded in place without losing a line) and a report over several results files
(--rows: a trial re-run elsewhere replaces its row by key)."""
import csv

import pytest

from gaze_experiments.conditions import make_conditions
from gaze_experiments.fig3 import RUN_LOG_COLUMNS, append_run_log, merge_rows
from gaze_experiments.sweep.results import COLUMNS, encode_row, trial_key

OLD = "started_at,finished_at,wall_s,command,rows_before,rows_after,exit_code,code_version"


def _entry(**kw):
    e = {"started_at": "s", "finished_at": "f", "wall_s": 1.5, "command": "fig3 A --strategies reward,random",
         "rows_before": 0, "rows_after": 2, "exit_code": 0, "code_version": "abc1234",
         "machine": "x86_64 CPU; numpy 2.4.6 X86_V3; openblas Haswell"}
    e.update(kw)
    return e


def test_a_log_from_before_the_machine_column_is_upgraded_and_continued(tmp_path):
    (tmp_path / "runs.csv").write_text(OLD + "\n" + "a,b,3.0,fig3 all,0,90,130,476917e\n")
    append_run_log(tmp_path, _entry())
    lines = (tmp_path / "runs.csv").read_text().splitlines()
    assert lines[0] == ",".join(RUN_LOG_COLUMNS) and RUN_LOG_COLUMNS[-1] == "machine"
    assert lines[1] == "a,b,3.0,fig3 all,0,90,130,476917e,"          # the old part: no machine known
    assert lines[2] == "s,f,1.5,fig3 A --strategies reward;random,0,2,0,abc1234," \
                       "x86_64 CPU; numpy 2.4.6 X86_V3; openblas Haswell"
    assert not list(tmp_path.glob("*.tmp"))
    append_run_log(tmp_path, _entry(code_version="def5678"))
    assert len((tmp_path / "runs.csv").read_text().splitlines()) == 4


def test_a_new_log_and_a_foreign_file(tmp_path):
    append_run_log(tmp_path, _entry())
    assert (tmp_path / "runs.csv").read_text().splitlines()[0] == ",".join(RUN_LOG_COLUMNS)
    other = tmp_path / "other"
    other.mkdir()
    (other / "runs.csv").write_text("x,y\n1,2\n")
    with pytest.raises(ValueError, match="not a run log"):
        append_run_log(other, _entry())
    assert (other / "runs.csv").read_text() == "x,y\n1,2\n"


def _rows_file(path, rows):
    data = encode_row({c: c for c in COLUMNS})
    for seed, placed in rows:
        c = make_conditions({}, seed=seed, strategy="reward")
        row = {k: 0 for k in COLUMNS} | c.as_dict()
        row.update(key=trial_key(c), lockstep=True, finished_at="t", placed_correct=placed, digest=f"d{placed}")
        data += encode_row(row)
    path.write_bytes(data)
    return path


def test_rows_of_several_files_a_later_one_replacing_by_key(tmp_path):
    a = _rows_file(tmp_path / "a.csv", [(1000, 40), (1001, 41), (1002, 42)])
    b = _rows_file(tmp_path / "b.csv", [(1001, 50), (1003, 53)])
    rows, said = merge_rows([a, b])
    assert sorted((r["seed"], r["placed_correct"]) for r in rows) == [(1000, 40), (1001, 50), (1002, 42), (1003, 53)]
    assert said == f"Rows: `{a}` (3 rows); `{b}` (2 rows, 1 of them in place of earlier rows of the same key)."
    with pytest.raises(ValueError, match="no file"):
        merge_rows([a, tmp_path / "missing.csv"])


def test_a_run_log_line_is_written_however_the_run_ends(tmp_path):
    from gaze_experiments.provenance import RunLog
    rows = [1, 2]
    with RunLog(tmp_path / "new", "sweep --out x.csv", lambda: len(rows)) as log:
        rows.append(3)
        log.code = 0
    with pytest.raises(KeyboardInterrupt):
        with RunLog(tmp_path / "new", "sweep --out x.csv --resume", lambda: len(rows)):
            rows.append(4)
            raise KeyboardInterrupt          # interrupted: its finished rows are in, and so is its line
    with open(tmp_path / "new" / "runs.csv", newline="") as f:
        lines = list(csv.DictReader(f))
    assert [(r["rows_before"], r["rows_after"], r["exit_code"]) for r in lines] == [("2", "3", "0"), ("3", "4", "1")]
    assert lines[1]["command"] == "sweep --out x.csv --resume" and all(r["machine"] for r in lines)


def test_the_provenance_line_says_what_the_records_hold(tmp_path):
    from gaze_experiments.provenance import provenance_line
    rows = [{"finished_at": "2026-12-21T11:50:36", "machine": "x86_64 A"},
            {"finished_at": "2026-12-23T15:21:49", "machine": "x86_64 B"},
            {"finished_at": "2026-12-22T10:00:00", "machine": "x86_64 B"}, {"finished_at": ""}]
    text = provenance_line(rows, [tmp_path])
    assert text.startswith("Provenance: 4 trials, finished 2026-12-21T11:50 to 2026-12-23T15:21; "
                           "machines: x86_64 B (2); x86_64 A (1); not recorded (1)")
    assert text.endswith("no runs.csv beside the rows: their code version is not recorded.")
    append_run_log(tmp_path, _entry())
    append_run_log(tmp_path, _entry(code_version="def5678"))
    assert "; 2 runs in runs.csv, code abc1234, def5678 (machines of 2 of the runs: x86_64 CPU;" in \
        provenance_line(rows, [tmp_path, tmp_path])


def test_the_runs_say_their_machine_where_the_rows_cannot(tmp_path):
    from gaze_experiments.provenance import provenance_line
    append_run_log(tmp_path, _entry(machine=""))            # no machine: an old run
    append_run_log(tmp_path, _entry(code_version="def5678", machine="x86_64 EPYC"))
    text = provenance_line([{"finished_at": "2026-12-25T02:41:00"}], [tmp_path])
    assert text.endswith("code abc1234, def5678 (machines of 1 of the runs: x86_64 EPYC).")
