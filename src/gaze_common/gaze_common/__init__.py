"""Shared ROS-free pieces of the gaze graph: DDS guard, observation model, conversions."""
