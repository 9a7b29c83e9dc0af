# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""launch/quad_mpc.launch.py passes the same nodes, parameters and remaps as ``quad-mpc bringup``.

The ROS ``launch`` / ``launch_ros`` packages are not on PyPI (``pip download launch`` finds an
unrelated 0.1.3 package, ``launch_ros`` nothing), so the launch file runs against a small stub
of the API it uses: LaunchDescription, DeclareLaunchArgument, OpaqueFunction, Shutdown,
LaunchConfiguration(...).perform(context), launch_ros.actions.Node. Bring-up's side is the
command line of each node process it would start.
"""
from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest
import yaml

from quad_mpc_ros.cli import build_parser
from quad_mpc_ros.commands import bringup
from quad_mpc_ros.suite import param_literal
from quad_mpc_ros.suite_plan import plan_suite

REPO = Path(__file__).resolve().parent.parent


class _Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file module, imported against the stub API."""
    mods = {n: types.ModuleType(n) for n in
            ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions")}
    mods["launch"].LaunchDescription = type("LaunchDescription", (_Action,), {})
    for name in ("DeclareLaunchArgument", "OpaqueFunction", "Shutdown"):
        setattr(mods["launch.actions"], name, type(name, (_Action,), {}))
    mods["launch.substitutions"].LaunchConfiguration = _LaunchConfiguration
    mods["launch_ros.actions"].Node = type("Node", (_Action,), {})
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    path = REPO / "launch" / "quad_mpc.launch.py"
    spec = importlib.util.spec_from_file_location("quad_mpc_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch(module, arguments: dict) -> list:
    """The Node actions ``ros2 launch ... name:=value`` would start."""
    desc = module.generate_launch_description()
    entities = desc.args[0]
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities
                if type(e).__name__ == "DeclareLaunchArgument"}
    assert set(arguments) <= set(declared), set(arguments) - set(declared)
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    return opaque.kwargs["function"](context)


def _from_argv(argv: list[str]) -> dict:
    """(executable, namespace, files, overrides, remaps) of one bring-up node command line."""
    exe = argv[2].rsplit(".", 1)[1]
    ns, files, over, remaps = "", [], {}, []
    rest = argv[argv.index("--ros-args") + 1:]
    for flag, value in zip(rest[::2], rest[1::2], strict=True):
        key, _, val = value.partition(":=")
        if flag == "--params-file":
            files.append(value)
        elif flag == "-p":
            over[key] = yaml.safe_load(val)
        elif key == "__ns":
            ns = val
        else:
            remaps.append((key, val))
    return {"exe": exe, "ns": ns, "files": files, "over": over, "remaps": remaps}


def _from_node(node) -> dict:
    kw = node.kwargs
    files = [p for p in kw["parameters"] if isinstance(p, str)]
    over = {}
    for p in kw["parameters"]:
        if isinstance(p, dict):  # as the -p literal would be read back
            over.update({k: yaml.safe_load(param_literal(v)) for k, v in p.items()})
    return {"exe": kw["executable"], "ns": kw["namespace"], "files": files, "over": over,
            "remaps": [tuple(r) for r in kw["remappings"]]}


CASES = [
    ([], {}),
    (["--namespace", "uav1", "--tune", "--tune-out", "runs/t1", "--resume", "--record", "runs/f.mcap",
      "--weights", "trial-and-error"],
     {"namespace": "uav1", "tune": "true", "tune_out": "runs/t1", "resume": "true",
      "record": "runs/f.mcap", "weights": "trial-and-error"}),
    (["--mode", "realtime", "--namespace", "fleet/uav2"], {"mode": "realtime", "namespace": "fleet/uav2"}),
    (["--tune", "--vehicles", "3", "--namespace", "fleet", "--record", "f.mcap"],
     {"tune": "true", "vehicles": "3", "namespace": "fleet", "record": "f.mcap"}),
]


@pytest.mark.parametrize("cli, arguments", CASES)
def test_launch_starts_what_bringup_starts(launch_file, cli, arguments):
    args = build_parser().parse_args(["bringup"] + cli)
    want = [_from_argv(n.argv()) for n in plan_suite(bringup.options(args))]
    got = [_from_node(n) for n in _launch(launch_file, arguments)]
    assert got == want


def test_launch_mirrors_the_contract_parameters(launch_file, tmp_path):
    extra = tmp_path / "tuner.yaml"
    extra.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {"episode_steps": 42}}}))
    nodes = {n.kwargs["executable"]: n for n in _launch(launch_file, {
        "namespace": "uav1", "tune": "true", "record": "f.mcap", "tuner_params": str(extra)})}
    assert set(nodes) == {"recorder_node", "plant_node", "mpc_node", "tuner_node"}
    for n in nodes.values():  # every node of the vehicle on the vehicle's own clock
        assert n.kwargs["namespace"] == "/uav1"
        assert n.kwargs["remappings"] == [("/clock", "/uav1/clock")]
    plant = _from_node(nodes["plant_node"])["over"]
    assert plant["max_steps"] == 42 and plant["min_subscribers"] == 3  # MPC, tuner, recorder
    tuner = nodes["tuner_node"]
    assert _from_node(tuner)["over"]["shutdown_on_finish"] is True
    assert type(tuner.kwargs["on_exit"]).__name__ == "Shutdown"  # ends with the tuner
    assert _from_node(tuner)["files"][-1] == str(extra)


def test_plan_rejects_inconsistent_options():
    from quad_mpc_ros.core.errors import ConfigError
    from quad_mpc_ros.suite_plan import BringupOptions

    with pytest.raises(ConfigError, match="needs --tune"):
        plan_suite(BringupOptions(resume=True))
    with pytest.raises(ConfigError, match="lockstep"):
        plan_suite(BringupOptions(tune=True, mode="realtime"))
