"""Adapters that turn third-party grid worlds into the core Maze (see minigrid_adapter)."""
