"""The node runtime seam: rclpy where ROS 2 is installed, an rmw_zenoh-compatible embedded
runtime over Zenoh where it is not.
"""
