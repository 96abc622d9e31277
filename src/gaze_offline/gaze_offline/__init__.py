"""gaze_offline package: learning and calibration on the simulator, offline only."""
