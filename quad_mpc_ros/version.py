# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The package's version. ``package.xml`` is its one source (setup.py reads it too).

``package.xml`` holds it because ROS release tools (bloom, ``catkin_prepare_release``) bump it
there. In a checkout or a colcon ``--symlink-install`` the file sits next to the package
directory; an installed copy (pip wheel, plain colcon install) reads its distribution
metadata, which setup.py wrote from the same file.
"""
from __future__ import annotations

import functools
import importlib.metadata
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from .core.errors import ConfigError
PACKAGE = "quad_mpc_ros"


def read_package_xml_version(path: Path) -> str:
    """``<version>`` of a ROS ``package.xml``.

    Raises:
        ConfigError (a ValueError): the file has no non-empty ``<version>`` element.
    """
    element = ElementTree.parse(path).getroot().find("version")
    text = "" if element is None else (element.text or "").strip()
    if not text:
        raise ConfigError(f"{path}: no <version> element")
    return text


@functools.lru_cache(maxsize=1)
def package_version() -> str:
    """Version string (``"0.2.0"``): the checkout's package.xml, else the installed metadata.

    Raises:
        importlib.metadata.PackageNotFoundError: neither a checkout nor an installed package.
    """
    checkout = Path(__file__).resolve().parent.parent / "package.xml"
    if checkout.is_file():
        return read_package_xml_version(checkout)
    return importlib.metadata.version(PACKAGE)
