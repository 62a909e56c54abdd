#!/usr/bin/env python3
"""Cost of one publish-to-callback hop in one rclpy context, per Fast DDS publication mode.

A benchmark, not a test. Two nodes in one context (as the in-process graph: one DDS
participant, rclpy's EventsExecutor) bounce a 20-value Float64MultiArray back and forth
``--round-trips`` times; for each value of ``RMW_FASTRTPS_PUBLICATION_MODE`` (unset,
SYNCHRONOUS, ASYNCHRONOUS; the participant reads it when the context's first node is
made) a fresh subprocess measures round trips per second (wall) and the process's CPU
time per round trip. The modes alternate ``--repeat`` times, so load from other processes
falls on all of them alike; CPU time per round trip is the steadier figure on a loaded
machine. The load average and the calibration (tools/calibration.py) are printed.

Usage:
    python tools/bench_hop.py [--round-trips 3000] [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

MODES = ('unset', 'SYNCHRONOUS', 'ASYNCHRONOUS')
MODE_ENV = 'RMW_FASTRTPS_PUBLICATION_MODE'


def bounce(n: int) -> dict:
    """Round trips/s and CPU µs per round trip of ``n`` ping-pongs between two nodes of one context."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental.events_executor import EventsExecutor
    from std_msgs.msg import Float64MultiArray
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'         # this context hears nobody else
    context = Context()
    rclpy.init(context=context, domain_id=1 + os.getpid() % 101)
    try:
        ping, pong = (rclpy.create_node(name, context=context) for name in ('hop_ping', 'hop_pong'))
        to_pong = ping.create_publisher(Float64MultiArray, 'hop_ping', 10)
        to_ping = pong.create_publisher(Float64MultiArray, 'hop_pong', 10)
        done = [0]

        def back(msg) -> None:
            done[0] += 1
            if done[0] < n:
                to_pong.publish(msg)
        pong.create_subscription(Float64MultiArray, 'hop_ping', to_ping.publish, 10)
        ping.create_subscription(Float64MultiArray, 'hop_pong', back, 10)
        executor = EventsExecutor(context=context)
        executor.add_node(ping)
        executor.add_node(pong)
        while to_pong.get_subscription_count() < 1 or to_ping.get_subscription_count() < 1:
            executor.spin_once(timeout_sec=0.01)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        to_pong.publish(Float64MultiArray(data=[0.0] * 20))
        while done[0] < n:
            executor.spin_once(timeout_sec=0.5)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    finally:
        rclpy.try_shutdown(context=context)
    return {'round_trips_per_s': n / wall, 'cpu_us_per_round_trip': cpu / n * 1e6}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--round-trips', type=int, default=3000)
    ap.add_argument('--repeat', type=int, default=3, help='runs per mode, alternating (default 3)')
    ap.add_argument('--json', metavar='PATH')
    ap.add_argument('--child', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(bounce(args.round_trips)))
        return 0
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from calibration import calibration_s
    res = {'calibration_s': {'start': calibration_s()}, 'load': {'start': os.getloadavg()},
           'runs': {m: [] for m in MODES}}
    for _ in range(args.repeat):
        for mode in MODES:
            env = {k: v for k, v in os.environ.items() if k != MODE_ENV}
            if mode != 'unset':
                env[MODE_ENV] = mode
            out = subprocess.run([sys.executable, __file__, '--child', '--round-trips', str(args.round_trips)],
                                 env=env, stdout=subprocess.PIPE, text=True, check=True)
            res['runs'][mode].append(json.loads(out.stdout.strip().splitlines()[-1]))
    res['load']['end'] = os.getloadavg()
    res['calibration_s']['end'] = calibration_s()
    print(f'bench_hop: {args.round_trips} round trips between two nodes of one context, {args.repeat} runs per '
          f'mode (median)')
    print(f'   {MODE_ENV:<32}{"round trips/s":>15}{"CPU µs/round trip":>20}')
    for mode, runs in res['runs'].items():
        print(f'   {mode:<32}{statistics.median(r["round_trips_per_s"] for r in runs):>15.0f}'
              f'{statistics.median(r["cpu_us_per_round_trip"] for r in runs):>20.1f}')
    cal, load = res['calibration_s'], res['load']
    print(f'   calibration {cal["start"]:.2f} s -> {cal["end"]:.2f} s; load average '
          f'{[round(x, 2) for x in load["start"]]} -> {[round(x, 2) for x in load["end"]]}')
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
