"""The /dev/shm reaper: only Fast DDS files, never the machine-wide low ports, never a
file some live process still holds."""
import os
import subprocess
import sys
import uuid

from gaze_common.fastdds_shm import SHM, fastdds_files, mapped_shm, reap


def test_fastdds_files_adds_companions_and_skips_shared_low_ports():
    got = fastdds_files({"fastrtps_0cf0d465e10f346e", "sem.fastrtps_port54411_mutex",
                         "fastrtps_port7001", "sem.fastrtps_port7001_mutex", "lttng-ust-wait-8", "other"})
    assert got == {"fastrtps_0cf0d465e10f346e", "fastrtps_0cf0d465e10f346e_el",
                   "sem.fastrtps_0cf0d465e10f346e_mutex",
                   "fastrtps_port54411", "fastrtps_port54411_el", "sem.fastrtps_port54411_mutex"}


def test_reap_removes_only_what_no_live_process_holds():
    base = f"fastrtps_{uuid.uuid4().hex[:16]}"
    files = [SHM / base, SHM / f"{base}_el"]
    for f in files:
        f.write_bytes(b"x")
    # A live process holding the segment open keeps it (and, by name, nothing else).
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; f = open(sys.argv[1]); "
                               "print('ok', flush=True); time.sleep(60)", str(files[0])],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ok"
        assert base in mapped_shm(holder.pid)
        removed, left = reap(fastdds_files({base}), timeout=0.3)
        assert removed == [f"{base}_el"] and left == [base]
        assert files[0].exists() and not files[1].exists()
    finally:
        holder.kill()
        holder.wait()
    try:
        removed, left = reap(fastdds_files({base}), timeout=2.0)
        assert removed == [base] and left == []
        assert not files[0].exists()
    finally:
        for f in files:
            if f.exists():
                os.unlink(f)
