"""Flatness-based trailer trajectory tracking for tractor-trailer AGVs (ROS 2 Jazzy)."""

__version__ = '0.1.0'
