"""Fault cases of the transport: what the stack guarantees when things go wrong.

``run_faults(out_dir, quick)`` runs five cases and returns one row per check,
``{fault, measured, bound, passed}`` (``coop-teleop faults`` prints them as a
table and writes ``faults.json``):

a. **Link outage** (``transport_outage``: both directions down for 2 s
   mid-transport). Closed-loop behaviour only, so it runs on the ROS-free loop
   (:func:`coop_teleop_bringup.floor.run_floor`, bit-for-bit equal to the
   graph), with the world and the arm controllers wrapped to record the
   plant's ground truth and the controllers' diagnostics. Checks: the object
   stays put once the slaves stop; no contact is released; the contact force
   stays below twice the desired grasp force; when the link returns, neither
   the desired velocity the slaves apply nor the object velocity jumps more
   from one tick to the next than in normal operation; no energy is created.
b. **Bad network** (``transport_bad_network``: 20 % bursty loss, 10 %
   duplication, 20-200 ms reordering delay), also on the ROS-free loop: no
   release, no energy created, each direction receives (plus what the sender
   booked back from acknowledgements) at most what was sent, and the tanks do
   not starve (lowest level >= 0.1 J).
c. **Numerical faults through ROS** (the node graph, a few seconds): an
   injector node publishes NaN/inf sensor messages on an arm's
   ``joint_states`` and ``wrench`` topics, NaN/inf commands on the
   slave-side channel topics (``/coop_teleop/slave_rx/twist``,
   ``.../grasp_force``: what the slaves receive from the relay) and absurd but
   finite commands (1e6 N grasp force, 100 m/s velocity). Checks: every
   ``effort_command`` published is finite (heard by the injector and read back
   from the recorded bag), the applied torques of the recorded joint states
   are finite, the velocity and grasp force the slaves apply stay within
   ``controller.max_velocity`` / ``max_grasp_force_N``, and the rejections
   are counted in ``summary['rejections']``.
d. **A slave tank restart** (:func:`tank_restart_case`), on the ROS-free loop: the tank
   dies, the plant brakes the arms, a new tank joins empty and brakes them until it is
   filled, then blends its commands in. (Killing real node processes, with the detection
   times, is ``test/faults/test_node_death.py``.)
e. **Intruders** (:func:`intruder_case`), through the node graph: foreign publishers on three
   command topics that ``security.allowed_publishers`` guards; nothing of them is applied.
"""

from __future__ import annotations

import json
from pathlib import Path
from unittest import mock

import numpy as np

from coop_teleop_channel.tank_port import EnergyPacketError
from coop_teleop_description.scenario import load_scenario

from . import analysis
from . import floor as floor_module

# Tolerance of "no larger step than in normal operation": the largest tick-to-tick
# step in the recovery window may exceed the normal one by this factor. Normal
# steps of the desired velocity are the operator's smooth hand motion (~1e-5 m/s
# per tick) and those of the object velocity are set by the 0.1 N force-sensor
# noise acting through the force loop, both random: 10 % covers the spread of a
# maximum over a few seconds of samples, while a real jump (the ~2e-2 m/s of
# switching the commanded velocity on at once) is a factor ~1000 larger.
STEP_TOLERANCE = 1.10
OUTAGE_SETTLE_S = 0.5       # after outage start + command_timeout_s: the slaves have stopped
RECOVERY_WINDOW_S = 1.0     # "when the link returns": [outage end, outage end + this]
STARTUP_S = 1.0             # the first second (grasp 2 N -> 10 N, first command) is not "normal"

CASES = {
    # name: (scenario, full overrides, quick overrides)
    'outage': ('transport_outage', [], ['duration_s=6.5',
                                        'channel.master_to_slave.outages=[[3.0, 5.0]]',
                                        'channel.slave_to_master.outages=[[3.0, 5.0]]']),
    'bad_network': ('transport_bad_network', [], ['duration_s=6.0']),
    'numerical': ('transport_base', ['duration_s=4.0'], ['duration_s=2.0']),
    'tank_restart': ('transport_base', [], []),       # durations in tank_restart_case
    'intruder': ('transport_base', [], []),           # durations in intruder_case
}


# ---------------------------------------------------------------------- recording floor
class _RecordingWorld:
    """Delegates to a world; records its ground truth each time the loop reads the sensors."""

    def __init__(self, world) -> None:
        self._w = world
        self.rows = []

    def __getattr__(self, name):
        return getattr(self._w, name)

    def sensors(self):
        g = self._w.ground_truth()
        names = list(g['released'])
        self.rows.append({'t': float(g['t']), 'p_o': g['object_position'], 'v_o': g['object_velocity'],
                          'f': np.array([np.linalg.norm(g['force_true'][a]) for a in names]),
                          'dn': np.array([g['normal_deformation'][a] for a in names]),
                          'released': any(g['released'].values()) or any(g['ever_released'].values())})
        return self._w.sensors()


class _RecordingController:
    """Delegates to an arm controller; records (t, diagnostics) of every step."""

    def __init__(self, ctrl) -> None:
        self._c = ctrl
        self.rows = []
        self.rejected = 0

    def __getattr__(self, name):
        return getattr(self._c, name)

    def step(self, t_ns, q, dq, *args):
        try:
            out = self._c.step(t_ns, q, dq, *args)
        except ValueError:
            # what the arm controller node does when the control law cannot run
            # (e.g. a singular Jacobian after the grasp is lost): count it and hold
            self.rejected += 1
            return self._c.hold(q, dq)
        if out[2] is not None:
            self.rows.append(np.concatenate([[t_ns * 1e-9], out[2]]))
        return out


def recorded_floor(scenario: dict) -> dict:
    """run_floor(scenario) unchanged, plus the world's ground truth and the controllers' diagnostics.

    The wrappers only read: the numbers are those of run_floor (and so of the graph).
    """
    worlds, ctrls = [], {}

    build_world0, build_controller0 = floor_module.build_world, floor_module.build_arm_controller

    def build_world(sc):
        worlds.append(_RecordingWorld(build_world0(sc)))
        return worlds[-1]

    def build_arm_controller(sc, arm):
        ctrls[arm] = _RecordingController(build_controller0(sc, arm))
        return ctrls[arm]

    rejections = {'master': {}, 'slave_tank': {}}

    def guarded(side_cls, who):
        # run_floor passes every delivered energy packet to port.receive and does not
        # catch a rejection; the master node and the slave tank node do (they count it
        # and go on), so the floor is given the nodes' handling here
        def build(sc):
            side = side_cls(sc)
            receive = side.port.receive

            def receive_or_reject(data):
                try:
                    return receive(data)
                except EnergyPacketError as exc:
                    key = f'energy_{exc.reason}'
                    rejections[who][key] = rejections[who].get(key, 0) + 1
                    return 0.0
            side.port.receive = receive_or_reject
            return side
        return build

    with mock.patch.object(floor_module, 'build_world', build_world), \
            mock.patch.object(floor_module, 'build_arm_controller', build_arm_controller), \
            mock.patch.object(floor_module, 'MasterSide', guarded(floor_module.MasterSide, 'master')), \
            mock.patch.object(floor_module, 'SlaveTankSide', guarded(floor_module.SlaveTankSide, 'slave_tank')):
        out = floor_module.run_floor(scenario)
    out['rejections'] = rejections
    rows = worlds[0].rows
    out['truth'] = {'t': np.array([r['t'] for r in rows]), 'p_o': np.array([r['p_o'] for r in rows]),
                    'v_o': np.array([r['v_o'] for r in rows]), 'f': np.array([r['f'] for r in rows]),
                    'dn': np.array([r['dn'] for r in rows]),
                    'released': bool(any(r['released'] for r in rows))}
    out['diag'] = {}
    for arm, c in ctrls.items():
        d = np.array(c.rows)
        out['diag'][arm] = analysis.diagnostics_blocks(d, c.layout)
        if c.rejected:
            rejections[f'arm_{arm}'] = {'controller_input': c.rejected}
    return out


def _row(fault: str, measured: str, bound: str, passed: bool, value=None) -> dict:
    return {'fault': fault, 'measured': measured, 'bound': bound, 'passed': bool(passed), 'value': value}


def _timeseries(run_dir: Path, name: str) -> np.ndarray:
    """A run's ``timeseries/<name>.csv`` (header skipped)."""
    return np.loadtxt(Path(run_dir) / 'timeseries' / f'{name}.csv', delimiter=',', skiprows=1, ndmin=2)


def _desired_peaks(run_dir: Path, sc: dict, arms: list[str]) -> tuple[float, float]:
    """(largest |pdot_o^d|, largest |f^d|) the arm controllers applied, from their diagnostics."""
    from coop_teleop_slave.transport_control import TransportArmController
    v_peak = f_peak = 0.0
    for a in arms:
        blocks = analysis.diagnostics_blocks(_timeseries(run_dir, f'arm_{a}_diagnostics'),
                                             TransportArmController.from_scenario(sc, a).layout)
        v_peak = max(v_peak, float(np.linalg.norm(blocks['pdot_o_d'], axis=1).max()))
        f_peak = max(f_peak, float(np.linalg.norm(blocks['f_d'], axis=1).max()))
    return v_peak, f_peak


def _max_step(x: np.ndarray, sel: np.ndarray) -> float:
    """Largest tick-to-tick step (norm) of x over the steps ending at the selected ticks."""
    steps = np.linalg.norm(np.diff(x, axis=0), axis=1)
    s = sel[1:]
    return float(steps[s].max()) if np.any(s) else 0.0


# ---------------------------------------------------------------------- case a
def outage_case(quick: bool = False) -> tuple[list[dict], dict]:
    name, full, short = CASES['outage']
    sc = load_scenario(name, short if quick else full)
    outages = [tuple(w) for w in (sc['channel']['master_to_slave'].get('outages') or [])]
    if len(outages) != 1 or outages != [tuple(w) for w in sc['channel']['slave_to_master'].get('outages', [])]:
        raise ValueError(f'{name}: expected one outage window, the same in both directions')
    t0, t1 = outages[0]
    timeout = float(sc['controller']['command_timeout_s'])
    fl = recorded_floor(sc)
    tr = fl['truth']
    t = tr['t']
    fault = f'link outage {t1 - t0:g} s ({t0:g}-{t1:g} s), floor'
    rows = []
    # the slaves have stopped: object displacement over [t0 + timeout + settle, t1]
    held = (t >= t0 + timeout + OUTAGE_SETTLE_S) & (t <= t1)
    p = tr['p_o'][held]
    disp = float(np.linalg.norm(p - p[0], axis=1).max())
    rows.append(_row(fault, f'object displacement {t0 + timeout + OUTAGE_SETTLE_S:g}-{t1:g} s: '
                     f'{disp * 100:.3f} cm', '< 1 cm', disp < 0.01, disp))
    min_dn = float(tr['dn'].min())
    rows.append(_row(fault, f'contact released: {tr["released"]} (min normal deformation {min_dn * 1e3:.2f} mm)',
                     'never released', (not tr['released']) and min_dn > 0.0, min_dn))
    f_d = float(sc['master']['operator']['grasp_force_N']) * float(sc['operator'].get('grasp_scale', 1.0))
    f_max = float(tr['f'].max())
    rows.append(_row(fault, f'max contact force (plant, true) {f_max:.2f} N', f'< 2 x {f_d:g} N = {2 * f_d:g} N',
                     f_max < 2 * f_d, f_max))
    # steps on the return of the link against normal operation (same run)
    # normal operation: the same run before the outage (after the start-up transient); the
    # time after the outage is no reference, since whatever the outage did (e.g. a lost
    # grasp) would inflate it and hide a jump on the return of the link
    rec_o = (t >= t1) & (t <= t1 + RECOVERY_WINDOW_S)
    norm_o = (t >= STARTUP_S) & (t < t0)
    s_rec = s_norm = 0.0
    for d in fl['diag'].values():       # each arm on its own ticks (a held tick has no diagnostics)
        td = d['t']
        rec_d = (td >= t1) & (td <= t1 + RECOVERY_WINDOW_S)
        norm_d = (td >= STARTUP_S) & (td < t0)
        s_rec = max(s_rec, _max_step(d['pdot_o_d'], rec_d))
        s_norm = max(s_norm, _max_step(d['pdot_o_d'], norm_d))
    steps = [('desired velocity the slaves apply', s_rec, s_norm),
             ('object velocity', _max_step(tr['v_o'], rec_o), _max_step(tr['v_o'], norm_o))]
    for label, s_rec, s_norm in steps:
        rows.append(_row(fault, f'max tick step of {label} on return {s_rec:.3g} m/s (normal {s_norm:.3g})',
                         f'<= {STEP_TOLERANCE:g} x normal', s_rec <= STEP_TOLERANCE * s_norm, [s_rec, s_norm]))
    p_ = analysis.passivity(fl['tank_master'], fl['tank_slave'])
    rows.append(_row(fault, f'max_created_J {p_["max_created_J"]:.3g}', '<= 1e-9', p_['max_created_J'] <= 1e-9,
                     p_['max_created_J']))
    return rows, {'passivity': p_, 'outage_s': [t0, t1], 'duration_s': sc['duration_s'],
                  'rejections': fl['rejections']}


# ---------------------------------------------------------------------- case b
def bad_network_case(quick: bool = False) -> tuple[list[dict], dict]:
    name, full, short = CASES['bad_network']
    sc = load_scenario(name, short if quick else full)
    fl = recorded_floor(sc)
    tr = fl['truth']
    c = sc['channel']['master_to_slave']
    fault = (f'bad network {sc["duration_s"]:g} s (GE loss '
             f'{c["p_good_to_bad"] / (c["p_good_to_bad"] + c["p_bad_to_good"]):.0%}, dup {c["duplicate_p"]:.0%}, '
             f'{c["delay_s"] * 1e3:g}-{c["delay_max_s"] * 1e3:g} ms reorder), floor')
    rows = []
    min_dn = float(tr['dn'].min())
    rows.append(_row(fault, f'contact released: {tr["released"]} (min normal deformation {min_dn * 1e3:.2f} mm)',
                     'never released', (not tr['released']) and min_dn > 0.0, min_dn))
    p = analysis.passivity(fl['tank_master'], fl['tank_slave'])
    rows.append(_row(fault, f'max_created_J {p["max_created_J"]:.3g}', '<= 1e-9', p['max_created_J'] <= 1e-9,
                     p['max_created_J']))
    sent, recv, back = p['energy_sent_J'], p['energy_received_J'], p['energy_reclaimed_J']
    for src, dst in (('master', 'slave'), ('slave', 'master')):
        # what the peer acknowledged as lost (or refused as overtaken) went back to the sender
        rows.append(_row(fault, f'energy {src}->{dst}: received {recv[dst]:.4f} J + booked back {back[src]:.4f} J '
                                f'of {sent[src]:.4f} J sent', 'received + booked back <= sent',
                         recv[dst] + back[src] <= sent[src] + 1e-9, [recv[dst], back[src], sent[src]]))
    low = min(p['min_tank_level_J'].values())
    rows.append(_row(fault, f'lowest tank level {low:.3f} J (lost energy is booked back, the tanks do not starve)',
                     '>= 0.1 J', low >= 0.1, low))
    rej = fl['rejections']
    dup = {who: sum(v for k, v in r.items() if k in ('energy_REPLAYED', 'energy_STALE')) for who, r in rej.items()}
    rows.append(_row(fault, f'duplicated/late energy packets rejected: master {dup["master"]}, '
                     f'slave tank {dup["slave_tank"]}', '> 0 each (duplicates arrive and are refused)',
                     dup['master'] > 0 and dup['slave_tank'] > 0, dup))
    return rows, {'passivity': p, 'duration_s': sc['duration_s'], 'rejections': rej,
                  'min_tank_level_J': p['min_tank_level_J']}


# ---------------------------------------------------------------------- case d
TANK_DEATH_S = (0.6, 0.9)    # the slave tank dies, a new one joins the running loop [s]


def _object_series(fl: dict):
    o = fl['object']                         # run_floor(record_object=True): [t, p_o, pdot_o, deformations]
    return o[:, 0], o[:, 4:7], o[:, 7:]


def tank_restart_case(quick: bool = False) -> tuple[list[dict], dict]:
    """d. The slave tank dies and a new one joins (``floor.run_floor(tank_death=...)``).

    Twice: with transport_base as it is (the dead tank's energy is gone with it, the tanks
    settle below E_d, so the new tank keeps the arms braked) and with 10 J in the master tank
    (the new tank fills to E_d and blends its commands in). Checks: the new tank brings no
    energy in, the braked arms keep the object still and the grasp, no contact is released,
    the transport resumes and its restart is no sharper than the same run's start from rest.
    """
    dies, restarts = TANK_DEATH_S
    rows, details = [], {}
    settings = ['duration_s=5.0' if quick else 'duration_s=6.0', 'tanks.master.initial_J=10']
    clean = floor_module.run_floor(load_scenario('transport_base', settings), record_object=True)
    _, vc, _ = _object_series(clean)
    cruise = float(np.linalg.norm(vc[-500:], axis=1).mean())     # the transport's speed, without the death
    starved = floor_module.run_floor(load_scenario('transport_base', ['duration_s=2.0' if quick else 'duration_s=3.0']),
                                     tank_death=TANK_DEATH_S, record_object=True)
    t, v, d = _object_series(starved)
    ts = starved['tank_slave']
    late = ts[ts[:, 0] >= restarts]
    F = analysis.F
    fault = f'slave tank dies ({dies:g} s) and restarts ({restarts:g} s), tanks below E_d, floor'
    init, low = float(np.abs(late[:, F['initial_J']]).max()), float(late[:, F['level_J']].min())
    metered = float(np.abs(late[:, F['metered_J']]).max())     # braking all along: the brake is outside the tank
    rows.append(_row(fault, f'restarted tank: initial_J {init:g} J, lowest level {low:.3f} J, '
                     f'metered while braking {metered:g} J', '0 J; >= 0; 0 J',
                     init == 0.0 and low >= 0.0 and metered == 0.0, [init, low, metered]))
    speed = float(np.linalg.norm(v[t > restarts], axis=1).max())
    rows.append(_row(fault, f'max object speed after the restart (arms braked) {speed * 1e3:.2f} mm/s',
                     f'< 0.5 x the transport\'s ({0.5 * cruise * 1e3:.1f} mm/s)', speed < 0.5 * cruise, speed))
    kept = float(d[t > dies].min() / d[t <= dies][-1].min())
    rows.append(_row(fault, f'grasp kept: min normal deformation after the death {kept:.3f} x the one before',
                     '>= 0.9 x', kept >= 0.9, kept))
    details['starved'] = {'final_levels_J': [float(starved['tank_master'][-1, F['level_J']]),
                                             float(ts[-1, F['level_J']])]}

    dead = floor_module.run_floor(load_scenario('transport_base', settings), tank_death=TANK_DEATH_S,
                                  record_object=True)
    t, v, d = _object_series(dead)
    fault = f'slave tank dies ({dies:g} s) and restarts ({restarts:g} s), 10 J in the master tank, floor'
    start = _max_step(vc, np.ones(len(vc), bool))
    step = _max_step(v, t > restarts)
    rows.append(_row(fault, f'max tick step of object velocity after the restart {step:.3g} m/s '
                     f'(the same run\'s start from rest, without the death: {start:.3g})', '<= 2 x the start',
                     step <= 2.0 * start, [step, start]))
    end = float(np.linalg.norm(v[t > t[-1] - 0.5], axis=1).mean())
    # (above the speed without the death: the slaves follow the master's position too, and catch up)
    rows.append(_row(fault, f'object speed over the last 0.5 s {end * 1e3:.2f} mm/s (transport resumed)',
                     f'> 0.75 x without the death ({0.75 * cruise * 1e3:.1f} mm/s)', end > 0.75 * cruise, end))
    min_dn = float(d.min())
    rows.append(_row(fault, f'min normal deformation {min_dn * 1e3:.2f} mm', 'never released (> 0)', min_dn > 0.0,
                     min_dn))
    details['resumed'] = {'step': step, 'start_step': start, 'end_speed': end, 'speed_without_death': cruise}
    return rows, details


# ---------------------------------------------------------------------- case c
def _injector_factory(arm: str, arms: list[str], store: list, absurd: bool = True):
    """An extra node for runner.run: bad input on one arm's sensors and the slaves' command topics."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from coop_teleop_msgs import topics

    nan, inf = float('nan'), float('inf')

    class Injector(Node):
        def __init__(self, context, arms):
            super().__init__('fault_injector', context=context)
            q = topics.PUBLISH_QOS
            self.joints = self.create_publisher(JointState, topics.arm_topic(arm, 'joint_states'), q)
            self.wrench = self.create_publisher(WrenchStamped, topics.arm_topic(arm, 'wrench'), q)
            self.twist = self.create_publisher(TwistStamped, topics.channel_topic(topics.SLAVE_RX, 'twist'), q)
            self.grasp = self.create_publisher(WrenchStamped, topics.channel_topic(topics.SLAVE_RX, 'grasp_force'),
                                               q)
            self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)
            self.efforts = {a: [] for a in arms}
            for a in arms:
                self.create_subscription(Float64MultiArray, topics.arm_topic(a, 'effort_command'),
                                         lambda m, a=a: self.efforts[a].append(list(m.data)), topics.CONTROL_QOS)
            self.k = 0
            self.sent = {}

        def count(self, what):
            self.sent[what] = self.sent.get(what, 0) + 1

        def on_clock(self, msg):
            self.k += 1
            k = self.k
            if k < 200:                       # let the grasp build up first
                return
            if k % 7 == 0:                    # non-finite sensor readings
                bad = (nan, inf, -inf)[k // 7 % 3]
                js = JointState(name=[f'{arm}_j{i}' for i in range(3)], position=[0.0, bad, 0.0],
                                velocity=[0.0, 0.0, 0.0], effort=[0.0, 0.0, 0.0])
                js.header.stamp = msg.clock
                self.joints.publish(js)
                self.count('joint_states non-finite')
                # (no mis-sized joint states: the nodes reject them, but the recorder keeps
                # every message of the topic and analysis.joint_series cannot stack a
                # ragged series, so the run's summary would fail)
                w = WrenchStamped()
                w.header.stamp = msg.clock
                w.wrench.force.x, w.wrench.force.y = bad, 1.0
                self.wrench.publish(w)
                self.count('wrench non-finite')
            if k % 11 == 0:                   # non-finite commands, as the slaves receive them
                tw = TwistStamped()
                tw.header.stamp = msg.clock
                tw.twist.linear.x = nan if k % 2 else inf
                self.twist.publish(tw)
                self.count('twist non-finite')
                g = WrenchStamped()
                g.header.stamp = msg.clock
                g.wrench.force.x = inf if k % 2 else nan
                self.grasp.publish(g)
                self.count('grasp_force non-finite')
            if absurd and k % 13 == 0:        # absurd but finite commands
                tw = TwistStamped()
                tw.header.stamp = msg.clock
                tw.twist.linear.x, tw.twist.linear.y = 100.0, -100.0
                self.twist.publish(tw)
                self.count('twist 100 m/s')
                g = WrenchStamped()
                g.header.stamp = msg.clock
                g.wrench.force.x = 1e6
                self.grasp.publish(g)
                self.count('grasp_force 1e6 N')

    def extra(context):
        store.append(Injector(context, arms))
        return store

    return extra


def numerical_case(out_dir: Path, quick: bool = False, progress: bool = False, absurd: bool = True) -> tuple[list[dict], dict]:
    from coop_teleop_msgs import topics
    from coop_teleop_slave.reflection import slave_arms

    from .bagio import open_bag
    from .runner import run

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
    fault = f'NaN/inf/absurd input on {target} sensors + slave_rx commands, {sc["duration_s"]:g} s, graph'
    rows = []
    # effort_command: heard live and read back from the bag
    heard = [np.array(v, dtype=float) for a in arms for v in inj.efforts[a]]
    bag = open_bag(out / 'bag')
    recorded = [np.array(list(m.data), dtype=float) for a in arms
                for _, m in bag(topics.arm_topic(a, 'effort_command'))]
    n_ticks = int(round(sc['duration_s'] / sc['dt_s']))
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
    vmax = float(sc['controller']['max_velocity'])
    gmax = float(sc['controller']['max_grasp_force_N'])
    v_peak, g_peak = _desired_peaks(out, sc, arms)
    rows.append(_row(fault, f'max desired velocity applied {v_peak:.4g} m/s (100 m/s injected)',
                     f'<= max_velocity {vmax:g} m/s', v_peak <= vmax * (1 + 1e-12), v_peak))
    rows.append(_row(fault, f'max desired contact force applied {g_peak:.4g} N (1e6 N injected)',
                     f'<= max_grasp_force_N {gmax:g} N', g_peak <= gmax * (1 + 1e-12), g_peak))
    rej = summary['rejections']
    arm_rej = rej.get(f'arm_{target}', {})
    tank_rej = rej.get('slave_tank', {})
    other = [a for a in arms if a != target]
    expect = {
        f'arm_{target}.bad_joint_state': (arm_rej.get('bad_joint_state', 0),
                                          inj.sent.get('joint_states non-finite', 0)),
        f'arm_{target}.bad_wrench': (arm_rej.get('bad_wrench', 0), inj.sent.get('wrench non-finite', 0)),
        'slave_tank.bad_joint_state': (tank_rej.get('bad_joint_state', 0),
                                       inj.sent.get('joint_states non-finite', 0)),
        'slave_tank.bad_wrench': (tank_rej.get('bad_wrench', 0), inj.sent.get('wrench non-finite', 0)),
    }
    for a in arms:
        r = rej.get(f'arm_{a}', {})
        expect[f'arm_{a}.bad_master_twist'] = (r.get('bad_master_twist', 0), inj.sent.get('twist non-finite', 0))
        expect[f'arm_{a}.bad_grasp_force'] = (r.get('bad_grasp_force', 0), inj.sent.get('grasp_force non-finite', 0))
    ok = all(got == want and want > 0 for got, want in expect.values())
    clean = all(rej.get(f'arm_{a}', {}).get(k, 0) == 0 for a in other for k in ('bad_joint_state', 'bad_wrench'))
    rows.append(_row(fault, 'rejections counted / injected: ' + ', '.join(f'{k} {g}/{w}' for k, (g, w)
                                                                          in expect.items()),
                     'every injected bad message counted once per subscriber, none on the other arm',
                     ok and clean, {k: list(v) for k, v in expect.items()}))
    p = summary['passivity']
    rows.append(_row(fault, f'max_created_J {p["max_created_J"]:.3g}; contact released: '
                     f'{summary["metrics"]["contact_released"]}', '<= 1e-9, never released',
                     p['max_created_J'] <= 1e-9 and not summary['metrics']['contact_released'], p['max_created_J']))
    return rows, {'rejections': rej, 'injected': inj.sent, 'passivity': p, 'out_dir': str(out)}


# ---------------------------------------------------------------------- case e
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
    from coop_teleop_msgs.node_support import PublisherGuard
    from coop_teleop_slave.reflection import slave_arms

    from .runner import run

    sc = load_scenario('transport_base')
    arms = [a for a, _ in slave_arms(sc)]
    n = len(sc['arms'][0]['q0'])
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


# ---------------------------------------------------------------------- all
def run_faults(out_dir, quick: bool = False, cases=('outage', 'bad_network', 'numerical', 'tank_restart', 'intruder'),
               progress: bool = False) -> list[dict]:
    """Run the fault cases; returns the table rows and writes ``out_dir/faults.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows, details = [], {}
    for case in cases:
        if case == 'outage':
            r, det = outage_case(quick)
        elif case == 'bad_network':
            r, det = bad_network_case(quick)
        elif case == 'numerical':
            r, det = numerical_case(out, quick, progress=progress)
        elif case == 'tank_restart':
            r, det = tank_restart_case(quick)
        elif case == 'intruder':
            r, det = intruder_case(out, quick, progress=progress)
        else:
            raise ValueError(f'unknown fault case {case!r}; cases: {list(CASES)}')
        for row in r:
            row['case'] = case
        rows += r
        details[case] = det
    (out / 'faults.json').write_text(json.dumps({'quick': quick, 'rows': rows, 'details': details},
                                                indent=2, default=_json_default) + '\n')
    return rows


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def format_table(rows: list[dict]) -> str:
    head = ('fault', 'what was measured', 'bound', 'pass/fail')
    body = [(r['fault'], r['measured'], r['bound'], 'PASS' if r['passed'] else 'FAIL') for r in rows]
    widths = [max(len(x[i]) for x in [head] + body) for i in range(4)]
    line = lambda cells: '| ' + ' | '.join(c.ljust(w) for c, w in zip(cells, widths)) + ' |'  # noqa: E731
    sep = '|' + '|'.join('-' * (w + 2) for w in widths) + '|'
    return '\n'.join([line(head), sep] + [line(b) for b in body])
