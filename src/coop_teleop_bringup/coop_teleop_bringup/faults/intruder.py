"""e. Intruders (:func:`intruder_case`), through the node graph: foreign publishers on three
command topics that ``security.allowed_publishers`` guards; nothing of them is applied.
:func:`clock_intruder` is the foreign publisher (also used by
``test/faults/test_unexpected_publisher.py``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coop_teleop_description.scenario import load_scenario

from .common import _desired_peaks, _row, _timeseries


def clock_intruder(msg_type, topic: str, make, from_ns: int = 0, name: str = 'intruder'):
    """(extra_nodes factory, store) for runner.run: a node that publishes ``make(t_ns)`` on
    ``topic`` every tick from sim time ``from_ns`` on (its publisher appears then; at once for
    0); ``store[0]`` is the node (``sent``, ``first``: the sim time of its first sample)."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from coop_teleop_msgs import topics
    from coop_teleop_msgs.convert import time_ns

    class Intruder(Node):
        def __init__(self, context):
            super().__init__(name, context=context)
            self.pub, self.first, self.sent = None, None, 0
            if from_ns <= 0:
                self.pub = self.create_publisher(msg_type, topic, topics.PUBLISH_QOS)
            self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)

        def on_clock(self, msg):
            t = time_ns(msg.clock)
            if t < from_ns:
                return
            if self.pub is None:
                self.pub = self.create_publisher(msg_type, topic, topics.PUBLISH_QOS)
            if self.first is None:
                self.first = t
            self.pub.publish(make(t))
            self.sent += 1

    store = []

    def extra(context):
        store.append(Intruder(context))
        return store
    return extra, store


def intruder_case(out_dir: Path, quick: bool = False, progress: bool = False) -> tuple[list[dict], dict]:
    """e. Publishers that are not the graph's, with ``security.allowed_publishers`` naming the
    graph's own (node_support.PublisherGuard): a 0.5 m/s twist on ``slave_rx/twist``, 40 N m
    on the first arm's ``effort_command``, 50 N on ``master_rx/reflected_force``, every tick
    from t = 0, through the node graph. Checks: nothing of them is applied (the slaves' desired
    velocity stays 0, the arm is braked instead of taking the torques, the operator feels no
    force), every sample on those topics is counted, the run goes on, no energy is created."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from std_msgs.msg import Float64MultiArray

    from coop_teleop_msgs import topics
    from coop_teleop_msgs.convert import twist_msg, wrench_msg
    from coop_teleop_runtime.node_support import PublisherGuard
    from coop_teleop_slave.reflection import slave_arms

    from ..runner import run

    sc = load_scenario('transport_base')
    arms = [a for a, _ in slave_arms(sc)]
    n = len(sc.arms[0].q0)
    twist = topics.channel_topic(topics.SLAVE_RX, 'twist')
    effort = topics.arm_topic(arms[0], 'effort_command')
    reflected = topics.channel_topic(topics.MASTER_RX, 'reflected_force')
    attacks = [clock_intruder(TwistStamped, twist, lambda t: twist_msg([0.5, 0.0, 0.0], t + 10**9), name='intruder_twist'),
               clock_intruder(Float64MultiArray, effort, lambda t: Float64MultiArray(data=[40.0] * n),
                              name='intruder_effort'),
               clock_intruder(WrenchStamped, reflected, lambda t: wrench_msg([50.0, 50.0, 50.0], t),
                              name='intruder_force')]

    def extra(context):
        return [node for factory, _ in attacks for node in factory(context)]

    duration = 1.0 if quick else 3.0
    overrides = [f'duration_s={duration:g}', f'security.allowed_publishers.{twist}=[relay]',
                 f'security.allowed_publishers.{effort}=[slave_tank]',
                 f'security.allowed_publishers.{reflected}=[relay]']
    out = Path(out_dir) / 'intruder'
    summary = run('transport_base', out, overrides, progress=progress, plots=False, bag=False, snapshots=False,
                  extra_nodes=extra)
    sent = [store[0].sent for _, store in attacks]
    rej = {node: c.get(PublisherGuard.REASON, 0) for node, c in summary['rejections'].items()}
    fault = f'intruders on slave_rx/twist, {arms[0]} effort_command, master_rx/reflected_force, {duration:g} s, graph'
    rows = []
    v_peak, _ = _desired_peaks(out, sc, arms)
    counted = min(rej.get(f'arm_{a}', 0) for a in arms)
    rows.append(_row(fault, f'desired velocity the slaves apply: max {v_peak:g} m/s (0.5 m/s sent {sent[0]} times); '
                     f'counted by each controller >= {counted}', '0; every intruder sample counted',
                     v_peak == 0.0 and counted >= sent[0], [v_peak, counted, sent[0]]))
    j = _timeseries(out, f'arm_{arms[0]}_joints')
    tau = float(np.abs(j[:, 1 + 2 * n:1 + 3 * n]).max())
    plant = summary['plant']
    rows.append(_row(fault, f'{arms[0]}: max applied torque {tau:.2f} N m (40 N m sent {sent[1]} times), braked '
                     f'{plant["held_ticks"]} of {plant["ticks"]} ticks, plant counted {rej.get("plant", 0)}, '
                     f'missed ticks {plant["missed_ticks"]}', '< 10 N m; braked, counted; no missed tick',
                     tau < 10.0 and plant['held_ticks'] > 0 and rej.get('plant', 0) >= sent[1]
                     and plant['missed_ticks'] == 0, [tau, plant['held_ticks'], rej.get('plant', 0)]))
    ms = _timeseries(out, 'master_state')
    k = (ms.shape[1] - 1) // 5
    f_peak = float(np.abs(ms[:, 1 + 2 * k:1 + 3 * k]).max())
    rows.append(_row(fault, f'reflected force the master displays: max {f_peak:g} N (50 N sent {sent[2]} times), '
                     f'master counted {rej.get("master", 0)}', '0; every intruder sample counted',
                     f_peak == 0.0 and rej.get('master', 0) >= sent[2], [f_peak, rej.get('master', 0)]))
    p = summary['passivity']
    rows.append(_row(fault, f'max_created_J {p["max_created_J"]:.3g}; contact released: '
                     f'{summary["metrics"]["contact_released"]}', '<= 1e-9, never released',
                     p['max_created_J'] <= 1e-9 and not summary['metrics']['contact_released'], p['max_created_J']))
    return rows, {'sent': sent, 'rejections': summary['rejections'], 'plant': plant, 'out_dir': str(out)}
