"""Robot PC bring-up: the Dynamixel driver and the shape controller (needs apt ROS 2 Jazzy + launch_ros).

Usage::

    ros2 launch snake_shape_ros robot.launch.py [port:=/dev/ttyUSB0] [profile:=experiment]
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Driver and controller with the package's parameter files."""
    config = Path(get_package_share_directory('snake_shape_ros')) / 'config'
    dynamixel = str(config / 'dynamixel.yaml')
    return LaunchDescription(
        [
            DeclareLaunchArgument('port', default_value='/dev/ttyUSB0', description='servo bus serial port'),
            DeclareLaunchArgument(
                'profile', default_value='experiment', description='controller gain profile'
            ),
            Node(
                package='snake_shape_ros',
                executable='dynamixel_driver',
                name='dynamixel_driver',
                output='screen',
                parameters=[dynamixel, {'config_file': dynamixel, 'port': LaunchConfiguration('port')}],
            ),
            Node(
                package='snake_shape_ros',
                executable='controller',
                name='controller',
                output='screen',
                parameters=[str(config / 'controller.yaml'), {'profile': LaunchConfiguration('profile')}],
            ),
        ]
    )
