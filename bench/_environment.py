"""Imported first by each bench script: started outside the project's environment (no
GAZE_ROOT; e.g. ``python3 bench/sim_bench.py`` from any directory), re-run the script
inside it through tools/run with the same arguments. Inside it, this does nothing."""
import os
import sys

if "GAZE_ROOT" not in os.environ:
    _RUN = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "tools", "run")
    os.execv(_RUN, [_RUN, "python", os.path.abspath(sys.argv[0]), *sys.argv[1:]])
