"""python -m gaze_experiments.sweep: the sweep's command line."""
from gaze_experiments.sweep.cli import main

raise SystemExit(main())
