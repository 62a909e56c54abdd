#!/usr/bin/env python3
"""Per-message cost of ``security.allowed_publishers`` (PublisherGuard) in the trusted state.

Commands from an unexpected publisher are ignored when the scenario names the
allowed ones. Measured in one run, on real rclpy nodes over Fast DDS (one context, a private
domain), for the same message type and QoS as the command path:

  * the callback alone: a guarded callback (``PublisherGuard.wrap``: get_publisher_count()
    compared with the count of the last evaluation) against the bare callback, called directly;
  * end to end: one message published and spun until its callback ran (EventsExecutor), on a
    guarded and on an unguarded subscription, alternating.

Usage:  python tools/bench_guard.py [--number 20000] [--messages 2000] [--repeat 5]
Figures are the minimum over repeats (best case, least disturbed by other load) and the median.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ('coop_teleop_msgs', 'coop_teleop_runtime'):
    p = str(ROOT / 'src' / pkg)
    if p not in sys.path:
        sys.path.insert(0, p)

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental.events_executor import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from coop_teleop_msgs import topics  # noqa: E402
from coop_teleop_runtime.node_support import RejectionCounter, guarded_subscription  # noqa: E402

GUARDED = topics.arm_topic('bench', 'effort_command')
OPEN = topics.arm_topic('bench', 'effort_request')
SCENARIO = {'kind': 'transport', 'arms': [{'name': 'bench'}],
            'security': {'allowed_publishers': {GUARDED: ['bench_pub']}}}


class Consumer(Node):
    def __init__(self, context):
        super().__init__('bench_consumer', context=context)
        self.rejections = RejectionCounter(self)
        self.received = {GUARDED: 0, OPEN: 0}
        for topic in (GUARDED, OPEN):
            guarded_subscription(self, SCENARIO, Float64MultiArray, topic,
                                 lambda m, t=topic: self.on_msg(t, m), topics.CONTROL_QOS)

    def on_msg(self, topic, msg):
        self.received[topic] += 1


def stats(values):
    return min(values), statistics.median(values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--number', type=int, default=20000, help='direct callback calls per repeat')
    ap.add_argument('--messages', type=int, default=2000, help='messages per repeat, end to end')
    ap.add_argument('--repeat', type=int, default=5)
    args = ap.parse_args()

    ctx = Context()
    rclpy.init(context=ctx, domain_id=1 + os.getpid() % 101)
    try:
        consumer = Consumer(ctx)
        pub_node = rclpy.create_node('bench_pub', context=ctx)
        pubs = {t: pub_node.create_publisher(Float64MultiArray, t, topics.PUBLISH_QOS) for t in (GUARDED, OPEN)}
        executor = EventsExecutor(context=ctx)
        executor.add_node(consumer)
        guard = consumer.publisher_guards[GUARDED]
        msg = Float64MultiArray(data=[0.0, 1.0, 2.0])
        t_end = time.monotonic() + 10.0
        while not guard.trusted or consumer.received[GUARDED] == 0:      # matched, graph known, trusted
            pubs[GUARDED].publish(msg)
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > t_end:
                raise SystemExit('the guard never trusted the bench publisher')

        rejected = consumer.rejections.total      # (any from before the graph knew the publisher)

        # the callback alone
        calls = [0]

        def bare(m):
            calls[0] += 1
        wrapped = guard.wrap(bare)
        direct = {}
        for name, fn in (('bare', bare), ('guarded', wrapped)):
            times = timeit.repeat(lambda: fn(msg), number=args.number, repeat=args.repeat)
            direct[name] = stats([t / args.number * 1e6 for t in times])
        assert guard.trusted and consumer.rejections.total == rejected

        # end to end
        e2e = {GUARDED: [], OPEN: []}
        for _ in range(args.repeat):
            for topic in (OPEN, GUARDED):
                before = consumer.received[topic]
                t0 = time.perf_counter()
                for i in range(args.messages):
                    pubs[topic].publish(msg)
                    while consumer.received[topic] < before + i + 1:
                        executor.spin_once(timeout_sec=1.0)
                e2e[topic].append((time.perf_counter() - t0) / args.messages * 1e6)
        assert consumer.rejections.total == rejected, consumer.rejections.as_dict()

        print(f'callback alone ({args.number} calls x {args.repeat}), us per message, min / median:')
        for name in ('bare', 'guarded'):
            print(f'  {name:8s} {direct[name][0]:7.3f} / {direct[name][1]:7.3f}')
        print(f'  guard cost {direct["guarded"][0] - direct["bare"][0]:.3f} us per message (min - min)')
        print(f'end to end, publish + spin until the callback ran ({args.messages} messages x {args.repeat}), '
              'us per message, min / median:')
        for name, topic in (('open', OPEN), ('guarded', GUARDED)):
            lo, med = stats(e2e[topic])
            print(f'  {name:8s} {lo:7.1f} / {med:7.1f}')
        executor.shutdown()
        consumer.destroy_node()
        pub_node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


if __name__ == '__main__':
    main()
