# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Sustained rate of ``recorder_node`` without drops (messages/s and MB/s) on this machine.

Starts the recorder as a subprocess in an isolated ROS domain, publishes from this process at
increasing target rates (one topic per level, so the levels are counted separately), stops the
recorder with SIGINT and counts what reached the file against what was sent, checking order.
Side by side it times the MCAP writer alone (no ROS) on the same payloads, so the table shows
how much of the budget the ROS transport and executor take.

    .venv/bin/python bench/bench_recorder.py                 # default levels, ~1 min
    .venv/bin/python bench/bench_recorder.py --payload 80000 --rates 100 500 1000 2000

Publisher QoS: reliable, keep_last(--pub-depth, default 1000), so drops are the recorder's
(its subscription depth is its ``qos_depth`` parameter, default 1000).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "test"))  # ros_helpers: isolated domains, node subprocesses

from ros_helpers import RosTestEnv  # noqa: E402


def make_message(index: int, payload: int):
    """Float64MultiArray whose data[0] is ``index`` and whose CDR size is about ``payload`` B.

    The rest is pseudo-random, rounded to 3 decimals (compresses about like sensor data, not
    like zeros), so zstd does real work.
    """
    import random

    from std_msgs.msg import Float64MultiArray

    rng = random.Random(index)
    n = max(1, (payload - 32) // 8)
    msg = Float64MultiArray()
    msg.data = [float(index)] + [round(rng.uniform(-10.0, 10.0), 3) for _ in range(n - 1)]
    return msg


def _with_index(cdr: bytes, index: int) -> bytes:
    """``cdr`` (a serialised :func:`make_message`) with data[0] replaced by ``index``.

    Cheaper than serialising every message, so the publisher loop can reach high rates.
    data[0] sits right after the sequence length (offset found by serialising a marker).
    """
    import struct

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    marker = struct.pack("<d", 12345.678)
    pos = serialize_message(Float64MultiArray(data=[12345.678])).find(marker)
    return cdr[:pos] + struct.pack("<d", float(index)) + cdr[pos + 8:]


def bench_writer_only(tmp: Path, payload: int, count: int) -> tuple[float, float]:
    """(messages/s, MB/s) of McapLogWriter.write alone on ``count`` serialised messages."""
    from rclpy.serialization import serialize_message

    from quad_mpc_ros.mcap_io.writer import McapLogWriter

    data = [serialize_message(make_message(i % 100, payload)) for i in range(count)]
    with McapLogWriter(tmp / "writer_only.mcap") as writer:
        writer.add_topic("/bench", "std_msgs/msg/Float64MultiArray")
        t0 = time.perf_counter()
        for d in data:
            writer.write("/bench", d, time.time_ns())
        writer.flush()
        dt = time.perf_counter() - t0
    return count / dt, count * len(data[0]) / dt / 1e6


def run_levels(args: argparse.Namespace, tmp: Path) -> list[dict]:
    """Publish each level's messages while the recorder runs; return per-level results."""
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from quad_mpc_ros.mcap_io.reader import LogReader

    ros = RosTestEnv(tmp)
    results: list[dict] = []
    try:
        out = tmp / "bench.mcap"
        rec = ros.start_node(
            "recorder_node", params={"output": str(out), "status_period": 0.0,
                                     "qos_depth": args.qos_depth},
        )
        node = ros.node("bench_publisher")
        pubs = {
            rate: node.create_publisher(
                Float64MultiArray, f"/bench/r{rate}", QoSProfile(depth=args.pub_depth)
            )
            for rate in args.rates
        }
        ros.spin_until(
            lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30,
            "recorder subscribed to every bench topic", on_timeout=rec.output,
        )
        for rate, pub in pubs.items():
            count = max(1, int(rate * args.seconds))
            base = [serialize_message(make_message(i, args.payload)) for i in range(min(count, 100))]
            data = [_with_index(base[i % len(base)], i) for i in range(count)]
            t0 = time.perf_counter()
            for i, d in enumerate(data):
                target = t0 + i / rate
                while time.perf_counter() < target:
                    pass
                pub.publish(d)
            sent_dt = time.perf_counter() - t0
            pub.wait_for_all_acked(Duration(seconds=10))
            results.append({"rate": rate, "sent": count, "achieved": count / sent_dt,
                            "bytes": len(data[0]), "seconds": sent_dt})
        ros.spin_for(1.5)  # let the recorder drain its queue before the signal
        code = rec.stop(timeout=30)
        if code != 0:
            raise SystemExit(f"recorder exited with {code}:\n{rec.output()}")
        reader = LogReader(out)
        for res in results:
            topic = f"/bench/r{res['rate']}"
            idx = [int(m.data[0]) for m in map(reader.decode, reader.messages([topic], log_time_order=False))]
            res["recorded"] = len(idx)
            res["in_order"] = idx == sorted(idx)
        results.append({"file_mb": out.stat().st_size / 1e6})
    finally:
        ros.close()
    return results


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=int, nargs="+", default=[200, 1000, 2000, 5000, 10000])
    parser.add_argument("--seconds", type=float, default=2.0, help="publishing time per level")
    parser.add_argument("--payload", type=int, default=1000, help="approx. message size, bytes")
    parser.add_argument("--pub-depth", type=int, default=1000)
    parser.add_argument("--qos-depth", type=int, default=1000, help="recorder qos_depth")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as d:
        tmp = Path(d)
        w_rate, w_mb = bench_writer_only(tmp, args.payload, 20000)
        results = run_levels(args, tmp)
    file_mb = results.pop()["file_mb"]
    print(f"payload {results[0]['bytes']} B/message, {args.seconds:g} s per level, "
          f"recorder qos_depth {args.qos_depth}, publisher depth {args.pub_depth}")
    print(f"{'target/s':>9} {'sent/s':>9} {'sent':>7} {'recorded':>8} {'dropped':>7} "
          f"{'MB/s':>7} {'order':>5}")
    best = None
    for r in results:
        dropped = r["sent"] - r["recorded"]
        mbs = r["achieved"] * r["bytes"] / 1e6
        print(f"{r['rate']:>9} {r['achieved']:>9.0f} {r['sent']:>7} {r['recorded']:>8} "
              f"{dropped:>7} {mbs:>7.2f} {'ok' if r['in_order'] else 'BAD':>5}")
        if dropped == 0 and r["in_order"]:
            best = r if best is None or r["achieved"] > best["achieved"] else best
    print(f"file size {file_mb:.2f} MB (zstd)")
    print(f"MCAP writer alone (no ROS): {w_rate:.0f} messages/s, {w_mb:.1f} MB/s")
    if best is not None:
        rate = best["achieved"]
        print(f"sustained without drops: >= {rate:.0f} messages/s = "
              f"{rate * best['bytes'] / 1e6:.2f} MB/s; writer-alone / recorder = {w_rate / rate:.1f}x")
    else:
        print("drops at every level")
    return 0


if __name__ == "__main__":
    sys.exit(main())
