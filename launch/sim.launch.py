"""Simulation bring-up: the pybullet bridge and the shape controller on sim time (needs launch_ros).

Usage::

    ros2 launch snake_shape_ros sim.launch.py [lockstep:=true] [gui:=false]
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Bridge and controller with the package's parameter files."""
    config = Path(get_package_share_directory('snake_shape_ros')) / 'config'
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'lockstep', default_value='true', description='physics paced by the controller'
            ),
            DeclareLaunchArgument('gui', default_value='false', description='pybullet GUI'),
            Node(
                package='snake_shape_ros',
                executable='sim_bridge',
                name='sim_bridge',
                output='screen',
                parameters=[
                    str(config / 'sim_bridge.yaml'),
                    {'lockstep': LaunchConfiguration('lockstep'), 'gui': LaunchConfiguration('gui')},
                ],
            ),
            Node(
                package='snake_shape_ros',
                executable='controller',
                name='controller',
                output='screen',
                parameters=[str(config / 'controller.yaml'), {'use_sim_time': True}],
            ),
        ]
    )
