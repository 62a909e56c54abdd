#!/usr/bin/env python3
"""The hardware bridge's loop rate beside a bare Robot Raconteur client loop, in one run.

Against one loopback test robot (coop_teleop_hardware.rr_test_robot, two planar arms), each
repeat measures, for ``--duration`` s after a warm-up second:

* ``bare``: the plain client loop in this process with nothing else running: per cycle and
  arm one read (poll) and one write of the reference, the same Robot Raconteur calls as the
  bridge (:mod:`coop_teleop_hardware.rr_clients`), on the same absolute deadlines
  (:class:`coop_teleop_hardware.bridge_loop.Deadlines`);
* ``process``: the bridge node (``loop_process`` true: the loop in its own process) in an
  EventsExecutor beside a commanding node (position commands at 100 Hz) and a load node
  whose 100 Hz timer burns ``--load-ms`` of pure Python per tick, standing in for the
  controllers and the tank that share the executor in the one-process graphs;
  ``--priority N`` runs both the bare loop and the loop process under SCHED_FIFO;
* ``thread``: the same with ``loop_process`` false (the loop a thread of the node's process,
  sharing the GIL with the executor).

It prints one line per measurement, then the medians per kind and the ratio of each bridge
rate to the bare loop's, with the CPU calibration (the time of a fixed 1e7-iteration pure-
Python loop) and the load average. Other work on the machine moves every figure: compare
kinds within one run, not across runs.

    python tools/bench_bridge.py [--duration 10] [--repeats 3] [--load-ms 3] [--style hsc|robot] [--priority N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

from calibration import calibration_s

Q0 = {'right': [1.155536, 1.537379, 0.448678], 'left': [1.986057, -1.537379, -0.448678]}
SCENARIO = 'transport_rr_planar'


def loadavg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def start_robot(port: int) -> subprocess.Popen:
    args = [sys.executable, '-m', 'coop_teleop_hardware.rr_test_robot', '--port', str(port)]
    args += [f'{a}=planar3:' + ','.join(str(x) for x in q) for a, q in Q0.items()]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:             # it retries a port still held by an earlier run for up to 20 s
        lines.append(line)
        if 'listening' in line:             # drain what it says later, so it never blocks on a full pipe
            threading.Thread(target=proc.stdout.read, daemon=True).start()
            return proc
    proc.kill()
    raise SystemExit(f'bench_bridge: the test robot did not start: {"".join(lines)[-500:]!r}')


def url(port: int, arm: str, style: str) -> str:
    return f'rr+tcp://127.0.0.1:{port}?service={arm}' + ('_robot' if style == 'robot' else '')


def bare_loop(port: int, style: str, duration: float, rate_hz: float, priority: int) -> dict:
    import RobotRaconteur as RR
    from RobotRaconteurCompanion import RegisterStdRobDefServiceTypes

    from coop_teleop_hardware.bridge_loop import Deadlines
    from coop_teleop_hardware.bridge_process import realtime_priority
    from coop_teleop_hardware.rr_clients import CLIENTS, ServiceLost
    note = realtime_priority(priority)          # like the loop process: before the node, its threads inherit it
    if note.startswith('cannot'):
        print('bare loop:', note, flush=True)
    node = RR.RobotRaconteurNode()
    node.Init()
    setup = RR.ClientNodeSetup(node=node, argv=[])  # noqa: F841 - the transports live as long as it
    RegisterStdRobDefServiceTypes(node)
    clients = [CLIENTS[style](node, url(port, a, style), 2.0) for a in Q0]
    refs = [np.asarray(c.q, dtype=float) for c in clients]
    deadlines = Deadlines(1.0 / rate_hz)
    errors = 0
    try:
        for window in (1.0, duration):                 # a warm-up second, then the measured window
            deadlines.reset()
            for c in clients:
                c.writes = c.write_overruns = 0
            end = time.monotonic() + window
            while deadlines.begin() < end:
                for c, ref in zip(clients, refs):
                    try:
                        c.poll()
                        c.write(ref)
                    except ServiceLost:        # a reply later than its timeout on a loaded machine: go on
                        errors += 1
                        c.error = None
                deadlines.wait()
        out = deadlines.figures()
        out['writes'] = sum(c.writes for c in clients)
        out['write_overruns'] = sum(c.write_overruns for c in clients)
        out['request_errors'] = errors
        return out
    finally:
        for c in clients:
            c.close()
        node.Shutdown()
        if priority > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass


def bridge_run(port: int, style: str, duration: float, load_ms: float, loop_process: bool, priority: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental.events_executor import EventsExecutor
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64MultiArray

    from coop_teleop_hardware.rr_bridge_node import RRBridgeNode
    from coop_teleop_msgs import topics
    from coop_teleop_msgs.convert import array_msg
    overrides = [f'hardware.arms.{a}.{k}' for a in Q0 for k in (f'url={url(port, a, style)}', f'style={style}')]
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = RRBridgeNode(context=ctx, parameter_overrides=[
            Parameter('scenario_file', Parameter.Type.STRING, SCENARIO),
            Parameter('scenario_overrides', Parameter.Type.STRING_ARRAY, overrides),
            Parameter('stats_period_s', Parameter.Type.DOUBLE, 0.0),
            Parameter('loop_process', Parameter.Type.BOOL, loop_process),
            Parameter('loop_priority', Parameter.Type.INTEGER, priority if loop_process else 0)])
        other = rclpy.create_node('bench_bridge_graph', context=ctx)
        pubs = {a: other.create_publisher(Float64MultiArray, topics.arm_topic(a, 'position_command'),
                                          topics.PUBLISH_QOS) for a in Q0}
        t0 = time.monotonic()

        def command():
            s = 0.05 * np.sin(time.monotonic() - t0)
            for a, q in Q0.items():
                pubs[a].publish(array_msg(np.asarray(q) + s))

        def burn():
            end = time.perf_counter() + load_ms * 1e-3
            while time.perf_counter() < end:
                pass
        other.create_timer(0.01, command)
        if load_ms > 0:
            other.create_timer(0.01, burn)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(other)

        def spin(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 60.0
        while not node.bridge.all_connected and time.monotonic() < end:
            spin(0.05)
        spin(1.0)
        node.bridge.reset_timing()
        samples0, s0 = node.samples, node.stats()
        spin(duration)
        s = node.stats()
        out = {k: s[k] for k in ('rate_hz_nominal', 'rate_hz_achieved', 'cycles', 'missed_cycles', 'period_ms_p50',
                                 'period_ms_p99', 'jitter_ms_p50', 'jitter_ms_p99', 'process_cpu_ms_per_cycle')}
        for k in ('writes', 'write_overruns'):                # in the measured window
            out[k] = sum(s['arms'][a][k] - s0['arms'][a][k] for a in Q0)
        out['samples_hz'] = (node.samples - samples0) / duration
        other.destroy_node()
        node.destroy_node()
        return out
    finally:
        rclpy.try_shutdown(context=ctx)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=10.0, help='measured seconds per run (default 10)')
    ap.add_argument('--repeats', type=int, default=3)
    ap.add_argument('--load-ms', type=float, default=3.0,
                    help='pure-Python work per 10 ms tick beside the bridge node in its executor (default 3)')
    ap.add_argument('--style', default='hsc', choices=('hsc', 'robot'))
    ap.add_argument('--port', type=int, default=62290)
    ap.add_argument('--kinds', default='bare,process,thread')
    ap.add_argument('--priority', type=int, default=0,
                    help='SCHED_FIFO priority of the bare loop and the loop process (default 0: normal)')
    ap.add_argument('--json', default='', help='also write every figure to this file')
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_DOMAIN_ID', str(90 + os.getpid() % 10))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    kinds = args.kinds.split(',')
    cal0, la0 = calibration_s(), loadavg()
    print(f'calibration: 1e7-iteration pure-Python loop {cal0:.2f} s; load average {la0}; '
          f'{os.cpu_count()} CPUs; style {args.style}, {args.duration:g} s per run, load {args.load_ms:g} ms/10 ms, '
          f'priority {args.priority or "normal"}',
          flush=True)
    robot = start_robot(args.port)
    runs = {k: [] for k in kinds}
    try:
        for rep in range(args.repeats):
            for kind in kinds:
                if kind == 'bare':
                    r = bare_loop(args.port, args.style, args.duration, 500.0, args.priority)
                else:
                    r = bridge_run(args.port, args.style, args.duration, args.load_ms, kind == 'process',
                                   args.priority)
                r['loadavg'] = loadavg()
                runs[kind].append(r)
                print(f'{rep + 1}/{args.repeats} {kind:8s} {r["rate_hz_achieved"]:6.1f} Hz, missed '
                      f'{r["missed_cycles"]:5d} of {r["cycles"] + r["missed_cycles"]:5d} deadlines, period p50 '
                      f'{r["period_ms_p50"]:.3f} p99 {r["period_ms_p99"]:.3f} ms, jitter p50 {r["jitter_ms_p50"]:.3f} '
                      f'p99 {r["jitter_ms_p99"]:.3f} ms, CPU {r["process_cpu_ms_per_cycle"]:.3f} ms/cycle'
                      f'{" (whole node process)" if kind == "thread" else ""}, writes {r["writes"]} '
                      f'(+{r["write_overruns"]} skipped in flight), load {r["loadavg"][0]}', flush=True)
    finally:
        robot.terminate()
        robot.wait(timeout=10)
    med = {k: {f: statistics.median(r[f] for r in v) for f in ('rate_hz_achieved', 'missed_cycles', 'period_ms_p50',
                                                                'period_ms_p99', 'jitter_ms_p50', 'jitter_ms_p99',
                                                                'process_cpu_ms_per_cycle')}
           for k, v in runs.items() if v}
    print('medians:')
    for k, m in med.items():
        ratio = f', {m["rate_hz_achieved"] / med["bare"]["rate_hz_achieved"]:.1%} of bare' if 'bare' in med else ''
        print(f'  {k:8s} {m["rate_hz_achieved"]:6.1f} Hz{ratio}, missed {m["missed_cycles"]:.0f}, period p50 '
              f'{m["period_ms_p50"]:.3f} p99 {m["period_ms_p99"]:.3f} ms, jitter p50 {m["jitter_ms_p50"]:.3f} '
              f'p99 {m["jitter_ms_p99"]:.3f} ms, CPU {m["process_cpu_ms_per_cycle"]:.3f} ms/cycle')
    cal1 = calibration_s()
    print(f'calibration after: {cal1:.2f} s; load average {loadavg()}')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'calibration_s': [cal0, cal1], 'runs': runs, 'medians': med}, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
