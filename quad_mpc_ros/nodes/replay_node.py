"""``mcap_replay`` node (executable ``replay_node``): republish an MCAP log on its topics.

Reads a rosbag2-style MCAP file (:mod:`mcap_io.reader`) and publishes each message's raw
CDR bytes unchanged on its topic, in log-time order, with the recorded inter-message timing
divided by ``rate`` (2.0 = twice as fast). Publishers offer the recorded QoS (reliable /
transient-local only if every recorded publisher offered it). Downstream nodes cannot tell a
replayed ``odom`` from a live one, so e.g. the MPC runs on a log with no simulator.

Parameters (``--ros-args -p name:=value`` or a parameter file), with command-line shorthands:
  input (string, required; or the first plain argument ``replay_node LOG.mcap``)
  rate (double, 1.0; ``--rate``) — > 0
  loop (bool, false; ``--loop``) — start over at the end, until stopped
  topics (string[], all; ``--topics A B``), exclude (string[], ``[/rosout, /parameter_events]``;
      ``--exclude``) — exact names or ``fnmatch`` patterns
  remap (string[] of ``old:=new``; ``--remap old:=new``) — publish ``old`` on ``new``
      (``--ros-args -r old:=new`` works as well)
  publish_clock (bool, false; ``--clock``), clock_rate (Hz, 100.0) — publish the log's time
      (receive time) on ``/clock``, like ``ros2 bag play --clock``; a recorded ``/clock`` topic
      is then not replayed. Without it a recorded ``/clock`` is replayed like any topic, which
      is what nodes running with ``use_sim_time`` on a lockstep log want.
  qos_depth (int, 100) — keep-last depth of the publishers
  wait_for_subscribers (int, 1), wait_timeout (s, 10.0) — before starting, wait until every
      replayed topic has that many matched subscribers, so nothing is published before its
      subscribers have connected (gives up after the timeout, with a warning, and replays);
      0 turns the wait off
  allow_truncated (bool, false) — replay the complete chunks of a file cut short by a crash
  exit_when_done (bool, true) — exit (code 0) after the last message (when not looping)

A missing, truncated or non-MCAP input is reported in one error line and exit code 1.
"""
from __future__ import annotations

import argparse
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..mcap_io.qos import adapt_request_to_offers, parse_qos_yaml
from ..mcap_io.reader import LogMessage, LogReader, McapLogError, TruncatedLogError, message_class
from .recorder_node import matches

NODE_NAME = "mcap_replay"
CLOCK_TOPIC = "/clock"
DEFAULT_EXCLUDE = ["/rosout", "/parameter_events"]


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``["old:=new", ...]`` -> ``{"/old": "/new"}`` (names made absolute).

    ValueError naming ``remap`` for an item without ``:=`` or with an empty side.
    """
    out: dict[str, str] = {}
    for item in items:
        old, sep, new = str(item).partition(":=")
        old, new = old.strip(), new.strip()
        if not sep or not old or not new:
            raise ValueError(f"remap: expected 'old:=new', got {item!r}")
        out["/" + old.lstrip("/")] = "/" + new.lstrip("/")
    return out


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``argv`` -> (plain arguments, program name + ``--ros-args ... [--]`` sections).

    Done by hand rather than with ``rclpy.utilities.remove_ros_args``, which would also
    swallow a plain ``old:=new`` (the deprecated remap syntax) meant for ``--remap``.
    """
    plain: list[str] = []
    ros: list[str] = list(argv[:1])
    in_ros = False
    for token in argv[1:]:
        if token == "--ros-args":
            in_ros = True
            ros.append(token)
        elif in_ros and token == "--":
            in_ros = False
            ros.append(token)
        elif in_ros:
            ros.append(token)
        else:
            plain.append(token)
    return plain, ros


def cli_overrides(argv: Sequence[str]) -> list[Parameter]:
    """Parameters given by the plain (non-ROS) arguments: ``LOG.mcap --rate R --loop ...``.

    ``argv`` excludes the program name. argparse errors exit with code 2.
    """
    parser = argparse.ArgumentParser(prog="replay_node", description="Replay an MCAP log into ROS.")
    parser.add_argument("input", nargs="?", help="MCAP file to replay")
    parser.add_argument("--rate", type=float, help="playback speed factor (> 0)")
    parser.add_argument("--loop", action="store_true", default=None, help="repeat until stopped")
    parser.add_argument("--topics", nargs="+", help="only these topics")
    parser.add_argument("--exclude", nargs="+", help="not these topics")
    parser.add_argument("--remap", action="append", metavar="OLD:=NEW", help="publish OLD on NEW")
    parser.add_argument("--clock", action="store_true", default=None, help="publish /clock from the log")
    parser.add_argument("--allow-truncated", action="store_true", default=None)
    ns = parser.parse_args(list(argv))
    values: dict[str, Any] = {
        "input": ns.input, "rate": ns.rate, "loop": ns.loop, "topics": ns.topics,
        "exclude": ns.exclude, "remap": ns.remap, "publish_clock": ns.clock,
        "allow_truncated": ns.allow_truncated,
    }
    return [Parameter(k, value=v) for k, v in values.items() if v is not None]


@dataclass(frozen=True)
class ReplaySettings:
    """Validated replay parameters (see module docstring); times in s, rates in Hz."""

    input: str
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    exclude: tuple[str, ...] = tuple(DEFAULT_EXCLUDE)
    remap: dict[str, str] = field(default_factory=dict)
    publish_clock: bool = False
    clock_rate: float = 100.0
    qos_depth: int = 100
    wait_for_subscribers: int = 1
    wait_timeout: float = 10.0
    allow_truncated: bool = False
    exit_when_done: bool = True

    def __post_init__(self) -> None:
        if not self.input:
            raise ValueError("input: no MCAP file given (replay_node LOG.mcap, or -p input:=LOG.mcap)")
        if not self.rate > 0.0:
            raise ValueError(f"rate: must be > 0, got {self.rate}")
        if not self.clock_rate > 0.0:
            raise ValueError(f"clock_rate: must be > 0 Hz, got {self.clock_rate}")
        if self.qos_depth <= 0:
            raise ValueError(f"qos_depth: must be > 0, got {self.qos_depth}")
        if self.wait_for_subscribers < 0:
            raise ValueError(f"wait_for_subscribers: must be >= 0, got {self.wait_for_subscribers}")


class ReplayNode(Node):
    """Publishes a log's messages from a worker thread; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.settings = self._read_parameters()
        s = self.settings
        self._reader = LogReader(s.input, allow_truncated=s.allow_truncated)
        self._pubs: dict[str, Any] = {}
        self._clock_pub = None
        self._select_topics()
        self._stop = threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self.published = 0
        self._thread = threading.Thread(target=self._run, name="mcap_replay", daemon=True)
        duration = (self._reader.end_time - self._reader.start_time) / 1e9
        self.get_logger().info(
            f"replaying {s.input}: {self._count} messages on {len(self._pubs)} topics, "
            f"{duration:.2f} s at rate {s.rate:g}{' (loop)' if s.loop else ''}"
            f"{', publishing /clock' if s.publish_clock else ''}"
        )

    # -- set-up -------------------------------------------------------------------------
    def _read_parameters(self) -> ReplaySettings:
        specs: dict[str, Any] = {
            "input": "",
            "rate": 1.0,
            "loop": False,
            "topics": Parameter.Type.STRING_ARRAY,
            "exclude": list(DEFAULT_EXCLUDE),
            "remap": Parameter.Type.STRING_ARRAY,
            "publish_clock": False,
            "clock_rate": 100.0,
            "qos_depth": 100,
            "wait_for_subscribers": 1,
            "wait_timeout": 10.0,
            "allow_truncated": False,
            "exit_when_done": True,
        }
        v: dict[str, Any] = {}
        for name, default in specs.items():
            descriptor = ParameterDescriptor(dynamic_typing=isinstance(default, float))
            value = self.declare_parameter(name, default, descriptor).value
            v[name] = [] if value is None else value
        try:
            return ReplaySettings(
                input=str(v["input"]),
                rate=float(v["rate"]),
                loop=bool(v["loop"]),
                topics=tuple(self._absolute(t) for t in v["topics"]),
                exclude=tuple(self._absolute(t) for t in v["exclude"]),
                remap=parse_remaps(v["remap"]),
                publish_clock=bool(v["publish_clock"]),
                clock_rate=float(v["clock_rate"]),
                qos_depth=int(v["qos_depth"]),
                wait_for_subscribers=int(v["wait_for_subscribers"]),
                wait_timeout=float(v["wait_timeout"]),
                allow_truncated=bool(v["allow_truncated"]),
                exit_when_done=bool(v["exit_when_done"]),
            )
        except (TypeError,) as exc:
            raise ValueError(f"bad parameter: {exc}") from None

    @staticmethod
    def _absolute(name: str) -> str:
        return "/" + str(name).lstrip("/")

    def _select_topics(self) -> None:
        s = self.settings
        self._count = 0
        for topic, info in self._reader.topics.items():
            if s.topics and not matches(topic, list(s.topics)):
                continue
            if matches(topic, list(s.exclude)):
                continue
            if s.publish_clock and topic == CLOCK_TOPIC:
                self.get_logger().info("not replaying the recorded /clock: publishing the log time")
                continue
            try:
                msg_type = message_class(info.type_name)
            except McapLogError as exc:
                self.get_logger().warning(f"skipping {topic}: {exc}")
                continue
            reliability, durability = adapt_request_to_offers(parse_qos_yaml(info.qos_profiles_yaml))
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=s.qos_depth,
                reliability=ReliabilityPolicy(reliability),
                durability=DurabilityPolicy(durability),
            )
            target = s.remap.get(topic, topic)
            self._pubs[topic] = self.create_publisher(msg_type, target, qos)
            self._count += info.message_count
            if target != topic:
                self.get_logger().info(f"remapping {topic} -> {target}")
        if not self._pubs:
            self.get_logger().warning(
                f"nothing to replay: no recorded topic of {sorted(self._reader.topics)} is selected"
            )
        if s.publish_clock:
            from rosgraph_msgs.msg import Clock

            self._clock_type = Clock
            self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, 10)

    # -- playback -----------------------------------------------------------------------
    def start(self) -> None:
        """Start publishing (worker thread)."""
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Ask the worker to stop and wait for it."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _run(self) -> None:
        try:
            self._wait_for_subscribers()
            while not self._stop.is_set():
                self._play_once()
                if not self.settings.loop:
                    break
            self._flush_reliable()
            if not self._stop.is_set():
                self.get_logger().info(f"replay finished: {self.published} messages published")
        except Exception as exc:  # noqa: BLE001 - report in one line, no thread traceback
            if self._stop.is_set() or not self.context.ok():
                return  # shutting down: publishing on a closed context fails, that is fine
            get_logger(NODE_NAME).error(f"replay stopped: {exc}")
            self.exit_code = 1
        finally:
            self.done.set()

    def _wait_for_subscribers(self) -> None:
        need = self.settings.wait_for_subscribers
        if need <= 0 or not self._pubs:
            return
        deadline = time.monotonic() + self.settings.wait_timeout
        while not self._stop.is_set():
            missing = [t for t, p in self._pubs.items() if p.get_subscription_count() < need]
            if not missing:
                return
            if time.monotonic() >= deadline:
                self.get_logger().warning(
                    f"starting without {need} subscriber(s) on {missing} after "
                    f"{self.settings.wait_timeout:g} s"
                )
                return
            self._stop.wait(0.02)

    def _play_once(self) -> None:
        rate = self.settings.rate
        wall0 = time.monotonic()
        log0: int | None = None
        for msg in self._reader.messages(topics=list(self._pubs), log_time_order=True):
            if log0 is None:
                log0 = msg.log_time
            target = wall0 + (msg.log_time - log0) / 1e9 / rate
            if not self._sleep_until(target, wall0, log0):
                return
            self._publish(msg)

    def _sleep_until(self, target: float, wall0: float, log0: int) -> bool:
        """Wait for monotonic time ``target`` (publishing /clock meanwhile); False if stopped."""
        period = 1.0 / self.settings.clock_rate
        while True:
            if self._stop.is_set():
                return False
            now = time.monotonic()
            if now >= target:
                return True
            if self._clock_pub is not None:
                self._publish_clock(log0 + int((now - wall0) * self.settings.rate * 1e9))
                self._stop.wait(min(period, target - now))
            else:
                self._stop.wait(target - now)

    def _publish(self, msg: LogMessage) -> None:
        if self._clock_pub is not None:
            self._publish_clock(msg.log_time)
        self._pubs[msg.topic].publish(msg.data)
        self.published += 1

    def _publish_clock(self, ns: int) -> None:
        clock = self._clock_type()
        clock.clock.sec, clock.clock.nanosec = divmod(int(ns), 1_000_000_000)
        self._clock_pub.publish(clock)

    def _flush_reliable(self) -> None:
        """Give reliable subscribers the chance to acknowledge the last messages."""
        for pub in self._pubs.values():
            reliable = pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            if reliable and pub.get_subscription_count() > 0:
                pub.wait_for_all_acked(Duration(seconds=2.0))


def main(args: list[str] | None = None) -> int:
    """Replay until the end of the log (or, looping, until SIGINT / SIGTERM); exit code."""
    from .cli_help import exit_on_help, usage_from_doc

    exit_on_help(args, usage_from_doc("replay_node", __doc__, " [LOG.mcap] [--rate R] [--loop] [--clock]"))
    plain, ros_argv = split_ros_args(list(sys.argv if args is None else args))
    try:
        overrides = cli_overrides(plain)
    except SystemExit as exc:  # argparse usage error or --help
        return int(exc.code or 0)
    rclpy.init(args=ros_argv)
    node = None
    code = 0
    try:
        node = ReplayNode(parameter_overrides=overrides)
        node.start()
        while rclpy.ok() and not (node.done.is_set() and node.settings.exit_when_done):
            rclpy.spin_once(node, timeout_sec=0.1)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except TruncatedLogError as exc:
        get_logger(NODE_NAME).error(f"cannot replay: {exc} (or replay them: -p allow_truncated:=true)")
        code = 1
    except (McapLogError, ValueError, OSError, ParameterException) as exc:
        get_logger(NODE_NAME).error(f"cannot replay: {exc}")
        code = 1
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
