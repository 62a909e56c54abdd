"""A forged stream of large energy packets cannot destabilise the loop when the tanks sign theirs.

The transport runs through the real node graph with ``security.hmac_key_env`` set and an
attacker node that publishes, every tick, 50 J packets on both channel energy topics as the
tanks receive them (``slave_rx/energy``, ``master_rx/energy``): unsigned ones, ones signed
with a wrong key, and copies of the real master's sender id. Every forged packet must be
rejected and counted, and because a rejected packet changes nothing, the attacked run must be
the clean run, sample for sample: the clean run is the ROS-free loop of the same scenario
(``--engine floor``, the same results folder; the graph equals it bit for bit). The graph runs
with two CPU burners: the lockstep makes that hold whatever the load (the forged packets on the
topics the tanks wait on do not count for the relayed ones). The run is 0.5 s: the equality
holds at every tick and every packet is checked, and 0.5 s carries 3,000 forged packets (six
per tick) among the tanks' own (one every 10 ticks each way).
"""

import numpy as np
import pytest

from cpu_burners import burning

from coop_teleop_bringup import runner

KEY_ENV = 'COOP_TELEOP_TEST_HMAC_KEY'
DURATION_S = 0.5
SETTINGS = [f'duration_s={DURATION_S}', f'security.hmac_key_env={KEY_ENV}']


def attacker(store):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt8MultiArray

    from coop_teleop_channel.tank_port import MASTER_SENDER_ID, SLAVE_SENDER_ID
    from coop_teleop_msgs import topics
    from coop_teleop_msgs.convert import time_ns
    from coop_teleop_msgs.energy_codec import EnergySender

    class Attacker(Node):
        def __init__(self, context):
            super().__init__('energy_attacker', context=context)
            self.pubs = [self.create_publisher(UInt8MultiArray, topics.channel_topic(side, 'energy'),
                                               topics.PUBLISH_QOS) for side in (topics.SLAVE_RX, topics.MASTER_RX)]
            # forged senders: no key, a wrong key, and the real tanks' ids (far ahead in sequence)
            self.senders = [EnergySender(99), EnergySender(MASTER_SENDER_ID, key=b'not the key', first_seq=2**62),
                            EnergySender(SLAVE_SENDER_ID, first_seq=2**62)]
            self.sent = 0
            self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)

        def on_clock(self, msg):
            t = time_ns(msg.clock)
            for pub in self.pubs:
                for s in self.senders:
                    pub.publish(UInt8MultiArray(data=s.pack(50.0, t)))
                    self.sent += 1

    def extra(context):
        store.append(Attacker(context))
        return store
    return extra


def load(out, name):
    return np.loadtxt(out / 'timeseries' / f'{name}.csv', delimiter=',', skiprows=1, ndmin=2)


# the attacked run goes with CPU burners: no other xdist worker's test runs beside them
pytestmark = pytest.mark.exclusive


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv(KEY_ENV, 'a shared secret of the two tanks, for this test only')
    try:
        clean = tmp_path_factory.mktemp('clean')
        attacked = tmp_path_factory.mktemp('attacked')
        store = []
        s_clean = runner.run('transport_base', clean, SETTINGS, progress=False, plots=False, bag=False,
                             engine='floor')
        with burning(900):           # a bound only: the burners stop when the run is over
            s_att = runner.run('transport_base', attacked, SETTINGS, progress=False, plots=False, bag=False,
                               extra_nodes=attacker(store))
    finally:
        mp.undo()
    return clean, s_clean, attacked, s_att, store[0].sent


def test_every_forged_packet_is_rejected_and_counted(runs):
    _, s_clean, _, s_att, sent = runs
    assert sent > 1000
    rej = s_att['rejections']
    counted = sum(n for node in ('master', 'slave_tank') for reason, n in rej[node].items()
                  if reason in ('energy_MISSING_HMAC', 'energy_BAD_HMAC'))
    assert counted == sent, rej            # all of them, each one by its reason
    assert rej['master'].get('energy_MISSING_HMAC', 0) > 0 and rej['slave_tank'].get('energy_BAD_HMAC', 0) > 0
    assert s_clean['engine'] == 'floor'
    assert not any(r.startswith('energy_') for node in s_clean['rejections'].values() for r in node)


def test_the_attacked_run_is_the_clean_run(runs):
    clean, s_clean, attacked, s_att, _ = runs
    for name in ('tank_master', 'tank_slave', 'arm_right_joints', 'arm_left_joints', 'object'):
        a, b = load(clean, name), load(attacked, name)
        assert a.shape == b.shape and a.shape[0] >= DURATION_S * 1000, name      # every tick of the run
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert s_att['passivity']['max_created_J'] <= 1e-9
    assert s_att['passivity'] == s_clean['passivity']
