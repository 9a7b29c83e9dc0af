"""ament_python package definition for quad_mpc_ros.

Runtime dependencies are pinned in requirements.txt (PyPI set-up) and declared in package.xml
(ROS distribution set-up); they are not repeated in install_requires so that a colcon build on
a real ROS installation does not try to pip-install rclpy. Version, maintainer and URLs come
from package.xml, their one source.
"""
import xml.etree.ElementTree as ElementTree
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "quad_mpc_ros"
HERE = Path(__file__).resolve().parent
MANIFEST = ElementTree.parse(HERE / "package.xml").getroot()
MAINTAINER = MANIFEST.find("maintainer")
URLS = {url.get("type", "website"): url.text.strip() for url in MANIFEST.findall("url")}

setup(
    name=PACKAGE,
    version=MANIFEST.find("version").text.strip(),
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml", "CHANGELOG.rst", "LICENSE"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest", "pytest-timeout", "rosbags"]},
    zip_safe=True,
    maintainer=MAINTAINER.text.strip(),
    maintainer_email=MAINTAINER.get("email"),
    url=URLS.get("repository", ""),
    project_urls={"Source": URLS.get("repository", ""), "Bug Tracker": URLS.get("bugtracker", "")},
    description="Learned-weight (FALA) dual-mode MPC guidance for a quadcopter, ROS 2 Jazzy.",
    license="Apache-2.0",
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
