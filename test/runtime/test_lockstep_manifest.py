"""Tick manifests (coop_teleop_runtime.lockstep): what they carry survives the message, and a
malformed one is refused with a reason, never half-read."""

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import BadMessage
from coop_teleop_runtime.lockstep import digest, manifest_from_msg, manifest_msg


def test_a_manifest_keeps_the_tick_and_every_digest_per_topic():
    raw = serialize_message(UInt8MultiArray(data=bytes(range(64))))
    lists = [[digest(raw), digest(raw)], [], [0, 2**32 - 1], [], [], [7]]    # repeats kept: a duplicated packet
    t = 123_456 * 1_000_000                                                  # tick 123456 of 1 ms
    assert manifest_from_msg(manifest_msg(t, lists), len(lists)) == (t, lists)


def test_the_delivered_manifest_names_every_relay_output_topic_once():
    delivered = topics.MANIFEST_TOPICS['delivered']
    assert sorted(delivered) == sorted(dst for _, _, _, dst in topics.relay_routes())
    for direction, names in topics.SEND_ORDER.items():
        sent = topics.MANIFEST_TOPICS[direction]
        assert [s.rsplit('/', 1)[1] for s in sent] == list(names)


@pytest.mark.parametrize('data', [[], [0.001], [0.001, 2, 5.0], [0.001, 1.5, 3.0, 0, 0, 0, 0, 0],
                                  [0.001, 0, 0, 0, 0, 0, 0, 9.0], [-1.0, 0, 0, 0, 0, 0, 0], [0.001, -1, 0, 0, 0, 0, 0]])
def test_a_malformed_manifest_is_refused(data):
    with pytest.raises(BadMessage):
        manifest_from_msg(Float64MultiArray(data=data), 6)
