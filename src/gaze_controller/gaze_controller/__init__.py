"""gaze_controller package."""
