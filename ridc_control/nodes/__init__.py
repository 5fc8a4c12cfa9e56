"""The ROS 2 nodes of the suite (plant, controller, trajectory, recorder) and what only they share
(:mod:`.base_node`). Modules here may import rclpy; they turn messages into arrays, call the core
and publish."""
