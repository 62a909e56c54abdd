"""``security.allowed_publishers`` is validated before any node uses it.

ROS-free: only the typed scenario is checked (coop_teleop_msgs.security). The values below are set
on a loaded scenario without the model's checks, so that these are the graph checks of
``allowed_publishers`` itself (through a file or a ``--set``, the model refuses the wrong types first).
"""

import pytest

from coop_teleop_channel.tank_port import hmac_key
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.security import allowed_publishers, guarded_topics

TWIST = topics.channel_topic(topics.SLAVE_RX, 'twist')


def scenario(spec, name='transport_base'):
    sc = load_scenario(name)
    return sc.model_copy(update={'security': sc.security.model_copy(update={'allowed_publishers': spec})})


def test_absent_means_nothing_is_guarded():
    assert allowed_publishers(load_scenario('transport_base')) == {}
    assert allowed_publishers(load_scenario('onedof_case2')) == {}


def test_plain_and_fully_qualified_names_on_every_guarded_topic():
    sc = scenario({TWIST: ['relay', '/relay', '/robot1/relay', 'relay'],
                   topics.arm_topic('left', 'effort_command'): ['slave_tank'],
                   topics.arm_topic('right', 'position_command'): ['slave_tank'],    # position mode too
                   topics.channel_topic(topics.MASTER_RX, 'energy'): ['relay']})
    out = allowed_publishers(sc)
    assert out[TWIST] == ('relay', '/relay', '/robot1/relay')      # duplicates dropped, order kept
    assert out[topics.arm_topic('left', 'effort_command')] == ('slave_tank',)
    assert hmac_key(sc) is None                 # the key is accepted in the security section


def test_an_override_names_a_topic_with_the_dotted_key():
    sc = load_scenario('transport_base', [f'security.allowed_publishers.{TWIST}=[relay]'])
    assert allowed_publishers(sc) == {TWIST: ('relay',)}
    sc = load_scenario('transport_base', ['security.allowed_publishers={"%s": [relay, /master]}' % TWIST])
    assert allowed_publishers(sc) == {TWIST: ('relay', '/master')}


def test_onedof_arm_is_called_slave():
    sc = scenario({topics.arm_topic('slave', 'effort_command'): ['slave_tank']}, 'onedof_case2')
    assert list(allowed_publishers(sc)) == [topics.arm_topic('slave', 'effort_command')]


@pytest.mark.parametrize('spec', [['relay'], 'relay', 3, True])
def test_not_a_mapping(spec):
    with pytest.raises(ValueError, match='must be a mapping from topic'):
        allowed_publishers(scenario(spec))


@pytest.mark.parametrize('topic', [
    'coop_teleop/slave_rx/twist',                    # relative
    '/coop_teleop/slave_rx/twsit',                   # misspelt
    topics.arm_topic('middle', 'effort_command'),    # an arm this scenario does not have
    '/chatter',
    42,
])
def test_not_a_topic_of_this_graph(topic):
    with pytest.raises(ValueError, match='not a topic of this graph'):
        allowed_publishers(scenario({topic: ['relay']}))


@pytest.mark.parametrize('topic', [topics.CLOCK, topics.OBJECT_POSE, topics.arm_topic('left', 'joint_states'),
                                   topics.channel_topic(topics.MASTER_TX, 'twist')])
def test_a_graph_topic_no_node_guards_is_refused(topic):
    with pytest.raises(ValueError, match='no node guards this topic'):
        allowed_publishers(scenario({topic: ['relay']}))


@pytest.mark.parametrize('names', [[], None, 'relay', {'relay': 1}])
def test_not_a_non_empty_list(names):
    with pytest.raises(ValueError, match='non-empty list of node names'):
        allowed_publishers(scenario({TWIST: names}))


@pytest.mark.parametrize('name', ['', 3, None, 'relay/', '//relay', '1relay', 'my relay', 'relay*',
                                  '_NODE_NAME_UNKNOWN_'])
def test_bad_node_names(name):
    with pytest.raises(ValueError, match='is not a node name'):
        allowed_publishers(scenario({TWIST: ['relay', name]}))


def test_guarded_topics_are_topics_of_the_graph():
    arms = ['right', 'left']
    graph = {t for t, _ in topics.graph_topics(arms, position_mode=True)}
    assert guarded_topics(arms) <= graph
    assert len(guarded_topics(arms)) == 6 + 4 * len(arms)
