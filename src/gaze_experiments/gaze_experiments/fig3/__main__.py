"""``python -m gaze_experiments.fig3``: the fig3 command (:mod:`.cli`)."""
from gaze_experiments.fig3.cli import main

raise SystemExit(main())
