"""An example gaze strategy plugin (docs/strategies.md)."""
