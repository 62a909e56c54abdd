"""``security.allowed_publishers``: which nodes may publish on a command topic (validation).

Commands from an unexpected publisher are ignored when the scenario names the
allowed ones. The scenario names, per topic, the nodes allowed to publish on it::

    security:
      allowed_publishers:
        /coop_teleop/slave_rx/twist: [relay]
        /coop_teleop/arms/left/effort_command: [/slave_tank]

or, as an override, ``security.allowed_publishers./coop_teleop/slave_rx/twist=[relay]``.

Keys are absolute topic names as :mod:`coop_teleop_msgs.topics` spells them, and only those
topics of the command path a node guards (:data:`GUARDED_TOPICS`; any other topic is refused,
so that nothing in the file looks guarded while it is not). Values are non-empty lists of node
names: a plain name (``relay``) allows a node of that name in any namespace, a fully qualified
one (``/relay``, ``/robot1/relay``) only the node with that namespace and name.

What the nodes do with it is in :class:`coop_teleop_runtime.node_support.PublisherGuard`. A node
name is not an authentication (any process can take any name): the HMAC of the energy packets
and SROS2 are.
"""

from __future__ import annotations

import re

from . import topics

# Channel payloads and per-arm streams whose subscriptions a node guards when named.
GUARDED_CHANNEL = ((topics.SLAVE_RX, ('pose', 'twist', 'grasp_force', 'energy')),   # arm controllers, slave tank
                   (topics.MASTER_RX, ('reflected_force', 'energy')))                # master
GUARDED_ARM = ('effort_request', 'position_request',      # slave tank
               'effort_command',                          # plant
               'position_command')                        # hardware bridge

UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'   # what the ROS graph says of a writer whose node it does not know yet
_NAME = r'[A-Za-z_][A-Za-z0-9_]*'
_PLAIN = re.compile(rf'^{_NAME}$')
_QUALIFIED = re.compile(rf'^(/{_NAME})+$')


def scenario_arms(scenario) -> list[str]:
    """Slave arm names of the typed scenario (``coop_teleop_description.scenario_model``; ROS-free,
    without loading the robots)."""
    if scenario.kind == 'onedof':
        return ['slave']
    return [arm.name for arm in scenario.arms]


def guarded_topics(arms: list[str]) -> set[str]:
    """The topics :func:`allowed_publishers` accepts for a graph with these slave arms."""
    out = {topics.channel_topic(side, name) for side, names in GUARDED_CHANNEL for name in names}
    out |= {topics.arm_topic(arm, name) for arm in arms for name in GUARDED_ARM}
    return out


def allowed_publishers(scenario) -> dict[str, tuple[str, ...]]:
    """The validated ``security.allowed_publishers`` of the typed scenario: topic -> node names.

    Empty when the scenario names none. Raises ValueError with the reason for anything
    else than a mapping from a guarded topic of this graph to a non-empty list of node names
    (the model checks the types; the topics and names are checked here, against the graph).
    """
    spec = scenario.security.allowed_publishers
    if spec is None:
        return {}
    if not isinstance(spec, dict):
        raise ValueError('security.allowed_publishers must be a mapping from topic to a list of node names, '
                         f'got {type(spec).__name__} {spec!r}')
    arms = scenario_arms(scenario)
    graph = {name for name, _ in topics.graph_topics(arms, position_mode=True)}
    guarded = guarded_topics(arms)
    out = {}
    for topic, names in spec.items():
        where = f'security.allowed_publishers[{topic!r}]'
        if not isinstance(topic, str) or topic not in graph:
            raise ValueError(f'{where}: not a topic of this graph (arms {arms}); topics are absolute, '
                             f'as in coop_teleop_msgs/topics.py, e.g. {topics.channel_topic(topics.SLAVE_RX, "twist")}')
        if topic not in guarded:
            raise ValueError(f'{where}: no node guards this topic; guarded topics: {sorted(guarded)}')
        if isinstance(names, str) or not isinstance(names, (list, tuple)) or not names:
            raise ValueError(f'{where}: must be a non-empty list of node names, got {names!r}')
        for name in names:
            if not isinstance(name, str) or not (_PLAIN.match(name) or _QUALIFIED.match(name)) \
                    or UNKNOWN_NODE in name:
                raise ValueError(f'{where}: {name!r} is not a node name (plain, e.g. relay, or fully '
                                 'qualified, e.g. /relay)')
        out[topic] = tuple(dict.fromkeys(names))
    return out


def name_allowed(allowed: tuple[str, ...] | frozenset[str], node_name: str, node_namespace: str) -> bool:
    """Whether a publisher's node (name, namespace from the ROS graph) is one of ``allowed``."""
    full = node_namespace.rstrip('/') + '/' + node_name
    return node_name in allowed or full in allowed


__all__ = ['allowed_publishers', 'guarded_topics', 'name_allowed', 'scenario_arms']
