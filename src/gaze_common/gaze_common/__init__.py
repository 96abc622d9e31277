"""gaze_common package."""
