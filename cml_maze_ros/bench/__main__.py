"""`python -m cml_maze_ros.bench`: the same as `cml-maze bench`."""
import sys

from . import main

if __name__ == '__main__':
    sys.exit(main())
