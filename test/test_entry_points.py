# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Entry points (quad_mpc_ros/entry_points.py): the library import has no side effect, the
programs set single-threaded BLAS explicitly, before numpy, and the package's Fast DDS profile."""
from __future__ import annotations

import ast
import importlib
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from quad_mpc_ros import entry_points

ROOT = Path(__file__).resolve().parents[1]


def _console_scripts() -> dict[str, str]:
    """name -> "module:function" of setup.py's console_scripts (parsed, not executed)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict) and any(
                isinstance(k, ast.Constant) and k.value == "console_scripts" for k in node.keys):
            specs = ast.literal_eval(node.values[0])
            return dict(tuple(s.replace(" ", "").split("=")) for s in specs)
    raise AssertionError("no console_scripts in setup.py")


def _python(code: str, **env: str) -> str:
    unset = (entry_points.BLAS_THREADS_VARIABLE, *entry_points.FASTDDS_PROFILE_VARIABLES)
    base = {k: v for k, v in os.environ.items() if k not in unset}
    base["PYTHONPATH"] = os.pathsep.join([str(ROOT), base.get("PYTHONPATH", "")])
    res = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True,
                         text=True, timeout=120, check=True)
    return res.stdout.strip()


def test_importing_the_library_leaves_the_environment_alone():
    unset_names = (entry_points.BLAS_THREADS_VARIABLE, *entry_points.FASTDDS_PROFILE_VARIABLES)
    code = ("import os; import quad_mpc_ros, quad_mpc_ros.core.control.mpc, quad_mpc_ros.suite; "
            f"print(*(os.environ.get(v, 'unset') for v in {unset_names!r}))")
    assert _python(code) == " ".join(["unset"] * len(unset_names))


def test_single_thread_blas_is_a_default_the_user_can_override():
    env: dict[str, str] = {}
    assert entry_points.single_thread_blas(env) is env
    assert env == {"OPENBLAS_NUM_THREADS": "1"}
    env = {"OPENBLAS_NUM_THREADS": "4"}
    entry_points.single_thread_blas(env)
    assert env == {"OPENBLAS_NUM_THREADS": "4"}


def test_fastdds_profile_is_the_shipped_file_unless_the_user_names_one():
    env: dict[str, str] = {}
    assert entry_points.default_fastdds_profile(env) is env
    assert set(env) == set(entry_points.FASTDDS_PROFILE_VARIABLES)
    path = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert path.name == entry_points.FASTDDS_PROFILE_FILE and path.is_file()
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(path)
    for name in entry_points.FASTDDS_PROFILE_VARIABLES:  # either one set: the user's choice stands
        mine = {name: "/etc/my_profile.xml"}
        assert entry_points.default_fastdds_profile(dict(mine)) == mine


def test_shipped_fastdds_profile_keeps_service_answers_for_new_clients():
    ns = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(ROOT / "config" / entry_points.FASTDDS_PROFILE_FILE).getroot()
    service = root.find("p:data_writer[@profile_name='service']", ns)
    assert service is not None, "rmw_fastrtps reads the service servers' writer QoS from 'service'"
    blocking = service.find("p:qos/p:reliability/p:max_blocking_time", ns)
    assert int(blocking.find("p:sec", ns).text) >= 5  # the default, 0.1 s, dropped answers
    participant = root.find("p:participant", ns)
    assert participant.get("is_default_profile") == "true"


def test_child_env_of_bring_up_carries_the_profile():
    from quad_mpc_ros.suite import child_env

    base = {k: v for k, v in os.environ.items() if k not in entry_points.FASTDDS_PROFILE_VARIABLES}
    env = child_env(base)
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).name == entry_points.FASTDDS_PROFILE_FILE
    mine = child_env({**base, "FASTRTPS_DEFAULT_PROFILES_FILE": "/x.xml"})
    assert mine["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/x.xml"


def test_an_entry_point_sets_blas_before_numpy_is_loaded():
    # the quad-mpc entry point with --help: exits through argparse after the set-up
    code = ("import os, sys; sys.argv = ['quad-mpc', '--help']\n"
            "from quad_mpc_ros import entry_points\n"
            "before = 'numpy' in sys.modules\n"
            "try:\n    entry_points.quad_mpc()\nexcept SystemExit:\n    pass\n"
            "print(before, os.environ['OPENBLAS_NUM_THREADS'])")
    # numpy not loaded by the entry point's own import: the variable is set before it
    assert _python(code).splitlines()[-1] == "False 1"
    assert _python(code, OPENBLAS_NUM_THREADS="2").splitlines()[-1] == "False 2"


def test_every_console_script_goes_through_an_entry_point_to_a_main():
    scripts = _console_scripts()
    assert set(scripts) == {"quad-mpc", "plant_node", "mpc_node", "tuner_node", "recorder_node",
                            "replay_node", "mavlink_bridge", "px4_bridge"}
    source = (ROOT / "quad_mpc_ros" / "entry_points.py").read_text()
    for name, target in scripts.items():
        module, _, function = target.partition(":")
        assert module == "quad_mpc_ros.entry_points", name
        assert callable(getattr(entry_points, function)), name
        wrapped = "quad_mpc_ros.cli" if name == "quad-mpc" else f"quad_mpc_ros.nodes.{name}"
        assert f'_run("{wrapped}")' in source, name
        assert callable(importlib.import_module(wrapped).main), name
