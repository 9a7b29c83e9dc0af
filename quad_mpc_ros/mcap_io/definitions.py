# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Full concatenated message definitions (rosbag2 / MCAP ``ros2msg`` schema text).

An MCAP schema for a ROS 2 type carries the type's own ``.msg`` text followed by the text of
every type it depends on, each after a separator line of 80 ``=`` and a ``MSG: pkg/Type`` line,
depth first, dependencies of one file in sorted order, each type once — the layout rosbag2's
MCAP storage plugin writes, which ``ros2 bag``, Foxglove, ``mcap_ros2`` and ``rosbags`` parse.
When a type has no ``.msg`` file (e.g. a service's generated request/event types) the ``.idl``
files are used instead (encoding ``ros2idl``, sections headed ``IDL: pkg/msg/Type``).

The interface files are found through the ament index, i.e. ``<prefix>/share/<pkg>/msg/``;
:func:`quad_mpc_ros.ros_env.ensure_ament_prefix_path` makes a virtualenv's prefix visible.
No rclpy import here.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from ..ros_env import ensure_ament_prefix_path
from .errors import DefinitionNotFoundError, TypeNameError

SEPARATOR = "=" * 80 + "\n"
ENCODING_MSG = "ros2msg"
ENCODING_IDL = "ros2idl"
ENCODING_NONE = ""

PRIMITIVE_TYPES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)

_TYPE_NAME_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")
_IDL_INCLUDE_RE = re.compile(r'^#include\s+[<"]([A-Za-z0-9_/]+)\.idl[>"]', re.MULTILINE)


@dataclass(frozen=True)
class Definition:
    """Schema payload for one type: ``encoding`` is ``ros2msg``, ``ros2idl`` or ``""`` (none)."""

    type_name: str
    encoding: str
    text: str


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``"pkg/msg/Type"`` or ``"pkg/Type"`` -> ``("pkg", "msg", "Type")``.

    Raises TypeNameError (a ValueError) for anything else.
    """
    match = _TYPE_NAME_RE.match(type_name or "")
    if not match:
        raise TypeNameError(f"type_name: not a ROS interface type name: {type_name!r}")
    package, kind, name = match.groups()
    return package, kind or "msg", name


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types named in ``.msg`` ``text``, as sorted unique ``pkg/Type``.

    A type without a package refers to ``package`` (the file's own). Constants and comments
    name only primitive types, so they add nothing. Raises TypeNameError for a malformed
    ``pkg/Type`` field type.
    """
    deps: set[str] = set()
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        token = token.split("[", 1)[0].split("<=", 1)[0]
        if not token or token in PRIMITIVE_TYPES:
            continue
        if "/" in token:
            pkg, _kind, name = split_type_name(token)
            deps.add(f"{pkg}/{name}")
        else:
            deps.add(f"{package}/{token}")
    return sorted(deps)


def idl_dependencies(text: str) -> list[str]:
    """Types ``#include``-d by ``.idl`` ``text``, as sorted unique ``pkg/msg/Type``; raises
    nothing."""
    return sorted(set(_IDL_INCLUDE_RE.findall(text)))


class DefinitionCache:
    """Looks interface files up once and builds full definitions for types.

    ``share_dirs`` maps a package name to its share directory; by default packages are found
    through the ament index (with ``sys.prefix`` added when it holds one). The constructor
    raises nothing; lookups raise DefinitionNotFoundError / TypeNameError as documented.
    """

    def __init__(self, share_dirs: dict[str, Path] | None = None) -> None:
        self._share_dirs: dict[str, Path] = dict(share_dirs or {})
        self._use_ament = share_dirs is None
        self._texts: dict[tuple[str, str], str] = {}
        self._full: dict[str, Definition] = {}

    def share_dir(self, package: str) -> Path:
        """Share directory of ``package``; raises DefinitionNotFoundError (a LookupError) if it
        is not installed."""
        if package in self._share_dirs:
            return self._share_dirs[package]
        if not self._use_ament:
            raise DefinitionNotFoundError(f"package {package!r} not known")
        ensure_ament_prefix_path()
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            path = Path(get_package_share_directory(package))
        except (PackageNotFoundError, OSError) as exc:  # OSError: no AMENT_PREFIX_PATH at all
            raise DefinitionNotFoundError(f"package {package!r} not found: {exc}") from None
        self._share_dirs[package] = path
        return path

    def _read(self, package: str, kind: str, name: str, ext: str) -> str:
        key = (f"{package}/{kind}/{name}", ext)
        if key not in self._texts:
            path = self.share_dir(package) / kind / f"{name}{ext}"
            if not path.is_file():
                raise DefinitionNotFoundError(f"no {ext} file for {package}/{kind}/{name}: {path}")
            self._texts[key] = path.read_text(encoding="utf-8")
        return self._texts[key]

    def _full_msg(self, type_name: str) -> str:
        seen: set[str] = set()

        def append(ref: str, depth: int) -> str:
            if depth <= 0:
                raise TypeNameError(f"type_name: dependency recursion too deep in {type_name!r}")
            package, kind, name = split_type_name(ref)
            text = self._read(package, kind, name, ".msg")
            out = text
            for dep in msg_dependencies(text, package):
                if dep not in seen:
                    seen.add(dep)
                    out += "\n" + SEPARATOR + f"MSG: {dep}\n" + append(dep, depth - 1)
            return out

        return append(type_name, 50)

    def _full_idl(self, type_name: str) -> str:
        package, kind, name = split_type_name(type_name)
        root = f"{package}/{kind}/{name}"
        seen: set[str] = {root}

        def append(ref: str, depth: int) -> str:
            if depth <= 0:
                raise TypeNameError(f"type_name: dependency recursion too deep in {type_name!r}")
            pkg, knd, nm = split_type_name(ref)
            text = self._read(pkg, knd, nm, ".idl")
            out = text
            for dep in idl_dependencies(text):
                if dep not in seen:
                    seen.add(dep)
                    out += "\n" + SEPARATOR + f"IDL: {dep}\n" + append(dep, depth - 1)
            return out

        return SEPARATOR + f"IDL: {root}\n" + append(root, 50)

    def definition(self, type_name: str) -> Definition:
        """Full definition of ``type_name`` (``pkg/msg/Type``): ``.msg`` first, else ``.idl``.

        Raises DefinitionNotFoundError (a LookupError) when neither is installed, TypeNameError
        (a ValueError) for a malformed name or a dependency chain deeper than 50 types.
        """
        if type_name not in self._full:
            split_type_name(type_name)
            try:
                found = Definition(type_name, ENCODING_MSG, self._full_msg(type_name))
            except DefinitionNotFoundError:
                found = Definition(type_name, ENCODING_IDL, self._full_idl(type_name))
            self._full[type_name] = found
        return self._full[type_name]

    def definition_or_empty(self, type_name: str) -> Definition:
        """Like :meth:`definition`, but an empty definition (encoding ``""``) if none exists
        or the name is malformed; raises nothing of its own (OSError on an unreadable file)."""
        try:
            return self.definition(type_name)
        except (DefinitionNotFoundError, TypeNameError):
            return Definition(type_name, ENCODING_NONE, "")

    def type_hash(self, type_name: str) -> str | None:
        """RIHS01 hash of ``type_name`` from the installed ``<share>/<pkg>/<kind>/<Type>.json``.

        ``None`` if no type description file is installed (older distributions). Raises
        TypeNameError for a malformed name, ValueError (json) for a corrupt description file.
        """
        package, kind, name = split_type_name(type_name)
        try:
            path = self.share_dir(package) / kind / f"{name}.json"
        except DefinitionNotFoundError:
            return None
        if not path.is_file():
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
        wanted = f"{package}/{kind}/{name}"
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == wanted:
                return entry.get("hash_string")
        return None


def full_definition(type_name: str, cache: DefinitionCache | None = None) -> Definition:
    """Full concatenated definition of ``type_name`` (see :class:`DefinitionCache`).

    Raises DefinitionNotFoundError or TypeNameError as :meth:`DefinitionCache.definition`.
    """
    return (cache or DefinitionCache()).definition(type_name)
