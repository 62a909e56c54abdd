"""Every topic name of the coop_teleop graph, and the QoS each one uses.

This is the only place topic names are spelled. Nodes take them from here;
a scenario may prefix the whole graph with a namespace through ROS remapping.

Direction of the channel: what the master side publishes (``MASTER_TX``) the
relay delivers, after the link model, on the slave side (``SLAVE_RX``), and
what the slave side publishes (``SLAVE_TX``) arrives at ``MASTER_RX``. Without
a relay, remap TX onto RX.

Message types (standard messages only; energy packets are custom-encoded bytes):

=================================  =============================  ==========================
topic                              type                           meaning
=================================  =============================  ==========================
/clock                             rosgraph_msgs/Clock            simulated time (plant)
<side>/pose                        geometry_msgs/PoseStamped      master position p_m (1-DOF P-F)
<side>/twist                       geometry_msgs/TwistStamped     desired object velocity pdot_o^d
<side>/grasp_force                 geometry_msgs/WrenchStamped    desired grasp force f_h (force.x = magnitude)
<side>/energy                      std_msgs/UInt8MultiArray       energy packet (coop_teleop_msgs.energy_codec)
<side>/reflected_force             geometry_msgs/WrenchStamped    environment force f_e for the master
arms/<arm>/joint_states            sensor_msgs/JointState         q, qdot (and applied effort)
arms/<arm>/wrench                  geometry_msgs/WrenchStamped    measured contact force f_i
arms/<arm>/ee_position             geometry_msgs/PointStamped     measured end-effector position p_i (Remark 6)
arms/<arm>/effort_request          std_msgs/Float64MultiArray     [stamp s, tank-metered torque (n), gravity (n)]
arms/<arm>/effort_command          std_msgs/Float64MultiArray     n: approved torque (ros2_control forward command)
arms/<arm>/position_request        std_msgs/Float64MultiArray     [sec, nanosec, q_ref (n), qdot_ref (n)] (position mode)
arms/<arm>/position_command        std_msgs/Float64MultiArray     n: approved joint reference (ros2_control forward
                                                                  position controller convention; position mode)
object/pose, object/twist          PoseStamped / TwistStamped     object state (ground truth from the plant)
tanks/<side>                       std_msgs/Float64MultiArray     tank telemetry, labels in TANK_FIELDS
lockstep/relay_done                rosgraph_msgs/Clock            relay has delivered everything due at that time
lockstep/relay_delivered           std_msgs/Float64MultiArray     what the relay delivered at a tick (lockstep.py)
lockstep/{master,slave}_sent       std_msgs/Float64MultiArray     what the master / slave tank sent at a tick
lockstep/recorder_at               rosgraph_msgs/Clock            newest /clock a recorder has taken (lockstep window)
lockstep/ready                     std_msgs/String                a node's name, once its lockstep endpoints matched
                                                                  (transient local: READY_QOS; the plant's start gate)
/joy                               sensor_msgs/Joy                a gamepad (master.operator.device joy)
/joy/set_feedback                  sensor_msgs/JoyFeedback        its rumble: the force on the operator
operator/twist                     geometry_msgs/Twist[Stamped]   a twist device (master.operator.device twist)
=================================  =============================  ==========================
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from std_msgs.msg import Float64MultiArray, String, UInt8MultiArray

PREFIX = '/coop_teleop'
CLOCK = '/clock'
# every change of a core's safe state (safe_state.py), the ROS convention that rqt_robot_monitor
# and Foxglove read: diagnostic_msgs/DiagnosticArray, one status per transition
DIAGNOSTICS = '/diagnostics'

MASTER_TX = f'{PREFIX}/master'        # published by the master node
SLAVE_RX = f'{PREFIX}/slave_rx'       # delivered by the relay to the slave side
SLAVE_TX = f'{PREFIX}/slave'          # published by the slave side (tank node)
MASTER_RX = f'{PREFIX}/master_rx'     # delivered by the relay to the master

# Channel payloads, by direction. The relay forwards exactly these.
MASTER_TO_SLAVE = ('pose', 'twist', 'grasp_force', 'energy')
SLAVE_TO_MASTER = ('reflected_force', 'energy')

# Message type of each channel payload.
PAYLOAD_TYPES = {'pose': PoseStamped, 'twist': TwistStamped, 'grasp_force': WrenchStamped,
                 'energy': UInt8MultiArray, 'reflected_force': WrenchStamped}

RELAY_DONE = f'{PREFIX}/lockstep/relay_done'
# Tick manifests (coop_teleop_runtime.lockstep): what the relay delivered at a tick, and what
# the master and the slave tank sent at one, so that each tick waits for exactly that.
RELAY_DELIVERED = f'{PREFIX}/lockstep/relay_delivered'
MASTER_SENT = f'{PREFIX}/lockstep/master_sent'
SLAVE_SENT = f'{PREFIX}/lockstep/slave_sent'
# A recorder in another process reports the newest /clock it has taken every RECORDER_EVERY
# ticks; the plant (recorder_window_ticks) does not run further ahead of it than that window,
# so a recorder starved of CPU slows the run instead of losing samples (the DDS histories
# hold 1000 samples per topic).
RECORDER_AT = f'{PREFIX}/lockstep/recorder_at'
RECORDER_EVERY = 50
# Every node on the lockstep path publishes its name here (std_msgs/String, READY_QOS) once
# every endpoint lockstep_links lists for it has matched its peers; the plant's first tick
# waits for the names it expects (node_support.announce_ready_when_matched).
READY = f'{PREFIX}/lockstep/ready'
READY_TYPE = String
MASTER_CLUTCH = f'{PREFIX}/master/clutch'    # std_srvs/SetBool service: false disengages the master
MASTER_STATE = f'{PREFIX}/master/state'      # [t, p, v, f_cmd, f*, f_LC], each of the port size n
# Operator devices (master.operator.device; a scenario's master.operator.<device>.topic or ROS
# remapping names another): a gamepad as the joy driver publishes it (sensor_msgs/Joy on /joy,
# the driver's own default), a twist device (geometry_msgs/Twist or TwistStamped: a SpaceMouse
# driver, teleop_twist_keyboard remapped onto it). Both are read with DEVICE_QOS.
JOY = '/joy'
JOY_FEEDBACK = '/joy/set_feedback'       # sensor_msgs/JoyFeedback: the joy driver's rumble input
OPERATOR_TWIST = f'{PREFIX}/operator/twist'
OBJECT_POSE = f'{PREFIX}/object/pose'
OBJECT_TWIST = f'{PREFIX}/object/twist'

# Tank telemetry layout (one Float64MultiArray per tank per sample).
TANK_FIELDS = ('stamp_s', 'level_J', 'initial_J', 'harvested_J', 'received_J', 'sent_J',
               'metered_J', 'scale', 'saturated', 'reclaimed_J')


def channel_topic(side: str, name: str) -> str:
    """Topic of channel payload ``name`` on ``side`` (one of the four side prefixes)."""
    if side not in (MASTER_TX, SLAVE_RX, SLAVE_TX, MASTER_RX):
        raise ValueError(f'unknown channel side {side!r}')
    allowed = MASTER_TO_SLAVE if side in (MASTER_TX, SLAVE_RX) else SLAVE_TO_MASTER
    if name not in allowed:
        raise ValueError(f'{name!r} is not carried on {side}; allowed: {allowed}')
    return f'{side}/{name}'


def relay_routes() -> list[tuple[str, str, str, str]]:
    """(direction, payload name, input topic, output topic) for every forwarded stream."""
    routes = [('master_to_slave', n, channel_topic(MASTER_TX, n), channel_topic(SLAVE_RX, n))
              for n in MASTER_TO_SLAVE]
    routes += [('slave_to_master', n, channel_topic(SLAVE_TX, n), channel_topic(MASTER_RX, n))
               for n in SLAVE_TO_MASTER]
    return routes


# The order in which the master and the slave tank send within a tick, which is the order
# the relay books them into the seeded link model (as the ROS-free loop, floor.py, does).
SEND_ORDER = {'master_to_slave': ('energy', 'pose', 'twist', 'grasp_force'),
              'slave_to_master': ('energy', 'reflected_force')}
# The topics of each manifest, in the manifest's order.
MANIFEST_TOPICS = {
    'delivered': [dst for _, _, _, dst in relay_routes()],
    'master_to_slave': [channel_topic(MASTER_TX, n) for n in SEND_ORDER['master_to_slave']],
    'slave_to_master': [channel_topic(SLAVE_TX, n) for n in SEND_ORDER['slave_to_master']],
}
SENT_MANIFEST = {'master_to_slave': MASTER_SENT, 'slave_to_master': SLAVE_SENT}


def type_of(channel: str) -> type:
    """Message type of a channel topic (any side), e.g. ``type_of(channel_topic(SLAVE_RX, 'twist'))``."""
    return PAYLOAD_TYPES[channel.rsplit('/', 1)[1]]


ARM_TOPICS = {'joint_states': JointState, 'wrench': WrenchStamped, 'ee_position': PointStamped,
              'effort_request': Float64MultiArray, 'effort_command': Float64MultiArray,
              'diagnostics': Float64MultiArray}
# Position-controlled arms (hardware bridge, controller.mode velocity): the arm controller
# sends a position request instead of an effort request, the slave tank approves it into a
# position command for the bridge. Kept apart from ARM_TOPICS so the torque graph is unchanged.
POSITION_ARM_TOPICS = {'position_request': Float64MultiArray, 'position_command': Float64MultiArray}


def arm_topic(arm: str, name: str) -> str:
    """Per-arm topic, e.g. ``arm_topic('right', 'joint_states')``."""
    if name not in ARM_TOPICS and name not in POSITION_ARM_TOPICS:
        raise ValueError(f'unknown arm topic {name!r}')
    if not arm or '/' in arm:
        raise ValueError(f'bad arm name {arm!r}')
    return f'{PREFIX}/arms/{arm}/{name}'


def tank_topic(side: str) -> str:
    if side not in ('master', 'slave'):
        raise ValueError(f'tank side must be master or slave, got {side!r}')
    return f'{PREFIX}/tanks/{side}'


def graph_topics(arms: list[str], position_mode: bool = False) -> list[tuple[str, type]]:
    """Every topic of a graph with these slave arms, with its message type (for recording).

    ``position_mode`` adds the position request/command topics of position-controlled arms.
    """
    out = [(CLOCK, Clock), (RELAY_DONE, Clock), (OBJECT_POSE, PoseStamped), (OBJECT_TWIST, TwistStamped),
           (MASTER_STATE, Float64MultiArray), (tank_topic('master'), Float64MultiArray),
           (tank_topic('slave'), Float64MultiArray), (DIAGNOSTICS, DiagnosticArray)]
    out += [(src, PAYLOAD_TYPES[name]) for _, name, src, _ in relay_routes()]
    out += [(dst, PAYLOAD_TYPES[name]) for _, name, _, dst in relay_routes()]
    for arm in arms:
        out += [(arm_topic(arm, name), t) for name, t in ARM_TOPICS.items()]
        if position_mode:
            out += [(arm_topic(arm, name), t) for name, t in POSITION_ARM_TOPICS.items()]
    return out


def lockstep_links(arms) -> list[tuple[str, str, tuple[str, ...]]]:
    """(topic, writer, readers) of every topic on the lockstep path of a simulated graph with
    these slave arms; nodes named by their graph key ('plant', 'relay', 'master', 'slave_tank',
    'arm_<arm>'). Readers are counted per subscription: the liveliness probes of the master's and
    the slave tank's own energy streams (node_support.PeerWatch) are readers too. /clock is read
    by every sim-time node (its time source; the relay also on a subscription of its own): the
    plant counts those readers itself (expected_clock_subscribers)."""
    arm_keys = tuple(f'arm_{a}' for a in arms)
    links = [(CLOCK, 'plant', ('relay', 'master', 'slave_tank') + arm_keys),
             (RELAY_DONE, 'relay', ('plant', 'master')),
             (RELAY_DELIVERED, 'relay', ('master', 'slave_tank') + arm_keys),
             (MASTER_SENT, 'master', ('relay',)),
             (SLAVE_SENT, 'slave_tank', ('relay',))]
    for direction, name, src, dst in relay_routes():
        if direction == 'master_to_slave':
            links.append((src, 'master', ('relay',) + (('slave_tank',) + arm_keys if name == 'energy' else ())))
            links.append((dst, 'relay', ('slave_tank',) if name == 'energy' else arm_keys))
        else:
            links.append((src, 'slave_tank', ('relay',) + (('master',) if name == 'energy' else ())))
            links.append((dst, 'relay', ('master',)))
    for arm, key in zip(arms, arm_keys):
        links += [(arm_topic(arm, 'joint_states'), 'plant', (key, 'slave_tank')),
                  (arm_topic(arm, 'wrench'), 'plant', (key, 'slave_tank')),
                  (arm_topic(arm, 'ee_position'), 'plant', (key,)),
                  (arm_topic(arm, 'effort_request'), key, ('slave_tank',)),
                  (arm_topic(arm, 'effort_command'), 'slave_tank', ('plant',))]
    return links


# QoS. Everything but the ready reports (READY_QOS) is reliable and volatile. Publishers keep
# a deep history (PUBLISH_QOS) so a subscriber that falls behind for a moment (the recorder
# in another process, on a loaded machine) still gets every sample; control
# subscriptions keep a short queue (CONTROL_QOS): in lockstep there is one
# sample per tick, and in real time the newest matters. The channel's own
# losses come from the link models only.
# Liveliness: AUTOMATIC with a lease of LIVELINESS_LEASE_S on both sides, so a
# node that dies (SIGKILL) is noticed by its subscribers one lease later
# (node_support.PeerWatch). A publisher from outside the graph must offer a
# lease no longer than that to be matched (e.g. ros2 topic pub
# --qos-liveliness automatic --qos-liveliness-lease-duration 1).
LIVELINESS_LEASE_S = 1.0
# A node whose first lockstep tick is later than this joined a loop already running (it was
# restarted): tanks then start empty, controllers blend in. (A node may miss tick 0 in a
# multi-process start-up race; a restart comes much later than 50 ms of sim time.)
JOIN_AFTER_NS = 50_000_000
_LEASE = Duration(seconds=LIVELINESS_LEASE_S)
PUBLISH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE,
                         liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=_LEASE)
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE,
                         liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=_LEASE)
RECORD_QOS = PUBLISH_QOS
# The ready reports: kept for a reader that matches later (transient local). A writer sends one;
# the depth is for the reader, whose history holds the reports of every writer of the topic (an
# unkeyed topic: with depth 1, a report taken late would be overwritten by the next one).
READY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=_LEASE)
# An operator device's input: best effort, so that both a reliable publisher (the joy driver,
# teleop_twist_keyboard) and a best-effort one (sensor-data drivers) match; only the newest
# sample counts, and a lost one is replaced by the next (a device publishes at 20 Hz or more).
DEVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
# What goes back to a device (a gamepad's rumble): reliable, as the joy driver's subscription is
# (a best-effort writer would not match it); only the newest command matters.
DEVICE_FEEDBACK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.VOLATILE)
