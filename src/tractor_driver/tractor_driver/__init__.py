"""A real tractor's driver interfaces (ISOBUS guidance), ROS-free logic with thin rclpy nodes."""
