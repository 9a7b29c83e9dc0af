# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""ament_python package definition for quad_mpc_ros.

Runtime dependencies are pinned in requirements.txt (PyPI set-up) and declared in package.xml
(ROS distribution set-up); they are not repeated in install_requires so that a colcon build on
a real ROS installation does not try to pip-install rclpy. Version, maintainer and URLs come
from package.xml, their one source.
"""
import shutil
import xml.etree.ElementTree as ElementTree
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

PACKAGE = "quad_mpc_ros"
HERE = Path(__file__).resolve().parent
MANIFEST = ElementTree.parse(HERE / "package.xml").getroot()
MAINTAINER = MANIFEST.find("maintainer")
URLS = {url.get("type", "website"): url.text.strip() for url in MANIFEST.findall("url")}

CLI = "quad-mpc"


def _cli_on_path(script_dir: str) -> list:
    """Copy the ``quad-mpc`` script from ``<prefix>/lib/quad_mpc_ros`` (where setup.cfg puts
    the executables, for ``ros2 run``) to ``<prefix>/bin``, so that it is on PATH after
    sourcing a colcon install (colcon adds ``<prefix>/bin`` to PATH when it exists). Only
    for that ament layout: a pip install has its console scripts in bin already."""
    scripts = Path(script_dir)
    if scripts.name != PACKAGE or scripts.parent.name != "lib" or not (scripts / CLI).is_file():
        return []
    target = scripts.parent.parent / "bin" / CLI
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(scripts / CLI, target)
    return [str(target)]


class InstallScriptsWithCli(install_scripts):
    """``setup.py install`` (colcon build) also puts ``quad-mpc`` into ``<prefix>/bin``."""

    def run(self):
        super().run()
        # a staged install (bdist_wheel sets install's root) is not the final layout
        staged = self.get_finalized_command("install").root
        self._cli = [] if staged else _cli_on_path(self.install_dir)

    def get_outputs(self):  # listed in install --record with the other installed files
        return super().get_outputs() + getattr(self, "_cli", [])


class DevelopWithCli(develop):
    """``setup.py develop`` (colcon build --symlink-install), likewise."""

    def run(self):
        super().run()
        _cli_on_path(self.script_dir)


setup(
    name=PACKAGE,
    version=MANIFEST.find("version").text.strip(),
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml", "CHANGELOG.rst", "LICENSE"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/vehicles", glob("config/vehicles/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    cmdclass={"install_scripts": InstallScriptsWithCli, "develop": DevelopWithCli},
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
            # entry_points.py: explicit process set-up (BLAS threads), then the module's main
            "quad-mpc = quad_mpc_ros.entry_points:quad_mpc",
            "plant_node = quad_mpc_ros.entry_points:plant_node",
            "mpc_node = quad_mpc_ros.entry_points:mpc_node",
            "tuner_node = quad_mpc_ros.entry_points:tuner_node",
            "recorder_node = quad_mpc_ros.entry_points:recorder_node",
            "replay_node = quad_mpc_ros.entry_points:replay_node",
            "mavlink_bridge = quad_mpc_ros.entry_points:mavlink_bridge",
            "px4_bridge = quad_mpc_ros.entry_points:px4_bridge",
        ],
    },
)
