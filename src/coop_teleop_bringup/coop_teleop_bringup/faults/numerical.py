"""c. Numerical faults through ROS (the node graph, 4 s; quick: 1 s).

An injector node publishes NaN/inf sensor messages on an arm's ``joint_states`` and
``wrench`` topics, NaN/inf commands on the slave-side channel topics
(``/coop_teleop/slave_rx/twist``, ``.../grasp_force``: what the slaves receive from the
relay) and absurd but finite commands (1e6 N grasp force, 100 m/s velocity). Checks: every
``effort_command`` published is finite (heard by the injector and read back from the
recorded bag), the applied torques of the recorded joint states are finite, the velocity
and grasp force the slaves apply stay within ``controller.max_velocity`` /
``max_grasp_force_N``, and the rejections are counted in ``summary['rejections']``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coop_teleop_description.scenario import load_scenario

from .common import CASES, _desired_peaks, _row, _timeseries


def _bad_messages(k: int, stamp, arm: str, absurd: bool) -> list[tuple[str, object, str]]:
    """(publisher, message, what) the injector sends on its ``k``-th clock tick."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from sensor_msgs.msg import JointState

    nan, inf = float('nan'), float('inf')
    out = []
    if k % 7 == 0:                    # non-finite sensor readings
        bad = (nan, inf, -inf)[k // 7 % 3]
        js = JointState(name=[f'{arm}_j{i}' for i in range(3)], position=[0.0, bad, 0.0],
                        velocity=[0.0, 0.0, 0.0], effort=[0.0, 0.0, 0.0])
        js.header.stamp = stamp
        out.append(('joints', js, 'joint_states non-finite'))
        # (no mis-sized joint states: the nodes reject them, but the recorder keeps
        # every message of the topic and analysis.joint_series cannot stack a
        # ragged series, so the run's summary would fail)
        w = WrenchStamped()
        w.header.stamp = stamp
        w.wrench.force.x, w.wrench.force.y = bad, 1.0
        out.append(('wrench', w, 'wrench non-finite'))
    if k % 11 == 0:                   # non-finite commands, as the slaves receive them
        tw = TwistStamped()
        tw.header.stamp = stamp
        tw.twist.linear.x = nan if k % 2 else inf
        out.append(('twist', tw, 'twist non-finite'))
        g = WrenchStamped()
        g.header.stamp = stamp
        g.wrench.force.x = inf if k % 2 else nan
        out.append(('grasp', g, 'grasp_force non-finite'))
    if absurd and k % 13 == 0:        # absurd but finite commands
        tw = TwistStamped()
        tw.header.stamp = stamp
        tw.twist.linear.x, tw.twist.linear.y = 100.0, -100.0
        out.append(('twist', tw, 'twist 100 m/s'))
        g = WrenchStamped()
        g.header.stamp = stamp
        g.wrench.force.x = 1e6
        out.append(('grasp', g, 'grasp_force 1e6 N'))
    return out


def _injector_factory(arm: str, arms: list[str], store: list, absurd: bool = True):
    """An extra node for runner.run: bad input on one arm's sensors and the slaves' command topics."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from coop_teleop_msgs import topics

    class Injector(Node):
        def __init__(self, context, arms):
            super().__init__('fault_injector', context=context)
            q = topics.PUBLISH_QOS
            self.pubs = {
                'joints': self.create_publisher(JointState, topics.arm_topic(arm, 'joint_states'), q),
                'wrench': self.create_publisher(WrenchStamped, topics.arm_topic(arm, 'wrench'), q),
                'twist': self.create_publisher(TwistStamped, topics.channel_topic(topics.SLAVE_RX, 'twist'), q),
                'grasp': self.create_publisher(WrenchStamped, topics.channel_topic(topics.SLAVE_RX, 'grasp_force'),
                                               q)}
            self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)
            self.efforts = {a: [] for a in arms}
            for a in arms:
                self.create_subscription(Float64MultiArray, topics.arm_topic(a, 'effort_command'),
                                         lambda m, a=a: self.efforts[a].append(list(m.data)), topics.CONTROL_QOS)
            self.k = 0
            self.sent = {}

        def on_clock(self, msg):
            self.k += 1
            if self.k < 200:                  # let the grasp build up first
                return
            for pub, bad, what in _bad_messages(self.k, msg.clock, arm, absurd):
                self.pubs[pub].publish(bad)
                self.sent[what] = self.sent.get(what, 0) + 1

    def extra(context):
        store.append(Injector(context, arms))
        return store

    return extra


def numerical_case(out_dir: Path, quick: bool = False, progress: bool = False,
                   absurd: bool = True) -> tuple[list[dict], dict]:
    from coop_teleop_msgs import topics
    from coop_teleop_slave.reflection import slave_arms

    from ..bagio import open_bag
    from ..runner import run

    name, full, short = CASES['numerical']
    overrides = short if quick else full
    sc = load_scenario(name, overrides)
    arms = [a for a, _ in slave_arms(sc)]
    target = arms[0]
    store = []
    extra = _injector_factory(target, arms, store, absurd)
    out = Path(out_dir) / 'numerical'
    summary = run(name, out, overrides, progress=progress, plots=False, bag=True, extra_nodes=extra)
    inj = store[0]
    fault = f'NaN/inf/absurd input on {target} sensors + slave_rx commands, {sc.duration_s:g} s, graph'
    rows = []
    # effort_command: heard live and read back from the bag
    heard = [np.array(v, dtype=float) for a in arms for v in inj.efforts[a]]
    bag = open_bag(out / 'bag')
    recorded = [np.array(list(m.data), dtype=float) for a in arms
                for _, m in bag(topics.arm_topic(a, 'effort_command'))]
    n_ticks = int(round(sc.duration_s / sc.dt_s))
    finite = all(np.all(np.isfinite(v)) for v in heard + recorded)
    rows.append(_row(fault, f'effort_command messages: {len(recorded)} in the bag, {len(heard)} heard; '
                     f'all finite: {finite}', f'all finite, one per arm per tick ({len(arms) * n_ticks})',
                     finite and len(recorded) == len(arms) * n_ticks, [len(recorded), len(heard)]))
    tau_ok = True
    for a in arms:
        j = _timeseries(out, f'arm_{a}_joints')
        n = (j.shape[1] - 1) // 3
        tau_ok = tau_ok and bool(np.all(np.isfinite(j[:, 1 + 2 * n:])))
    rows.append(_row(fault, f'applied torque (arm_<arm>_joints.csv tau) all finite: {tau_ok}', 'all finite',
                     tau_ok, tau_ok))
    vmax = sc.controller.max_velocity
    gmax = sc.controller.max_grasp_force_N
    v_peak, g_peak = _desired_peaks(out, sc, arms)
    rows.append(_row(fault, f'max desired velocity applied {v_peak:.4g} m/s (100 m/s injected)',
                     f'<= max_velocity {vmax:g} m/s', v_peak <= vmax * (1 + 1e-12), v_peak))
    rows.append(_row(fault, f'max desired contact force applied {g_peak:.4g} N (1e6 N injected)',
                     f'<= max_grasp_force_N {gmax:g} N', g_peak <= gmax * (1 + 1e-12), g_peak))
    rej = summary['rejections']
    rows.append(_rejections_row(fault, rej, inj.sent, target, arms))
    p = summary['passivity']
    rows.append(_row(fault, f'max_created_J {p["max_created_J"]:.3g}; contact released: '
                     f'{summary["metrics"]["contact_released"]}', '<= 1e-9, never released',
                     p['max_created_J'] <= 1e-9 and not summary['metrics']['contact_released'], p['max_created_J']))
    return rows, {'rejections': rej, 'injected': inj.sent, 'passivity': p, 'out_dir': str(out)}


def _rejections_row(fault: str, rej: dict, sent: dict, target: str, arms: list[str]) -> dict:
    """Every injected bad message counted once per subscriber, none on the other arms."""
    arm_rej = rej.get(f'arm_{target}', {})
    tank_rej = rej.get('slave_tank', {})
    other = [a for a in arms if a != target]
    expect = {
        f'arm_{target}.bad_joint_state': (arm_rej.get('bad_joint_state', 0), sent.get('joint_states non-finite', 0)),
        f'arm_{target}.bad_wrench': (arm_rej.get('bad_wrench', 0), sent.get('wrench non-finite', 0)),
        'slave_tank.bad_joint_state': (tank_rej.get('bad_joint_state', 0), sent.get('joint_states non-finite', 0)),
        'slave_tank.bad_wrench': (tank_rej.get('bad_wrench', 0), sent.get('wrench non-finite', 0)),
    }
    for a in arms:
        r = rej.get(f'arm_{a}', {})
        expect[f'arm_{a}.bad_master_twist'] = (r.get('bad_master_twist', 0), sent.get('twist non-finite', 0))
        expect[f'arm_{a}.bad_grasp_force'] = (r.get('bad_grasp_force', 0), sent.get('grasp_force non-finite', 0))
    ok = all(got == want and want > 0 for got, want in expect.values())
    clean = all(rej.get(f'arm_{a}', {}).get(k, 0) == 0 for a in other for k in ('bad_joint_state', 'bad_wrench'))
    return _row(fault, 'rejections counted / injected: ' + ', '.join(f'{k} {g}/{w}' for k, (g, w) in expect.items()),
                'every injected bad message counted once per subscriber, none on the other arm',
                ok and clean, {k: list(v) for k, v in expect.items()})
