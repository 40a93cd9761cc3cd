"""Thin rclpy adapters around the pure core: one module per node."""
