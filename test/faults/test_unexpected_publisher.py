"""Commands from an unexpected publisher are ignored when the scenario names the allowed ones.

Real rclpy nodes over Fast DDS, each in its own context (its own DDS participant, as in
separate processes). rclpy Jazzy gives no publisher id per sample, so the guard is
fail-safe: while a foreign node publishes on a guarded topic, every sample on it is
ignored, the allowed publisher's too; when the foreign node is gone the allowed
publisher's samples pass again. Then the same through the transport graph: an intruder
on ``slave_rx/twist`` does not reach the arm controllers when the relay is named.
"""

import itertools
import time

import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

import worker_resources

from coop_teleop_bringup import faults, runner
from coop_teleop_bringup.faults import clock_intruder
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_runtime.node_support import PublisherGuard, RejectionCounter, guarded_subscription

TOPIC = topics.arm_topic('left', 'effort_command')
SCENARIO = load_scenario('transport_base', ['security.allowed_publishers={"%s": [relay]}' % TOPIC])
_DOMAINS = itertools.count()


def fresh_domain():
    """A DDS domain of its own for each graph of this file: the participants of an earlier graph in
    this process linger in discovery for a while, first under no node name, and such a writer makes a
    guarded topic untrusted (fail-safe), which would disturb the next graph. Held by this process
    (worker_resources.domain)."""
    return worker_resources.domain(1 + (runner.private_domain_id() - 1 + 17 * next(_DOMAINS)) % 101)


class Consumer(Node):
    """Records, in arrival order, every sample and whether the guard let it through."""

    def __init__(self, context):
        super().__init__('consumer', context=context)
        self.rejections = RejectionCounter(self)
        self.guard = PublisherGuard(self, TOPIC, ['relay'])
        self.arrivals = []                      # (value, accepted)
        sub = self.create_subscription(Float64MultiArray, TOPIC, self.on_msg, topics.CONTROL_QOS,
                                       event_callbacks=self.guard.event_callbacks())
        self.guard.subscription = sub
        # the same through the helper the nodes use: only what the guard lets through
        self.helped = []
        guarded_subscription(self, SCENARIO, Float64MultiArray, TOPIC, lambda m: self.helped.append(m.data[0]),
                             topics.CONTROL_QOS)

    def on_msg(self, msg):
        self.arrivals.append((msg.data[0], self.guard.accept()))


class Graph:
    """A consumer spun on the test's executor, and publishers in contexts of their own."""

    def __init__(self, spin):
        self.spin = spin
        self.consumer = spin.add(Consumer(spin.context))
        self.publishers = {}

    def add_publisher(self, key, node_name):
        node = rclpy.create_node(node_name, context=self.spin.new_context())
        self.publishers[key] = (node, node.create_publisher(Float64MultiArray, TOPIC, topics.PUBLISH_QOS))

    def remove_publisher(self, key):
        node, _ = self.publishers.pop(key)
        ctx = node.context
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)

    def pump(self, values, until, timeout=30.0):
        """Publish one sample per publisher (values[key](i)) every ~2 ms and spin, until ``until()``
        (True) or ``timeout`` wall seconds (False): a bound for a loaded machine, not a rate."""
        end = time.monotonic() + timeout
        for i in itertools.count():
            for key, (_, pub) in self.publishers.items():
                pub.publish(Float64MultiArray(data=[float(values[key](i))]))
            self.spin.spin_for(0.002, step=0.002)
            if until():
                return True
            if time.monotonic() > end:
                return False

    def close(self):
        for key in list(self.publishers):
            self.remove_publisher(key)


@pytest.fixture
def graph(make_ros):
    g = Graph(make_ros(fresh_domain()))
    yield g
    g.close()


RELAY = {'relay': lambda i: 1.0 + i}                        # positive
WITH_INTRUDER = dict(RELAY, intruder=lambda i: -1.0 - i)    # negative: told apart sample by sample


def accepted(c, start=0):
    return [v for v, ok in c.arrivals[start:] if ok]


def test_an_intruder_silences_the_topic_until_it_is_gone(graph):
    c = graph.consumer
    graph.add_publisher('relay', 'relay')
    assert graph.pump(RELAY, until=lambda: len(accepted(c)) >= 50), 'the allowed publisher never got through'
    assert all(v > 0 for v in accepted(c)) and c.guard.trusted
    # (until the graph knows the relay's node its samples are ignored too: counted already)
    rejected_before = c.rejections.counts[PublisherGuard.REASON]

    start = len(c.arrivals)
    graph.add_publisher('intruder', 'intruder')                  # publishes from its first pump on
    assert graph.pump(WITH_INTRUDER, until=lambda: sum(v < 0 for v, _ in c.arrivals[start:]) >= 200), \
        'the intruder\'s samples never arrived'
    phase = c.arrivals[start:]
    first = next(k for k, (v, _) in enumerate(phase) if v < 0)
    assert not any(ok for v, ok in phase if v < 0), 'an intruder sample was accepted'
    assert not any(ok for _, ok in phase[first:]), 'a sample was accepted after the intruder\'s first'
    assert sum(v > 0 for v, _ in phase[first:]) > 50             # the relay's samples were there, and ignored
    assert c.rejections.counts[PublisherGuard.REASON] - rejected_before >= len(phase) - first
    assert c.guard.foreign == ('/intruder',) and not c.guard.trusted

    graph.remove_publisher('intruder')
    start = len(c.arrivals)
    assert graph.pump(RELAY, until=lambda: len(accepted(c, start)) >= 50), 'the relay never got through again'
    assert all(v > 0 for v in accepted(c, start)) and c.guard.trusted
    assert [trusted for _, trusted, _ in c.guard.events] == [True, False, True]
    # the helper's subscription: exactly the same decisions, nothing of the intruder
    assert c.helped and all(v > 0 for v in c.helped)


def test_a_node_name_is_no_authentication(graph):
    """The documented limit: a node that takes the allowed name is trusted (HMAC and SROS2 authenticate)."""
    c = graph.consumer
    graph.add_publisher('relay', 'relay')
    graph.add_publisher('impostor', 'relay')
    values = dict(RELAY, impostor=lambda i: -1.0 - i)
    assert graph.pump(values, until=lambda: sum(ok for v, ok in c.arrivals if v < 0) >= 10)
    assert c.guard.trusted and c.guard.foreign == ()


# ---------------------------------------------------------------- the transport graph

TWIST = topics.channel_topic(topics.SLAVE_RX, 'twist')
ALLOW_RELAY = f'security.allowed_publishers.{TWIST}=[relay]'
DESIRED_SPEED = 0.1 * np.pi / 16            # |pdot_o^d| of transport_base
INTRUDER_TWIST = [0.5, 0.0, 0.0]            # m/s: 25 x the desired speed (the controllers clip it to 0.2)


def twist_intruder():
    """Every tick a large twist on slave_rx/twist, stamped ahead of the relay's."""
    from geometry_msgs.msg import TwistStamped

    from coop_teleop_msgs.convert import twist_msg
    return clock_intruder(TwistStamped, TWIST, lambda t: twist_msg(INTRUDER_TWIST, t + 10**9))


def force_intruder():
    """From t = FORCE_INTRUDER_NS on, every tick 50 N on the master's guarded reflected-force topic."""
    from geometry_msgs.msg import WrenchStamped

    from coop_teleop_msgs.convert import wrench_msg
    return clock_intruder(WrenchStamped, REFLECTED, lambda t: wrench_msg([50.0, 50.0, 50.0], t),
                          from_ns=FORCE_INTRUDER_NS, name='intruder_force')


def csv(path):
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


CLEAN_S = 0.5               # the relay named, no intruder: compared with the shared run's first CLEAN_S
REFLECTED = topics.channel_topic(topics.MASTER_RX, 'reflected_force')
FORCE_INTRUDER_NS = 150_000_000


@pytest.fixture(scope='module')
def transport_runs(tmp_path_factory, transport_base_run):
    """transport_base: as it is (the suite's shared 1 s run); the relay named and no intruder
    (CLEAN_S); 1 s with the twist intruder and the allow list (and, on the master's side, a
    reflected-force intruder from 0.15 s, its relay named too); 1 s with the twist intruder only."""
    base_folder, base_summary = transport_base_run
    assert base_summary['scenario_overrides'] == ['duration_s=1.0']
    out = {'baseline': dict(summary=base_summary, folder=base_folder)}
    guard_force = f'security.allowed_publishers.{REFLECTED}=[relay]'
    for key, settings, attacks in (('clean', [f'duration_s={CLEAN_S}', ALLOW_RELAY], ()),
                                   ('guarded', ['duration_s=1.0', ALLOW_RELAY, guard_force],
                                    (twist_intruder(), force_intruder())),
                                   ('open', ['duration_s=1.0'], (twist_intruder(),))):
        folder = tmp_path_factory.mktemp(key)

        def extra(context, attacks=attacks):
            return [node for factory, _ in attacks for node in factory(context)]
        summary = runner.run('transport_base', folder, settings, progress=False, plots=False,
                             bag=False, snapshots=False, extra_nodes=extra if attacks else None,
                             domain_id=fresh_domain())
        obj = csv(folder / 'timeseries/object.csv')
        desired = {arm: csv(folder / f'timeseries/arm_{arm}_diagnostics.csv')[:, 10:12] for arm in ('right', 'left')}
        out[key] = dict(summary=summary, folder=folder, speed=np.linalg.norm(obj[:, 4:6], axis=1), vx=obj[:, 4],
                        desired=desired, intruders=[store[0] for _, store in attacks])
        out[key]['sent'] = out[key]['intruders'][0].sent if attacks else 0
    return out


def unexpected(summary):
    return {node: c.get(PublisherGuard.REASON, 0) for node, c in summary['rejections'].items()}


def test_with_the_relay_named_and_no_intruder_the_run_is_unchanged(transport_runs):
    """Bit for bit the shared run's first CLEAN_S (a run's first ticks do not depend on its
    length: lockstep, the same seed). At 0.5 s the controllers' desired speed, ramping in, is
    0.13 x the desired 0.0196 m/s (measured; bound 0.1 x)."""
    run, base = transport_runs['clean'], transport_runs['baseline']
    assert not any(unexpected(run['summary']).values())
    for arm, d in run['desired'].items():           # the master's command reached the controllers (ramping in)
        assert np.linalg.norm(d[-1]) > 0.1 * DESIRED_SPEED, arm
    n = round(CLEAN_S * 1000)
    for name in ('tank_master', 'tank_slave', 'arm_right_joints', 'arm_left_joints', 'object'):
        a, b = (csv(r['folder'] / f'timeseries/{name}.csv') for r in (run, base))
        assert a.shape[0] >= n - 50 and b.shape[0] >= 2 * n - 50, name
        np.testing.assert_array_equal(a, b[:a.shape[0]], err_msg=name)


def test_the_intruder_reaches_the_controllers_without_the_allow_list(transport_runs):
    run = transport_runs['open']
    assert run['sent'] >= 900
    assert not any(unexpected(run['summary']).values())
    for arm, d in run['desired'].items():
        assert d[-1, 0] > 2 * DESIRED_SPEED, arm                         # the controllers took its twist
    assert run['vx'][-1] > 2 * DESIRED_SPEED                             # and the object followed it


def test_the_intruder_is_ignored_with_the_allow_list(transport_runs):
    run = transport_runs['guarded']
    counts = unexpected(run['summary'])
    assert run['sent'] >= 900
    for arm in ('right', 'left'):
        assert counts[f'arm_{arm}'] >= run['sent'], counts             # every intruder sample, and the relay's
        assert np.abs(run['desired'][arm]).max() < 1e-12, arm            # no command: the arms hold
    assert {node for node, n in counts.items() if n} == {'arm_right', 'arm_left', 'master'}   # master: the force's
    assert run['speed'].max() < DESIRED_SPEED                           # bounded: nothing of the intruder
    assert run['summary']['plant']['missed_ticks'] == 0


def test_the_intruder_fault_case_passes(tmp_path):
    """coop-teleop faults' intruder case (quick): foreign publishers on the slaves' twist, an
    arm's effort_command and the master's reflected force at once; nothing of them is applied
    (the arm is braked after lost_grace_s, not waited on hold_timeout_s per tick)."""
    rows, details = faults.intruder_case(tmp_path, quick=True)
    print(faults.format_table(rows))
    assert len(rows) == 4 and all(r['passed'] for r in rows), [r for r in rows if not r['passed']]
    assert min(details['sent']) >= 900


def test_a_foreign_reflected_force_never_reaches_the_operator(transport_runs):
    """An intruder appears (t = 0.15 s) on the master's guarded reflected-force topic (50 N): the
    master ignores every sample on it and displays no force at all while it is there, not even
    the relay's last one (which would stay on the operator's hand, stale). Judged on the guarded
    run: on the slaves' side its twist intruder holds the arms, the master's side is this one's
    (the relay's reflected force before 0.15 s: 2.87 N there, measured; bound 0.5 N)."""
    run = transport_runs['guarded']
    intruder = run['intruders'][1]
    assert run['summary']['rejections']['master'].get(PublisherGuard.REASON, 0) >= intruder.sent > 200
    ms = csv(run['folder'] / 'timeseries/master_state.csv')
    n = (ms.shape[1] - 1) // 5
    f_cmd = np.abs(ms[:, 1 + 2 * n:1 + 3 * n]).max(axis=1)     # what the master displays, before its tank
    t, t_in = ms[:, 0], intruder.first * 1e-9
    assert f_cmd[t < t_in].max() > 0.5                      # the relay's reflected force was felt before
    assert f_cmd[t > t_in + 0.01].max() == 0.0              # and nothing once the intruder is there
