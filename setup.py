from glob import glob

from setuptools import find_packages, setup

package_name = 'cml_maze_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')
         + glob('config/*.xml')),
        ('share/' + package_name + '/msg_defs', glob('msg_defs/*.yaml')),
        ('share/' + package_name + '/mazes', glob('mazes/*.txt')),
    ],
    install_requires=['setuptools', 'numpy', 'PyYAML'],
    zip_safe=True,
    maintainer='cml_maze_ros developers',
    maintainer_email='dev@cml-maze.invalid',
    description='CML + HDC sequential goal completion in a maze, as a ROS 2 node graph',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cml-maze = cml_maze_ros.cli:main',
            'executive = cml_maze_ros.ros.nodes.executive:main',
            'maze_sim = cml_maze_ros.ros.nodes.maze_sim:main',
            'grid_planner = cml_maze_ros.ros.nodes.grid_planner:main',
            'object_planner = cml_maze_ros.ros.nodes.object_planner:main',
            'launcher = cml_maze_ros.ros.launcher:main',
        ],
    },
)
