"""Start the layout publisher and the planner with the package's config/planner.yaml.

    ros2 launch uav_cell_planner planner.launch.py
    ros2 launch uav_cell_planner planner.launch.py params_file:=/path/to/my_planner.yaml

The planner is a managed (lifecycle) node, started as a ``launch_ros`` LifecycleNode: with its
default ``autostart: true`` it configures and activates itself; set ``autostart: false`` in the
params file to leave the transitions to ``ros2 lifecycle set`` or a lifecycle manager.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("uav_cell_planner"), "config", "planner.yaml")
    params_file = LaunchConfiguration("params_file")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS params file of the planner node"),
        Node(package="uav_cell_planner", executable="layout_publisher", name="layout_publisher", output="screen"),
        LifecycleNode(package="uav_cell_planner", executable="planner", name="uav_cell_planner", namespace="",
                      output="screen", parameters=[params_file]),
    ])
