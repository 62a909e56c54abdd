#!/usr/bin/env python3
"""The cost of a node graph's messaging alone: a bare rclpy ring of the same shape per tick.

A benchmark, not a test. ``bench_graph`` measures how many messages the in-process graph
publishes per tick and how many Python callbacks it runs per tick; this ring does the same
with no computation at all, so its time per tick is what rclpy and Fast DDS cost for that
shape on this machine, measured in the same invocation:

* ``messages`` nodes in one context (one DDS participant, the EventsExecutor, discovery off,
  as the in-process graph), node i publishing topic ``ring_i``, a ``Float64MultiArray`` of
  ``size`` doubles (the graph's messages are of that order);
* per tick the messages go round in sequence, as the lockstep graph's do: node i's callback
  on ``ring_{i-1}`` publishes ``ring_i``, and the last message starts the next tick;
* every topic has ``fanout - 1`` more subscriptions on a listener node, taken raw
  (serialized), as the recorder takes every topic, so that the callbacks per tick equal
  ``messages * fanout``.

    python tools/bare_ring.py [--messages 27] [--callbacks 72] [--ticks 2000]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def ring_shape(messages_per_tick: float, callbacks_per_tick: float) -> tuple[int, int]:
    """(messages, fanout) of the ring nearest a graph's figures: at least one of each."""
    messages = max(1, round(messages_per_tick))
    return messages, max(1, round(callbacks_per_tick / messages))


def bare_ring(messages: int, fanout: int, ticks: int, size: int = 10) -> dict:
    """Time per tick of ``ticks`` ticks of the ring (see the module docstring)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental.events_executor import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    saved = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'         # this context hears nobody else
    context = Context()
    rclpy.init(context=context, domain_id=1 + os.getpid() % 101)
    try:
        nodes = [rclpy.create_node(f'ring_{i}', context=context) for i in range(messages)]
        listener = rclpy.create_node('ring_listener', context=context)
        pubs = [n.create_publisher(Float64MultiArray, f'ring_{i}', qos) for i, n in enumerate(nodes)]
        state = {'ticks': 0, 'heard': 0}

        def hop(i):
            def cb(msg) -> None:
                if i == 0:                          # the last message of a tick came round
                    state['ticks'] += 1
                    if state['ticks'] >= ticks:
                        return
                pubs[i].publish(msg)
            return cb

        def heard(_raw) -> None:
            state['heard'] += 1
        for i, n in enumerate(nodes):
            n.create_subscription(Float64MultiArray, f'ring_{(i - 1) % messages}', hop(i), qos)
            for _ in range(fanout - 1):
                listener.create_subscription(Float64MultiArray, f'ring_{i}', heard, qos, raw=True)
        executor = EventsExecutor(context=context)
        for n in nodes + [listener]:
            executor.add_node(n)
        while any(p.get_subscription_count() < fanout for p in pubs):
            executor.spin_once(timeout_sec=0.01)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        pubs[0].publish(Float64MultiArray(data=[0.0] * size))
        while state['ticks'] < ticks:
            executor.spin_once(timeout_sec=1.0)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    finally:
        rclpy.try_shutdown(context=context)
        if saved is None:
            os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = saved
    return {'messages_per_tick': messages, 'fanout': fanout, 'callbacks_per_tick': messages * fanout,
            'ticks': ticks, 'wall_per_tick_us': wall / ticks * 1e6, 'cpu_per_tick_us': cpu / ticks * 1e6,
            'us_per_callback': wall / ticks / (messages * fanout) * 1e6}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--messages', type=float, default=27.0, help='messages per tick (default %(default)s)')
    ap.add_argument('--callbacks', type=float, default=72.0, help='callbacks per tick (default %(default)s)')
    ap.add_argument('--ticks', type=int, default=2000)
    args = ap.parse_args(argv)
    messages, fanout = ring_shape(args.messages, args.callbacks)
    print(json.dumps(bare_ring(messages, fanout, args.ticks)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
