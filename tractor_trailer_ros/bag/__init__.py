"""rosbag2 (MCAP) writing and reading, without rclpy: the recorder and the analysis use it."""
