"""Imported by the bench scripts that measure on the real graph: run a plan as a sweep into
a temporary results file and return its rows, or None (with the reason on stderr) when
the sweep did not finish every trial. The file is removed either way."""
import shutil
import sys
import tempfile
from pathlib import Path

from gaze_experiments.sweep import read_results, run_sweep


def sweep_rows(plan, label, **sweep_options):
    tmp = Path(tempfile.mkdtemp(prefix=f"{label}-"))
    try:
        code = run_sweep(plan, tmp / "rows.csv", label=label, **sweep_options)
        rows = read_results(tmp / "rows.csv").rows
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if code != 0 or len(rows) != len(plan):
        print(f"[{label}] the sweep ended with {code}, {len(rows)} of {len(plan)} trials", file=sys.stderr)
        return None
    return rows
