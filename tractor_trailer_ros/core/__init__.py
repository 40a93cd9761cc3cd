"""
Pure numerical core: model, flat maps, planner, controllers, simulator, metrics.

Nothing in this package imports rclpy or any ROS message package.
"""
