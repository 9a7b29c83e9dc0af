"""ament_python package definition for quad_mpc_ros.

Runtime dependencies are pinned in requirements.txt (PyPI set-up) and declared in package.xml
(ROS distribution set-up); they are not repeated here so that a colcon build on a real ROS
installation does not try to pip-install rclpy.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "quad_mpc_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="quad_mpc_ros developers",
    maintainer_email="dev@quad-mpc-ros.invalid",
    description="Learned-weight (FALA) dual-mode MPC guidance for a quadcopter, ROS 2 Jazzy.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "quad-mpc = quad_mpc_ros.cli:main",
            "plant_node = quad_mpc_ros.nodes.plant_node:main",
            "mpc_node = quad_mpc_ros.nodes.mpc_node:main",
            "tuner_node = quad_mpc_ros.nodes.tuner_node:main",
            "recorder_node = quad_mpc_ros.nodes.recorder_node:main",
            "replay_node = quad_mpc_ros.nodes.replay_node:main",
        ],
    },
)
