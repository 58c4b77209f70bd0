"""Pure numpy core: HDC algebra, CMLs, maze world, map/policy and the hierarchy.

Never imports rclpy, so experiments run thousands of mazes in-process.
"""
