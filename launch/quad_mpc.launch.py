"""ROS 2 launch file for a real ROS installation: a thin mirror of ``quad-mpc bringup``.

    ros2 launch quad_mpc_ros quad_mpc.launch.py [namespace:=uav1] [tune:=true]
        [record:=runs/flight.mcap] [mode:=lockstep|realtime]

Starts plant_node (quad_plant) and mpc_node (mpc_guidance) with config/plant.yaml and
config/mpc.yaml, and optionally tuner_node (fala_tuner, config/tuner.yaml, exits when done) and
recorder_node (mcap_recorder). In realtime mode, use_sim_time is turned off. Not runnable in the
PyPI set-up (no ``launch`` package there); use ``quad-mpc bringup`` instead.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

PACKAGE = "quad_mpc_ros"


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    ns = LaunchConfiguration("namespace")
    mode = LaunchConfiguration("mode")
    record = LaunchConfiguration("record")
    sim_time = PythonExpression(["'", mode, "' == 'lockstep'"])
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="vehicle namespace"),
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep | realtime"),
        DeclareLaunchArgument("tune", default_value="false", description="run the FALA tuner"),
        DeclareLaunchArgument("record", default_value="", description="MCAP file to record into"),
        Node(
            package=PACKAGE, executable="recorder_node", name="mcap_recorder", namespace=ns,
            parameters=[{"output": record}],
            condition=IfCondition(PythonExpression(["'", record, "' != ''"])),
        ),
        Node(
            package=PACKAGE, executable="plant_node", name="quad_plant", namespace=ns,
            parameters=[os.path.join(config, "plant.yaml"), {"mode": mode}],
        ),
        Node(
            package=PACKAGE, executable="mpc_node", name="mpc_guidance", namespace=ns,
            parameters=[os.path.join(config, "mpc.yaml"), {"use_sim_time": sim_time}],
        ),
        Node(
            package=PACKAGE, executable="tuner_node", name="fala_tuner", namespace=ns,
            parameters=[os.path.join(config, "tuner.yaml"),
                        {"use_sim_time": sim_time, "shutdown_on_finish": True}],
            condition=IfCondition(LaunchConfiguration("tune")),
        ),
    ])
