#!/usr/bin/env python3
"""How long a node's death takes to be noticed: SIGKILL of a publisher process -> the
liveliness-lost event in a subscriber, with the graph's QoS (topics.PUBLISH_QOS /
CONTROL_QOS, lease topics.LIVELINESS_LEASE_S), repeated N times.

The node-death test checks only that the death is noticed while the node is dead; the
latency is a figure of the machine, printed here beside a CPU calibration (the wall time of
a fixed 1e7-iteration pure-Python loop):

    python tools/bench_liveliness.py [--repeats 5]
"""

import argparse
import os
import signal
import subprocess
import sys
import time

from calibration import calibration_s

PUBLISHER = r'''
import sys, time, rclpy
from std_msgs.msg import Float64MultiArray
from coop_teleop_msgs import topics
rclpy.init()
node = rclpy.create_node('bench_liveliness_publisher')
pub = node.create_publisher(Float64MultiArray, sys.argv[1], topics.PUBLISH_QOS)
while True:
    pub.publish(Float64MultiArray(data=[time.time()]))
    time.sleep(0.001)
'''


def percentile(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=5)
    args = ap.parse_args()

    import rclpy
    from rclpy.context import Context
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.experimental.events_executor import EventsExecutor
    from std_msgs.msg import Float64MultiArray

    from coop_teleop_bringup.runner import private_domain_id
    from coop_teleop_msgs import topics

    domain = private_domain_id()
    topic = '/bench_liveliness/data'
    calib = calibration_s()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    lost, received = [], [0]
    latencies = []
    try:
        node = rclpy.create_node('bench_liveliness_watcher', context=ctx)

        def on_liveliness(info):
            if info.not_alive_count_change > 0:
                lost.append(time.time())

        node.create_subscription(Float64MultiArray, topic, lambda m: received.__setitem__(0, received[0] + 1),
                                 topics.CONTROL_QOS,
                                 event_callbacks=SubscriptionEventCallbacks(liveliness=on_liveliness))
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)

        def spin_until(pred, timeout):
            end = time.monotonic() + timeout
            while not pred() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            return pred()

        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        for i in range(args.repeats):
            proc = subprocess.Popen([sys.executable, '-c', PUBLISHER, topic], env=env, start_new_session=True)
            start = received[0]
            if not spin_until(lambda: received[0] - start >= 100, 60.0):
                proc.kill()
                print('the publisher was never heard', file=sys.stderr)
                return 1
            n_lost = len(lost)
            os.killpg(proc.pid, signal.SIGKILL)
            killed = time.time()
            proc.wait()
            if spin_until(lambda: len(lost) > n_lost, 30.0):
                latencies.append(lost[-1] - killed)
            print(f'  kill {i + 1}: ' + (f'noticed after {latencies[-1]:.3f} s' if len(latencies) == i + 1
                                          else 'not noticed within 30 s'), flush=True)
    finally:
        rclpy.try_shutdown(context=ctx)
    print(f'calibration (1e7-iteration pure-Python loop): {calib:.2f} s; lease {topics.LIVELINESS_LEASE_S} s')
    if latencies:
        print(f'kill -> liveliness lost: p50 {percentile(latencies, 50):.3f} s, max {max(latencies):.3f} s '
              f'({len(latencies)} of {args.repeats} noticed)')
    return 0 if len(latencies) == args.repeats else 1


if __name__ == '__main__':
    sys.exit(main())
