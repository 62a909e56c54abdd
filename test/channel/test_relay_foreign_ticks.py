"""A relay that meets a sender of another graph on its DDS domain (a manifest of a tick far ahead of
its clock, then messages no manifest accounts for) keeps going: its links' time never goes back, the
messages are booked when the link already is, the event is counted (``ahead_of_clock``) and the relay
still answers its clock. Real RelayNode and rclpy publishers in one process."""

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from geometry_msgs.msg import TwistStamped
from rosgraph_msgs.msg import Clock

from coop_teleop_channel.relay_node import RelayNode
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import clock_msg
from coop_teleop_runtime.lockstep import digest, manifest_msg

DIRECTION = 'master_to_slave'
AHEAD_NS = 5_000_000_000          # a foreign graph 5 s of sim time ahead


def test_a_manifest_of_a_tick_ahead_of_the_clock_is_counted_not_a_crash(ros):
    relay = ros.add(RelayNode(context=ros.context, parameter_overrides=[Parameter('scenario_file', value='onedof_case2'),
                                                   Parameter('use_sim_time', value=True)]))
    foreign = ros.add(Node('foreign_master', context=ros.context))
    twist = foreign.create_publisher(TwistStamped, topics.channel_topic(topics.MASTER_TX, 'twist'), topics.PUBLISH_QOS)
    sent = foreign.create_publisher(type(manifest_msg(0, [])), topics.SENT_MANIFEST[DIRECTION], topics.PUBLISH_QOS)
    clock = foreign.create_publisher(Clock, topics.CLOCK, topics.PUBLISH_QOS)
    done = []
    answers = foreign.create_subscription(Clock, topics.RELAY_DONE, done.append, topics.CONTROL_QOS)
    # matched both ways: a reader that has not yet matched a writer drops what it sends (volatile)
    listening = [s for s in relay.subscriptions if s.topic_name in (twist.topic_name, sent.topic_name, clock.topic_name)]
    assert {s.topic_name for s in listening} == {twist.topic_name, sent.topic_name, clock.topic_name}
    assert ros.spin_until(lambda: twist.get_subscription_count() and sent.get_subscription_count()
                          and clock.get_subscription_count() and all(s.get_publisher_count() for s in listening)
                          and answers.get_publisher_count(), 20.0)

    booked = TwistStamped()
    booked.twist.linear.x = 1.0
    twist.publish(booked)                          # accounted for by the manifest of the tick 5 s ahead
    names = topics.SEND_ORDER[DIRECTION]
    sent.publish(manifest_msg(AHEAD_NS, [[digest(serialize_message(booked))] if n == 'twist' else []
                                         for n in names]))
    assert ros.spin_until(lambda: relay.books[DIRECTION].booked_through == AHEAD_NS, 10.0)
    stray = TwistStamped()
    stray.twist.linear.x = 2.0
    twist.publish(stray)                           # in no manifest: booked as it came, at the next clock
    assert ros.spin_until(lambda: relay.books[DIRECTION].pending, 10.0)
    clock.publish(clock_msg(1_000_000))
    assert ros.spin_until(lambda: done, 10.0), 'the relay did not answer its clock'
    assert done[0].clock.nanosec == 1_000_000 and done[0].clock.sec == 0
    assert relay.rejections.counts['ahead_of_clock'] >= 1
    assert relay.links[DIRECTION].now_ns == AHEAD_NS          # never went back
    assert relay.links[DIRECTION].stats.sent == 2
