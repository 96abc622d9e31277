"""Where a record came from: the code version and machine of each run that added rows to it,
one line per run in DIR/runs.csv (fig3 and the sweep write it; docs cite it). ROS-free."""
import os
import subprocess
from pathlib import Path

from gaze_common.numerics import describe


def code_version():
    """The git commit the installed code was built from, as far as we can tell ('+dirty': the
    tree had uncommitted changes to tracked files)."""
    root = os.environ.get("GAZE_ROOT") or str(Path(__file__).resolve().parents[3])
    try:
        head = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=False).stdout.strip()
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=False).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head or "unknown") + ("+dirty" if dirty else "")


RUN_LOG_COLUMNS = ["started_at", "finished_at", "wall_s", "command", "rows_before", "rows_after", "exit_code",
                   "code_version", "machine"]


def append_run_log(out, entry):
    """One line of DIR/runs.csv per part, with one write and fsync. A log from before a
    column (``machine``: what the driver computed with, gaze_common.numerics.describe) is
    rewritten once with it, its older lines empty there."""
    path = Path(out) / "runs.csv"
    cols = RUN_LOG_COLUMNS
    if path.exists():
        lines = path.read_text().splitlines()
        header = lines[0].split(",") if lines else []
        if header != cols and header == cols[:len(header)]:
            pad = "," * (len(cols) - len(header))
            tmp = path.with_suffix(".csv.tmp")
            tmp.write_text("\n".join([",".join(cols)] + [line + pad for line in lines[1:]]) + "\n")
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
        elif header and header != cols:
            raise ValueError(f"{path}: its header is not a run log's ({header})")
    new = not path.exists()
    line = ",".join(str(entry.get(c, "")).replace(",", ";") for c in cols) + "\n"
    fd = os.open(str(path), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        if new:
            os.write(fd, (",".join(cols) + "\n").encode())
        os.write(fd, line.encode())
        os.fsync(fd)
    finally:
        os.close(fd)




class RunLog:
    """The run log line of one run that adds rows to ``results``, as a context manager:
    rows before and after, wall time, the command, its exit code (set ``code``), the code
    version and the machine; written when the run ends, however it ends (an interrupted
    run's finished rows are in the record: so is the line that says how they got there)."""

    def __init__(self, folder, command, count_rows):
        self.folder, self.command, self.count_rows = Path(folder), command, count_rows
        self.code = 1

    def __enter__(self):
        import time
        self.before = self.count_rows()
        self.started, self.t0 = time.strftime("%Y-%m-%dT%H:%M:%S"), time.monotonic()
        self.version = code_version()
        return self

    def __exit__(self, *exc):
        import time
        self.folder.mkdir(parents=True, exist_ok=True)
        append_run_log(self.folder, {"started_at": self.started, "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                     "wall_s": round(time.monotonic() - self.t0, 1), "command": self.command,
                                     "rows_before": self.before, "rows_after": self.count_rows(),
                                     "exit_code": self.code, "code_version": self.version, "machine": describe()})
        return False


def read_run_log(folder):
    """The lines of DIR/runs.csv as dicts ([] without one)."""
    import csv
    path = Path(folder) / "runs.csv"
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def provenance_line(rows, folders=()):
    """One line a report starts with, from what the records hold: how many trials, when they
    finished, on which machines (the rows' ``machine``), and with which code (the runs.csv
    of ``folders``, the folders of the results files; said so when there is none)."""
    done = sorted(str(r.get("finished_at") or "") for r in rows if r.get("finished_at"))
    machines = {}
    for r in rows:
        m = r.get("machine") or "not recorded"
        machines[m] = machines.get(m, 0) + 1
    runs = [line for folder in dict.fromkeys(str(Path(f)) for f in folders) for line in read_run_log(folder)]
    versions = list(dict.fromkeys(line["code_version"] for line in runs if line.get("code_version")))
    text = f"Provenance: {len(rows)} trials"
    if done:
        text += f", finished {done[0][:16]} to {done[-1][:16]}"
    text += "; machines: " + "; ".join(f"{m} ({n})" for m, n in sorted(machines.items(), key=lambda x: -x[1]))
    if runs:
        text += f"; {len(runs)} runs in runs.csv, code " + ", ".join(versions)
        # a results file from before the rows' machine column: its runs may still say theirs
        ran_on = list(dict.fromkeys(line["machine"] for line in runs if line.get("machine")))
        if ran_on and "not recorded" in machines:
            text += f" (machines of {sum(bool(x.get('machine')) for x in runs)} of the runs: " + "; ".join(ran_on) + ")"
    else:
        text += "; no runs.csv beside the rows: their code version is not recorded"
    return text + "."
