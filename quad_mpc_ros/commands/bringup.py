"""``quad-mpc bringup``: start the ROS node suite as separate processes, wait, stop them cleanly.

Example::

    quad-mpc bringup                              # plant + MPC in lockstep, until Ctrl-C
    quad-mpc bringup --duration 30 --record runs/flight.mcap
    quad-mpc bringup --tune --tune-out runs/tune_ros   # until the tuner finishes
    quad-mpc bringup --namespace uav1 --mode realtime

Each node runs as ``python -m quad_mpc_ros.nodes.<node>`` with the package's parameter files
(``config/plant.yaml``, ``config/mpc.yaml``, ``config/tuner.yaml``), then any extra files given
(``--plant-params`` ...), then the options' overrides. With ``--tune`` the tuner gets
``shutdown_on_finish: true`` and the plant ``max_steps`` = the tuner's ``episode_steps`` (so it
pauses between episodes); bring-up ends when the tuner does. ``--record`` adds the MCAP recorder
(started first, so it sees the whole flight).

Stopping (``--duration`` elapsed, SIGINT/SIGTERM to bring-up, or a node exiting): every node
gets SIGINT, then SIGTERM, then SIGKILL, each after ``--stop-timeout`` s. Nodes run in their own
sessions (a terminal's Ctrl-C reaches bring-up only, which forwards it once) and get SIGTERM if
bring-up dies. Exit code: 0 if every node ran until asked to stop (or the tuner finished) and
stopped cleanly with code 0; 1 otherwise (a node failed to start, crashed, or had to be killed).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence, TextIO

NODE_MODULES = {
    "plant": "quad_mpc_ros.nodes.plant_node",
    "mpc": "quad_mpc_ros.nodes.mpc_node",
    "tuner": "quad_mpc_ros.nodes.tuner_node",
    "recorder": "quad_mpc_ros.nodes.recorder_node",
}
NODE_NAMES = {
    "plant": "quad_plant", "mpc": "mpc_guidance", "tuner": "fala_tuner", "recorder": "mcap_recorder",
}


def register(subparsers) -> None:
    """Add the ``bringup`` subcommand."""
    p = subparsers.add_parser(
        "bringup",
        help="start the ROS nodes (plant, MPC, [tuner], [recorder]) as processes",
        description="Start plant_node and mpc_node (and tuner_node, recorder_node) as separate "
        "processes with the package's parameter files, wait, and stop them cleanly.",
    )
    p.add_argument("--tune", action="store_true", help="also run the FALA tuner; end when it finishes")
    p.add_argument("--record", metavar="FILE", help="record every topic into this MCAP file")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S wall-clock seconds")
    p.add_argument("--namespace", metavar="NS", default="", help="namespace for every node")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="plant time mode (default: config/plant.yaml's, lockstep)")
    p.add_argument("--weights", metavar="SPEC",
                   help="MPC weights: paper-learned, trial-and-error or a learned_weights.yaml")
    p.add_argument("--tune-out", metavar="DIR", help="tuner output directory (out_dir)")
    for node in ("plant", "mpc", "tuner"):
        p.add_argument(f"--{node}-params", metavar="FILE", action="append", default=[],
                       help=f"extra parameter file for the {node} node (repeatable)")
    p.add_argument("--stop-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait after each stop signal (default 5)")
    p.set_defaults(func=run)


# ---- processes --------------------------------------------------------------------------
def param_literal(value: Any) -> str:
    """A value as a ``-p name:=value`` literal (YAML: lists, bools, numbers, strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(param_literal(v) for v in value) + "]"
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return repr(value)


def node_argv(
    node: str,
    params_files: Sequence[str | os.PathLike] = (),
    overrides: Mapping[str, Any] | None = None,
    namespace: str = "",
) -> list[str]:
    """Command line of one node process: ``python -m <module> --ros-args ...``."""
    argv = [sys.executable, "-m", NODE_MODULES[node], "--ros-args"]
    if namespace:
        argv += ["-r", f"__ns:=/{namespace.strip('/')}"]
    for f in params_files:
        argv += ["--params-file", str(f)]
    for key, value in (overrides or {}).items():
        argv += ["-p", f"{key}:={param_literal(value)}"]
    return argv


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Child set-up: get SIGTERM when the parent dies (Linux), own session."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class NodeProc:
    """One started node process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen
    log: TextIO | None = None
    stop_requested: bool = False
    killed: bool = False

    @property
    def returncode(self) -> int | None:
        """Exit code, None while running (negative: killed by a signal)."""
        return self.proc.poll()


@dataclass
class NodeSuite:
    """Processes started together and stopped together (SIGINT -> SIGTERM -> SIGKILL)."""

    env: Mapping[str, str] | None = None
    log_dir: Path | None = None
    stop_timeout: float = 5.0
    nodes: list[NodeProc] = field(default_factory=list)

    def start(self, name: str, argv: list[str]) -> NodeProc:
        """Start ``argv`` as node ``name`` (output to ``log_dir/<name>.log`` or inherited)."""
        log = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log = open(self.log_dir / f"{name}.log", "w")
        proc = subprocess.Popen(
            argv, env=None if self.env is None else dict(self.env), stdin=subprocess.DEVNULL,
            stdout=log, stderr=subprocess.STDOUT if log is not None else None,
            start_new_session=True, preexec_fn=_die_with_parent if sys.platform == "linux" else None,
        )
        node = NodeProc(name, argv, proc, log)
        self.nodes.append(node)
        return node

    def exited(self) -> list[NodeProc]:
        """Nodes that have exited without being asked to."""
        return [n for n in self.nodes if n.returncode is not None and not n.stop_requested]

    def stop(self) -> dict[str, int]:
        """Stop every node (SIGINT, then SIGTERM, then SIGKILL); returns name -> exit code.

        The recorder goes last, once the nodes it records have exited, so that what they
        published last is in the log too.
        """
        producers = [n for n in self.nodes if n.name != "recorder"]
        self._stop_group(producers)
        self._stop_group([n for n in self.nodes if n.name == "recorder"])
        for n in self.nodes:
            if n.returncode is None:
                n.proc.wait()
            if n.log is not None:
                n.log.close()
        return {n.name: n.returncode for n in self.nodes}

    def _stop_group(self, nodes: list) -> None:
        """SIGINT, then SIGTERM, then SIGKILL to ``nodes``, each followed by stop_timeout s."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [n for n in nodes if n.returncode is None]
            if not running:
                break
            for n in running:
                n.stop_requested = True
                n.killed = n.killed or sig == signal.SIGKILL
                try:
                    n.proc.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + self.stop_timeout
            for n in running:
                try:
                    n.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass


class StopFlag:
    """SIGINT / SIGTERM handlers that set a flag (restored by :meth:`restore`)."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}

    def _handle(self, signum, frame) -> None:
        self.signal = signum

    def restore(self) -> None:
        """Put the previous handlers back."""
        for s, h in self._old.items():
            signal.signal(s, h)


# ---- configuration ------------------------------------------------------------------------
def config_files(node: str, extra: Sequence[str] = ()) -> list[str]:
    """The package's parameter file of ``node`` followed by ``extra`` files (checked to exist)."""
    from ..resources import config_path

    files = [str(config_path(f"{node}.yaml"))]
    for f in extra:
        if not Path(f).is_file():
            raise FileNotFoundError(f"parameter file not found: {f}")
        files.append(str(f))
    return files


def parameter_from_files(files: Sequence[str], node_name: str, name: str, default: Any) -> Any:
    """The value parameter ``name`` of ``node_name`` gets from ``files`` (later files win)."""
    import yaml

    value = default
    for f in files:
        with open(f) as fh:
            doc = yaml.safe_load(fh) or {}
        for key in ("/**", f"/**/{node_name}", node_name, f"/{node_name}"):
            section = doc.get(key)
            if isinstance(section, dict):
                params = section.get("ros__parameters") or {}
                if name in params:
                    value = params[name]
    return value


def child_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for node processes: ``AMENT_PREFIX_PATH`` covering this prefix, unbuffered."""
    from ..ros_env import ensure_ament_prefix_path

    env = dict(os.environ if base is None else base)
    ensure_ament_prefix_path(environ=env)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def suite_argvs(args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """(name, argv) of the nodes ``args`` asks for, in start order (recorder first)."""
    ns = args.namespace
    out: list[tuple[str, list[str]]] = []
    if args.record:
        import importlib.util

        if importlib.util.find_spec(NODE_MODULES["recorder"]) is None:
            raise ValueError("--record: recorder_node is not available in this installation")
        Path(args.record).parent.mkdir(parents=True, exist_ok=True)
        out.append(("recorder", node_argv("recorder", (), {"output": str(args.record)}, ns)))
    plant_files = config_files("plant", args.plant_params)
    mpc_files = config_files("mpc", args.mpc_params)
    plant_over: dict[str, Any] = {}
    sim_over: dict[str, Any] = {}
    if args.mode is not None:
        plant_over["mode"] = args.mode
    mode = args.mode or parameter_from_files(plant_files, NODE_NAMES["plant"], "mode", "lockstep")
    if mode == "realtime":
        sim_over["use_sim_time"] = False
    mpc_over = dict(sim_over)
    if args.weights:
        from ..core.weights import resolve_weights

        ws = resolve_weights(args.weights)
        mpc_over.update(q_weights=[float(v) for v in ws.q], r_weights=[float(v) for v in ws.r])
    tuner = None
    if args.tune:
        if mode != "lockstep":
            raise ValueError("--tune needs the plant in lockstep mode")
        tuner_files = config_files("tuner", args.tuner_params)
        tuner_over: dict[str, Any] = dict(sim_over, shutdown_on_finish=True)
        if args.tune_out:
            tuner_over["out_dir"] = str(args.tune_out)
        steps = parameter_from_files(tuner_files, NODE_NAMES["tuner"], "episode_steps", 150)
        plant_over["max_steps"] = int(steps)
        tuner = ("tuner", node_argv("tuner", tuner_files, tuner_over, ns))
    if mode == "lockstep":
        # the first steps wait for every odom subscriber started here: MPC, tuner, recorder
        plant_over["min_subscribers"] = 1 + bool(args.tune) + bool(args.record)
    out.append(("plant", node_argv("plant", plant_files, plant_over, ns)))
    out.append(("mpc", node_argv("mpc", mpc_files, mpc_over, ns)))
    if tuner is not None:
        out.append(tuner)
    return out


def run(args: argparse.Namespace) -> int:
    """Start the suite, wait for the end condition, stop everything; exit code (see module doc)."""
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be > 0, got {args.duration}")
    if not args.stop_timeout > 0:
        raise ValueError(f"--stop-timeout must be > 0, got {args.stop_timeout}")
    argvs = suite_argvs(args)
    suite = NodeSuite(env=child_env(), stop_timeout=args.stop_timeout)
    flag = StopFlag()
    reason = "stopped"
    failed: list[str] = []
    try:
        for name, argv in argvs:
            suite.start(name, argv)
        print(f"bringup: started {', '.join(n.name for n in suite.nodes)}"
              + (f" in namespace /{args.namespace.strip('/')}" if args.namespace else ""),
              file=sys.stderr, flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while True:
            if flag.signal is not None:
                reason = f"signal {signal.Signals(flag.signal).name}"
                break
            if deadline is not None and time.monotonic() >= deadline:
                reason = f"duration {args.duration} s elapsed"
                break
            gone = suite.exited()
            if gone:
                for n in gone:
                    if not (n.name == "tuner" and n.returncode == 0):
                        failed.append(f"{n.name} exited with code {n.returncode}")
                reason = "; ".join(failed) if failed else "tuner finished"
                break
            time.sleep(0.05)
    finally:
        codes = suite.stop()
        flag.restore()
    bad = [f"{n.name} ({'killed' if n.killed else f'exit {codes[n.name]}'})"
           for n in suite.nodes if codes[n.name] != 0 or n.killed]
    print(f"bringup: {reason}; exit codes: "
          + ", ".join(f"{k} {v}" for k, v in codes.items()), file=sys.stderr, flush=True)
    if failed or bad:
        print(f"bringup: failed: {', '.join(failed + bad)}", file=sys.stderr, flush=True)
        return 1
    return 0
