"""The ROS bus: nodes, message conversion (ros_io), topics, the launcher and supervisor,
recording, the Foxglove bridge, hosts and the DDS profile. Everything here imports rclpy or
serves a process that does; the modules it wires live in ``cml_maze_ros.core``."""
