"""Trials and experiments of the gaze graph."""
