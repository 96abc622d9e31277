"""gaze_sim package."""
