"""cml_maze_ros: CML + HDC sequential goal completion as a ROS 2 node graph."""
