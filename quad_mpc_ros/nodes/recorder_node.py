"""``mcap_recorder`` node (executable ``recorder_node``): every topic, raw, into one MCAP file.

Discovers topics every ``discovery_period`` seconds (``get_topic_names_and_types``) and
subscribes raw (``raw=True``: the CDR bytes are stored as received, never deserialised) to each
topic that has a publisher, is selected by ``topics`` (empty: all) and not by ``exclude``. The
subscription's reliability and durability are matched to the publishers'
(``get_publishers_info_by_topic``; rosbag2's rule, :func:`mcap_io.qos.adapt_request_to_offers`),
so best-effort publishers are heard and latched (transient-local) messages are received; if a
later publisher needs a weaker QoS the topic is re-subscribed.

Each message is written with log time = receive time (``received_timestamp`` of the message
info, wall clock ns) and publish time = the publisher's ``source_timestamp`` (the receive time
where the middleware gives none). File layout and crash safety: :mod:`mcap_io.writer`.
SIGINT / SIGTERM close the file cleanly (summary, statistics); after SIGKILL,
``quad-mpc mcap recover`` salvages everything up to the last closed chunk (at most
``chunk_interval`` seconds are lost).

Parameters (all read once at start):
  output (string, ``runs/<YYYYmmdd-HHMMSS>.mcap`` relative to the working directory)
  topics (string[], all), exclude (string[], none): exact names or ``fnmatch`` patterns
      (``/fala/*``); relative names are resolved in the node's namespace
  include_hidden (bool, false): also record hidden topics (a ``_`` name token)
  discovery_period (s, 0.5)
  settle_time (s, 1.0; 0 = off): at start, subscribe to nothing until the publishers seen in
      the graph have not changed for this long (at most 5x), so that a recorder started next to
      running nodes subscribes to all of their topics at once; a lockstep plant holding step 0
      for it (``min_subscribers``) then loses no topic's first messages (README recipe)
  qos_depth (int, 1000): keep-last depth of the subscriptions, i.e. the burst they buffer
  chunk_size (bytes, 1048576), chunk_interval (s, 1.0): chunk bounds (see mcap_io.writer)
  compression (zstd | lz4 | none, zstd), fsync (bool, false)
  status_period (s, 10.0; 0 = off): period of the progress log line
"""
from __future__ import annotations

import fnmatch
import functools
import os
import signal
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from ..mcap_io.qos import adapt_request_to_offers, profile_to_dict
from ..mcap_io.reader import message_class
from ..mcap_io.writer import McapLogWriter, WriterOptions
from ..ros_env import ensure_ament_prefix_path

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SPIN_SLICE_S = 0.1  # s: longest delay between a stop signal and finishing the file
NODE_NAME = "mcap_recorder"
DRAIN_LIMIT = 256  # messages taken per callback beyond the first


def default_output_path(now: datetime | None = None, root: str | os.PathLike[str] = "runs") -> Path:
    """``runs/<YYYYmmdd-HHMMSS>.mcap``, with ``-1``, ``-2``... appended if it exists."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    path = Path(root) / f"{stamp}.mcap"
    n = 1
    while path.exists():
        path = Path(root) / f"{stamp}-{n}.mcap"
        n += 1
    return path


def matches(topic: str, patterns: list[str]) -> bool:
    """True if ``topic`` equals or ``fnmatch``-es one of ``patterns`` (absolute names)."""
    return any(topic == p or fnmatch.fnmatchcase(topic, p) for p in patterns)


class RecorderNode(Node):
    """Raw MCAP recorder; see the module docstring for behaviour and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        ensure_ament_prefix_path()
        p = self._declare_parameters()
        self._topics = [self._resolve(t) for t in p["topics"]]
        self._exclude = [self._resolve(t) for t in p["exclude"]]
        self._include_hidden = bool(p["include_hidden"])
        self._qos_depth = int(p["qos_depth"])
        if self._qos_depth <= 0:
            raise ValueError(f"qos_depth: must be > 0, got {self._qos_depth}")
        if int(p["chunk_size"]) <= 0:
            raise ValueError(f"chunk_size: must be > 0 bytes, got {p['chunk_size']}")
        if not float(p["chunk_interval"]) > 0.0:
            raise ValueError(f"chunk_interval: must be > 0 s, got {p['chunk_interval']}")
        if p["compression"] not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression: must be zstd, lz4 or none, got {p['compression']!r}")
        options = WriterOptions(
            chunk_size=int(p["chunk_size"]),
            chunk_interval_s=float(p["chunk_interval"]),
            compression=str(p["compression"]),
            fsync=bool(p["fsync"]),
        )
        discovery = float(p["discovery_period"])
        if discovery <= 0.0:
            raise ValueError(f"discovery_period: must be > 0 s, got {discovery}")
        self.output = Path(p["output"]) if p["output"] else default_output_path()
        self._writer = McapLogWriter(self.output, options)
        self._subs: dict[str, Any] = {}
        self._sub_policy: dict[str, tuple[int, int]] = {}
        self._warned: set[str] = set()
        self._received = 0
        self._failed = False
        self._started = time.monotonic()
        self._settle = float(p["settle_time"])
        if self._settle < 0.0:
            raise ValueError(f"settle_time: must be >= 0 s, got {self._settle}")
        self._graph_seen: frozenset | None = None
        self._graph_since = self._started
        self._settled = self._settle == 0.0
        self.get_logger().info(
            f"recording to {self.output} (topics: {self._topics or 'all'}, exclude: "
            f"{self._exclude or 'none'}, chunk {options.chunk_size} B / {options.chunk_interval_s} s, "
            f"{options.compression})"
        )
        self.create_timer(discovery, self._discover)
        self.create_timer(min(0.25, options.chunk_interval_s / 4.0), self._poll)
        status = float(p["status_period"])
        if status > 0.0:
            self.create_timer(status, self._log_status)
        self._discover()

    # -- parameters ---------------------------------------------------------------------
    def _declare_parameters(self) -> dict[str, Any]:
        defaults: dict[str, Any] = {
            "output": "",
            "topics": Parameter.Type.STRING_ARRAY,
            "exclude": Parameter.Type.STRING_ARRAY,
            "include_hidden": False,
            "discovery_period": 0.5,
            "settle_time": 1.0,
            "qos_depth": 1000,
            "chunk_size": 1024 * 1024,
            "chunk_interval": 1.0,
            "compression": "zstd",
            "fsync": False,
            "status_period": 10.0,
        }
        out: dict[str, Any] = {}
        for name, default in defaults.items():
            # floats accept integer overrides too (``-p chunk_interval:=1``)
            descriptor = ParameterDescriptor(dynamic_typing=isinstance(default, float))
            value = self.declare_parameter(name, default, descriptor).value
            out[name] = [] if value is None else value
        return out

    def _resolve(self, name: str) -> str:
        if any(ch in name for ch in "*?["):
            return name if name.startswith("/") else "/" + name.lstrip("~/")
        return self.resolve_topic_name(name)

    # -- discovery ----------------------------------------------------------------------
    def wants(self, topic: str) -> bool:
        """True if ``topic`` is selected by ``topics`` / ``exclude`` / ``include_hidden``."""
        if self._topics and not matches(topic, self._topics):
            return False
        if matches(topic, self._exclude):
            return False
        if not self._include_hidden and topic_or_service_is_hidden(topic):
            return topic in self._topics  # hidden topics only when named explicitly
        return True

    def _graph_settled(self, graph: list) -> bool:
        """Start-up: True once the publishers in ``graph`` stayed the same for settle_time s."""
        now = time.monotonic()
        seen = frozenset((t, self.count_publishers(t)) for t, _ in graph if self.wants(t))
        if seen != self._graph_seen:
            self._graph_seen, self._graph_since = seen, now
        if now - self._graph_since >= self._settle or now - self._started >= 5 * self._settle:
            self._settled = True
            self.get_logger().info(f"graph settled: {len(seen)} topics, subscribing")
        return self._settled

    def _discover(self) -> None:
        if self._failed:
            return
        graph = self.get_topic_names_and_types()
        if not self._settled and not self._graph_settled(graph):
            return
        for topic, types in graph:
            if not self.wants(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: nothing to record, no QoS to match
            offers = [profile_to_dict(i.qos_profile) for i in infos]
            policy = adapt_request_to_offers(offers)
            if topic in self._subs:
                self._maybe_downgrade(topic, policy)
                continue
            self._subscribe(topic, types, infos, offers, policy)

    def _subscribe(self, topic: str, types: list[str], infos: list, offers: list, policy) -> None:
        type_name = types[0]
        if len(types) > 1 and topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(f"{topic} has several types {types}; recording {type_name}")
        try:
            msg_type = message_class(type_name)
        except ValueError as exc:
            if topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().warning(f"not recording {topic}: {exc}")
            return
        hashes = [str(i.topic_type_hash) for i in infos if i.topic_type == type_name]
        type_hash = next((h for h in hashes if h.startswith("RIHS")), "")
        self._writer.add_topic(topic, type_name, offers, type_hash)
        self._create_subscription(topic, msg_type, policy)
        self.get_logger().info(
            f"subscribed to {topic} [{type_name}] "
            f"({ReliabilityPolicy(policy[0]).name.lower()}, {DurabilityPolicy(policy[1]).name.lower()})"
        )

    def _create_subscription(self, topic: str, msg_type: type, policy: tuple[int, int]) -> None:
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self._qos_depth,
            reliability=ReliabilityPolicy(policy[0]),
            durability=DurabilityPolicy(policy[1]),
        )
        callback = functools.partial(self._on_message, topic)
        self._subs[topic] = self.create_subscription(msg_type, topic, callback, qos, raw=True)
        self._sub_policy[topic] = policy

    def _maybe_downgrade(self, topic: str, policy: tuple[int, int]) -> None:
        """Re-subscribe if a new publisher needs best_effort / volatile to be heard."""
        old = self._sub_policy[topic]
        new = (
            max(old[0], policy[0]),  # RELIABLE(1) -> BEST_EFFORT(2)
            max(old[1], policy[1]),  # TRANSIENT_LOCAL(1) -> VOLATILE(2)
        )
        if new == old:
            return
        sub = self._subs.pop(topic)
        msg_type = sub.msg_type
        self.destroy_subscription(sub)
        self._create_subscription(topic, msg_type, new)
        self.get_logger().warning(
            f"re-subscribed to {topic} as {ReliabilityPolicy(new[0]).name.lower()}, "
            f"{DurabilityPolicy(new[1]).name.lower()} to match a new publisher"
        )

    # -- recording ----------------------------------------------------------------------
    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        """Write one message, then drain what else is queued on the subscription.

        Draining (``take_message`` on the subscription handle, the call rclpy's executor and
        ``wait_for_message`` use) costs one executor round trip per batch instead of per
        message, which multiplies the sustainable rate; ``DRAIN_LIMIT`` keeps topics fair.
        """
        if self._failed:
            return
        if not self._record(topic, data, info):
            return
        sub = self._subs.get(topic)
        if sub is None:
            return
        for _ in range(DRAIN_LIMIT):
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
            except Exception:  # noqa: BLE001 - destroyed / shutting down: the executor retries
                return
            if taken is None or not self._record(topic, taken[0], taken[1]):
                return

    def _record(self, topic: str, data: bytes, info: dict | None) -> bool:
        info = info or {}
        log_time = int(info.get("received_timestamp") or 0) or time.time_ns()
        publish_time = int(info.get("source_timestamp") or 0) or log_time
        try:
            self._writer.write(topic, data, log_time, publish_time)
        except OSError as exc:
            self._fail(exc)
            return False
        self._received += 1
        return True

    def _poll(self) -> None:
        if self._failed:
            return
        try:
            self._writer.poll()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        self._failed = True
        self.get_logger().error(f"cannot write {self.output}: {exc}; recording stopped")

    def _log_status(self) -> None:
        elapsed = time.monotonic() - self._started
        self.get_logger().info(
            f"{self._writer.message_count} messages on {len(self._subs)} topics, "
            f"{self._writer.payload_bytes / 1e6:.2f} MB in {elapsed:.0f} s"
        )

    def _exit_logger(self):
        """Node logger while the context lives; after a signal shut it down, a console-only one
        (the node logger would try to publish on /rosout and fail)."""
        if self.context.ok():
            return self.get_logger()
        return get_logger(f"{NODE_NAME}.exit")

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    def close(self) -> None:
        """Finish the MCAP file (summary, statistics, footer); idempotent."""
        if self._writer.closed:
            return
        try:
            self._writer.close()
        except OSError as exc:
            self._exit_logger().error(f"cannot finish {self.output}: {exc}")
            return
        size = self.output.stat().st_size if self.output.exists() else 0
        self._exit_logger().info(
            f"closed {self.output}: {self._writer.message_count} messages on "
            f"{len(self._writer.channels)} topics, {size / 1e6:.3f} MB"
        )


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT / SIGTERM, then finish the file. Returns the exit code.

    The signals only set a flag, checked between callbacks: rclpy's default handling raises
    KeyboardInterrupt wherever the interpreter is, which could land inside the MCAP writer's
    chunk finalisation (chunk buffer taken, not yet written) and lose the open chunk's
    messages when the file is then finished.
    """
    from .cli_help import exit_on_help, usage_from_doc

    exit_on_help(args, usage_from_doc("recorder_node", __doc__))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in STOP_SIGNALS}
    node = None
    code = 0
    try:
        node = RecorderNode()
        while not stop.is_set() and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=SPIN_SLICE_S)
    except ExternalShutdownException:
        pass
    except (ValueError, OSError, ParameterException) as exc:
        get_logger(NODE_NAME).error(f"cannot record: {exc}")
        code = 1
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


if __name__ == "__main__":
    import sys

    sys.exit(main())
