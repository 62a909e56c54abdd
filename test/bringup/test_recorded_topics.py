"""RecordedTopics without a ROS graph: the messages of a topic are the same whether they are
kept deserialized for the next reader or deserialized for each call (a long run, past
``CACHE_MESSAGES``), and a topic that goes to the bag only is counted, not kept."""

import pytest
from rclpy.serialization import serialize_message

from coop_teleop_bringup.recorder import RecordedTopics
from coop_teleop_msgs.convert import array_msg, clock_msg
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray


def recorded(tmp_path=None, cache=RecordedTopics.CACHE_MESSAGES) -> RecordedTopics:
    rec = RecordedTopics()
    rec.CACHE_MESSAGES = cache
    rec.topic_types = {'/a': Float64MultiArray, '/clock': Clock}
    rec.data = {t: [] for t in rec.topic_types}
    if tmp_path is not None:
        rec.stream_to(tmp_path / 'bag', keep={'/a'})
    for k in range(50):
        rec.record('/a', k, serialize_message(array_msg([k * 0.5, -k])))
        rec.record('/clock', k, serialize_message(clock_msg(k)))
    return rec


def test_messages_are_the_same_kept_or_deserialized_per_call():
    kept, per_call = recorded(), recorded(cache=0)
    a = kept.messages('/a')
    assert a is kept.messages('/a')                                  # deserialized once
    b = per_call.messages('/a')
    assert b is not per_call.messages('/a') and b == per_call.messages('/a')
    assert a == b and [list(m.data) for _, m in a[-1:]] == [[24.5, -49.0]]


def test_a_topic_only_in_the_bag_is_counted_and_its_messages_are_in_the_bag(tmp_path):
    from coop_teleop_bringup.bagio import open_bag
    rec = recorded(tmp_path)
    assert rec.count() == {'/a': 50, '/clock': 50}
    with pytest.raises(LookupError, match='/clock is not kept in memory'):
        rec.messages('/clock')
    rec.bag.close()
    bag = open_bag(tmp_path / 'bag')
    assert bag.count() == {'/a': 50, '/clock': 50}
    assert bag('/a') == rec.messages('/a')
    assert [m.clock.nanosec for _, m in bag('/clock')] == list(range(50))
