"""Launch the gear_twin live graph: `ros2 launch gear_twin_sim twin.launch.py [record:=BAG]`.

The same nodes and parameter file as `gear-twin-sim graph` (gear_twin_sim.graph), for ROS
installations where `ros2 launch` exists.
"""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from gear_twin_sim.graph import LIVE_GRAPH, RECORDER, default_params_file


def generate_launch_description() -> LaunchDescription:
    """Nodes of LIVE_GRAPH with config/twin.yaml, and a recorder when record:=BAG is given."""
    params = LaunchConfiguration('params_file')
    record = LaunchConfiguration('record')
    nodes = [
        Node(package=n.package, executable=n.executable, name=n.name, parameters=[params],
             output='screen')
        for n in LIVE_GRAPH
    ]
    recorder = Node(
        package=RECORDER.package, executable=RECORDER.executable, name=RECORDER.name,
        parameters=[{'output': record}], output='screen',
        condition=IfCondition(PythonExpression(["'", record, "' != ''"])),
    )
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=str(default_params_file())),
        DeclareLaunchArgument('record', default_value='', description='bag to record into'),
        recorder,
        *nodes,
    ])
