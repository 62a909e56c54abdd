"""Plant node: the simulated world, owner of simulated time in lockstep mode.

Lockstep tick k (t_k = k dt):

1. publish ``/clock`` = t_k;
2. if a relay is part of the graph, wait for its ``lockstep/relay_done`` = t_k
   (the relay has then delivered every packet due at t_k);
3. publish each arm's sensors (contact wrench, end-effector position, then the
   joint state, on which the controllers run);
4. wait for one approved ``effort_command`` per arm, apply them for one sample
   and go to k + 1 (a command that comes before the tick's sensors went out is a
   late one of a tick the plant already held: ignored, counted as ``late_command``).

So every node sees the same inputs at the same tick whatever the CPU speed,
and a run is reproducible from its seed. If an arm's command does not come
within ``command_timeout_s`` (wall time this process was able to run: a stall of
the whole machine, every process frozen, does not count; ``lockstep.RunningTime``)
the tick's messages are published again (nodes ignore repeats); after
``hold_timeout_s`` the plant applies the hold command to that arm (the robot's brake: gravity compensation and a passive joint
spring and damper around where the arm was, with the torque it had) and goes
on, counting the missed ticks, so a dead slave node cannot freeze the world.

A dead command publisher is noticed sooner, through QoS liveliness
(:class:`~coop_teleop_runtime.node_support.PeerWatch`, one lease after a SIGKILL):
from then on every tick applies the hold command to the arms whose
``effort_command`` publisher is gone, ``lost_grace_s`` (20 ms wall) after the
sensors went out, so the world goes on in sim time
with those arms braked (the world's ``hold_command``, the true model)
until a publisher is back; ``stats()['liveliness']`` lists the events and
``held_ticks`` counts the ticks held this way.

Start gate: tick 0 goes out once every arm's command publisher, the relay and
``expected_clock_subscribers`` /clock readers are there, every node named in ``expected_ready``
has reported on ``lockstep/ready`` that its lockstep endpoints matched their peers
(:func:`~coop_teleop_runtime.node_support.announce_ready_when_matched`; the graph description
sets the list), and, with that list or ``extra_sensor_subscribers``, the plant's own lockstep
endpoints matched theirs, every recorded writer also the recorder's reader
(:func:`~coop_teleop_runtime.node_support.unmatched_endpoints`); then ``start_delay_s`` more.
A node that has not reported after ``ready_timeout_s`` (wall) is not waited for: counted
(``nodes_not_ready``), logged with its name, listed in ``stats()['not_ready']``.

A recorder in another process (``recorder_window_ticks`` > 0, set by the runner in
processes mode): the plant starts only once the recorder reports that its readers have
matched every publisher (a report of t = 0), and does not publish tick k while the newest ``/clock`` the
recorder reports (``lockstep/recorder_at``) is more than that many ticks older, so a
recorder that falls behind on a loaded machine slows the run instead of losing samples
from the DDS histories; with no report for ``recorder_timeout_s`` (wall) it stops
waiting (``recorder_lagging`` rejection). ``stats()['recorder_waits']`` counts the waits.

Stopping: on SIGINT or SIGTERM mid-run (:func:`~coop_teleop_runtime.node_support.run_node`)
the plant applies every arm's hold command for one last sample (:meth:`PlantNode.brake`,
``stats()['braked']``), then waits for its subscribers' acknowledgements and closes the world.

Real-time mode (``real_time:=true``; default false, the lockstep above): the plant steps
on absolute wall-clock deadlines t0 + i·dt_s (:class:`~coop_teleop_sim.realtime.Deadlines`,
woken by a steady timer) and waits for nothing: each step applies every arm's newest approved
command (zero-order hold), or the world's hold command when there is none yet, it is older
than ``stale_command_s`` (wall) or its publisher is gone or untrusted (counted per arm:
``fresh``, ``reused``, ``held``, with the age of the command applied), then publishes ``/clock``
and the sensors of the new tick. The relay is not waited for. A step that starts more than a
period late skips to the latest deadline passed: the missed deadlines are counted, not made up
for, so sim time (steps done x dt_s) falls behind wall time by exactly what was missed. The
statistics (period and lateness p50/p99/max, missed deadlines, command ages) are in
``stats()['realtime']`` and go out on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``,
status ``coop_teleop/plant/realtime``) about once a second (wall) and once at the end; the
first second (wall) in which more than 1 % of the deadlines were missed is logged as a warning
(once) and the status is WARN while that lasts.

Snapshots: with the parameter ``snapshot_dir`` (empty = off) a world that can
render (the transport world) writes ``snapshot_start.png`` (t = 0, before the
first step), ``snapshot_middle.png`` (tick n/2) and ``snapshot_end.png`` (after
the last tick) there, with PyBullet's TinyRenderer (headless); the states are
copied during the run and drawn after the last tick (no mid-run stall). The runner sets
it to the run folder, so this works in one process and with one process per
node alike.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped

from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (BadMessage, array_from_msg, clock_msg, joint_state_msg,
                                      point_msg, pose_msg, time_ns, twist_msg, wrench_msg)
from coop_teleop_runtime.lockstep import RunningTime, wall_timer
from coop_teleop_runtime.node_support import (PeerWatch, RejectionCounter, declare_scenario_parameters,
                                           guard_untrusted, guarded_subscription, report_safe_states, run_node,
                                           unmatched_endpoints)
from coop_teleop_runtime.safe_state import SafeState, SafeStateMachine

from . import realtime
from .world import build_world

# status name of the plant's real-time statistics on /diagnostics
REALTIME_STATUS = 'coop_teleop/plant/realtime'


class PlantNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('plant', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.scenario = load_scenario(path, overrides)
        self._declare_start_gate()

        self.snapshot_dir = str(self.declare_parameter('snapshot_dir', '').value)
        self.snapshots: list[str] = []
        self._captured: dict = {}        # label -> world state kept for the snapshots

        self.world = build_world(self.scenario)
        # per arm: WAITING before the run, RUNNING while commanded, PEER_LOST while held (braked)
        self.arm_states = {a: SafeStateMachine(f'plant/{a}', SafeState.WAITING) for a in self.world.arm_names}
        report_safe_states(self, *self.arm_states.values())
        self._held: dict[str, str] = {}          # arm -> why it is held in this tick
        self.dt_ns = int(round(self.scenario.dt_s * 1e9))
        self.n_ticks = int(round(self.scenario.duration_s / self.scenario.dt_s))
        self.k = 0
        self.done = False
        self.started = False
        self.missed_ticks = 0
        self.republished = 0
        self.rejections = RejectionCounter(self)
        self.wall_start = None
        self.wall_end = None
        self.braked = False

        self.peers = PeerWatch(self)
        self.held_ticks = 0
        # a command publisher reported lost may be a false alarm of a loaded machine (its commands
        # still come): wait this long (wall) for the tick's command before holding the arm
        self.lost_grace_s = float(self.declare_parameter('lost_grace_s', 0.02).value)
        self._sensors_at = None
        self._sensors_k = -1              # the tick whose sensors went out last
        self._running = RunningTime()     # the command waits: a stalled machine is not a late command
        self._create_endpoints()
        self._awaiting_relay = False
        self._tick_published_at = 0.0
        self._ready_since = None
        self._watchdog = self.create_timer(0.05, self._on_watchdog)
        self._hold_check = self.create_timer(0.005, self._on_hold_check)
        self._declare_real_time()

    def _declare_real_time(self) -> None:
        """Real-time mode's parameters and state (module docstring); nothing in lockstep."""
        self.real_time = bool(self.declare_parameter('real_time', False).value)
        self.stale_command_s = float(self.declare_parameter('stale_command_s', 0.05).value)
        if not self.real_time:
            return
        if not self.stale_command_s > 0:
            raise SystemExit('plant: stale_command_s must be > 0')
        self.wait_for_relay = False
        self.destroy_timer(self._hold_check)      # the lockstep's wait for a lost arm: nothing waits here
        self.deadlines = realtime.Deadlines(self.scenario.dt_s)
        self.inputs = realtime.InputAges([f'command_{a}' for a in self.world.arm_names])
        self._newest: dict[str, tuple[np.ndarray, float]] = {}    # arm -> (command, arrival: monotonic s)
        self._tick_at = 0.0                                       # monotonic time of the newest tick
        self._warned_behind = False
        self._behind = False
        from diagnostic_msgs.msg import DiagnosticArray
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.PUBLISH_QOS)

    def _declare_start_gate(self) -> None:
        """The parameters and state of what the first tick waits for: the relay, the /clock
        readers, the nodes' ready reports and a recorder in another process."""
        self.wait_for_relay = self.declare_parameter('wait_for_relay', True).value
        self.command_timeout_s = float(self.declare_parameter('command_timeout_s', 0.5).value)
        self.hold_timeout_s = float(self.declare_parameter('hold_timeout_s', 2.0).value)
        self.start_delay_s = float(self.declare_parameter('start_delay_s', 0.3).value)
        self.expected_clock_subscribers = int(self.declare_parameter('expected_clock_subscribers', 0).value)
        # extra subscribers (e.g. a recorder in another process) every sensor topic must have matched
        # before the first tick, so that nobody misses the start of the run
        self.extra_sensor_subscribers = int(self.declare_parameter('extra_sensor_subscribers', 0).value)
        # the nodes whose ready report (topics.READY) the first tick waits for, at most ready_timeout_s
        self.expected_ready = {s for s in self.declare_parameter('expected_ready', ['']).value if s}
        self.ready_timeout_s = float(self.declare_parameter('ready_timeout_s', 60.0).value)
        if not self.ready_timeout_s > 0:
            raise SystemExit('plant: ready_timeout_s must be > 0')
        self.reported_ready: list[str] = []   # expected nodes, in the order their reports came
        self.not_ready: list[str] = []        # expected nodes the run started without
        self._gate_since = None               # wall time the start gate was first checked
        self._gate_logged = False
        # a recorder in another process: do not run more than this many ticks ahead of the newest
        # /clock it reports (topics.RECORDER_AT), so that it loses nothing; 0 = do not wait.
        # Without a report for recorder_timeout_s (wall) the plant stops waiting (counted, logged).
        self.recorder_window_ticks = int(self.declare_parameter('recorder_window_ticks', 0).value)
        self.recorder_timeout_s = float(self.declare_parameter('recorder_timeout_s', 10.0).value)
        if self.recorder_window_ticks < 0 or not self.recorder_timeout_s > 0:
            raise SystemExit('plant: recorder_window_ticks must be >= 0 and recorder_timeout_s > 0')
        self._recorder_at_ns = -1             # newest report; 0 = ready, nothing taken yet
        self._recorder_gate_since = None      # wall time the start began to wait for the recorder
        self._waiting_recorder_since = None
        self.recorder_waits = 0

    def _create_endpoints(self) -> None:
        """/clock, each arm's sensors and its guarded command input, the object's pose and twist,
        and the start gate's inputs (relay done, recorder reports, ready reports)."""
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.PUBLISH_QOS)
        self.pubs = {}
        self.commands: dict[str, np.ndarray] = {}
        self._n_joints = {}
        for arm in self.world.arm_names:
            n = len(self.world.joint_names[arm])
            self._n_joints[arm] = n
            self.pubs[arm] = (
                self.create_publisher(JointState, topics.arm_topic(arm, 'joint_states'), topics.PUBLISH_QOS),
                self.create_publisher(WrenchStamped, topics.arm_topic(arm, 'wrench'), topics.PUBLISH_QOS),
                self.create_publisher(PointStamped, topics.arm_topic(arm, 'ee_position'), topics.PUBLISH_QOS),
            )
            guarded_subscription(self, self.scenario, Float64MultiArray, topics.arm_topic(arm, 'effort_command'),
                                 lambda m, a=arm: self._on_command(a, m), topics.CONTROL_QOS,
                                 event_callbacks=self.peers.callbacks(f'effort_command/{arm}'))
        self.object_pubs = None
        if self.world.object_state() is not None:
            self.object_pubs = (self.create_publisher(PoseStamped, topics.OBJECT_POSE, topics.PUBLISH_QOS),
                                self.create_publisher(TwistStamped, topics.OBJECT_TWIST, topics.PUBLISH_QOS))
        self.create_subscription(Clock, topics.RELAY_DONE, self._on_relay_done, topics.CONTROL_QOS)
        if self.recorder_window_ticks:
            self.create_subscription(Clock, topics.RECORDER_AT, self._on_recorder_at, topics.CONTROL_QOS)
        if self.expected_ready:
            self.create_subscription(topics.READY_TYPE, topics.READY, self._on_ready_report, topics.READY_QOS)

    # ------------------------------------------------------------------ time
    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    def _ready(self) -> bool:
        now = time.monotonic()
        if self._gate_since is None:
            self._gate_since = now
        for arm in self.world.arm_names:
            if self.count_publishers(topics.arm_topic(arm, 'effort_command')) < 1:
                return False
        if self.wait_for_relay and self.count_publishers(topics.RELAY_DONE) < 1:
            return False
        if self.clock_pub.get_subscription_count() < self.expected_clock_subscribers:
            return False
        if (self.expected_ready or self.extra_sensor_subscribers) and unmatched_endpoints(
                self, 'plant', self.world.arm_names, self.extra_sensor_subscribers,
                skip=(topics.CLOCK,) if self.wait_for_relay else (topics.CLOCK, topics.RELAY_DONE)):
            return False        # an endpoint not matched yet would lose tick 0's messages
        missing = sorted(self.expected_ready - set(self.reported_ready) - set(self.not_ready))
        if missing:
            if now - self._gate_since < self.ready_timeout_s:
                if not self._gate_logged:
                    self._gate_logged = True
                    self.get_logger().info(f'start waits for the ready report of: {", ".join(missing)}')
                return False
            self.not_ready += missing
            self.rejections.reject('nodes_not_ready', f'no ready report from {", ".join(missing)} in '
                                   f'{self.ready_timeout_s:.1f} s: starting without waiting for them')
        if self.recorder_window_ticks and self._recorder_at_ns < 0:
            # the recorder has not reported that its readers matched ours (a volatile reader that
            # matches after tick 0 would miss the start: seen in CI, the first 200 ticks)
            now = time.monotonic()
            if self._recorder_gate_since is None:
                self._recorder_gate_since = now
            if now - self._recorder_gate_since < self.recorder_timeout_s:
                return False
            self._stop_waiting_for_recorder('no ready report', 'starting')
        return True

    def _on_ready_report(self, msg) -> None:
        name = msg.data
        if name in self.expected_ready and name not in self.reported_ready:
            self.reported_ready.append(name)
            self.get_logger().info(f'{name} ready ({len(self.reported_ready)} of {len(self.expected_ready)})')

    def _on_watchdog(self) -> None:
        now = time.monotonic()
        if self.done:
            return
        if not self.started:
            if not self._ready():
                self._ready_since = None
                return
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since >= self.start_delay_s:
                self.started = True
                self._snapshot('start')
                self.wall_start = time.monotonic()
                self.get_logger().info(f'starting {"real-time" if self.real_time else "lockstep"} run: '
                                       f'{self.n_ticks} ticks of {self.dt_ns} ns '
                                       f'({self.wall_start - self._gate_since:.2f} s after the plant began to wait)')
                if self.real_time:
                    self._start_real_time()
                else:
                    self._publish_tick()
            return
        if self.real_time:
            return
        if self._waiting_recorder_since is not None:
            if now - self._waiting_recorder_since >= self.recorder_timeout_s:
                self._stop_waiting_for_recorder('no progress', 'going on')
                self._resume_after_recorder()
            return
        waited = self._running.now() - self._tick_published_at
        if waited >= self.hold_timeout_s:
            missing = [a for a in self.world.arm_names if a not in self.commands]
            self.rejections.reject('missed_command', f'no command from {missing} for {waited:.2f} s: holding')
            if self._awaiting_relay:
                # the relay is late too: the tick's sensors still go out (every tick has its readings)
                self._awaiting_relay = False
                self._publish_sensors()
            for a in missing:
                self.commands[a] = self.world.hold_command(a)
                self._held[a] = f'no command for {waited:.2f} s: braked'
            self.missed_ticks += 1
            self._step()
        elif waited >= self.command_timeout_s and not getattr(self, '_republished_this_tick', False):
            self._republished_this_tick = True
            self.republished += 1
            self._publish_tick()

    def _publish_tick(self) -> None:
        self._tick_published_at = self._running.now()
        self.clock_pub.publish(clock_msg(self.t_ns))
        if self.wait_for_relay:
            self._awaiting_relay = True
        else:
            self._publish_sensors()

    def _on_recorder_at(self, msg: Clock) -> None:
        self._recorder_at_ns = max(self._recorder_at_ns, time_ns(msg.clock))
        if self._waiting_recorder_since is not None and not self._behind_recorder():
            self._resume_after_recorder()

    def _behind_recorder(self) -> bool:
        """True when the recorder is more than recorder_window_ticks behind the next tick."""
        return bool(self.recorder_window_ticks) and \
            self.t_ns - self._recorder_at_ns > self.recorder_window_ticks * self.dt_ns

    def _stop_waiting_for_recorder(self, what: str, doing: str) -> None:
        """A recorder silent for recorder_timeout_s must not freeze the world: count it, wait no more."""
        self.rejections.reject('recorder_lagging', f'{what} from the recorder for {self.recorder_timeout_s:.1f} s: '
                               f'{doing} without waiting for it')
        self.recorder_window_ticks = 0

    def _resume_after_recorder(self) -> None:
        self._waiting_recorder_since = None
        self._publish_tick()

    def _on_relay_done(self, msg: Clock) -> None:
        if self._awaiting_relay and time_ns(msg.clock) == self.t_ns:
            self._awaiting_relay = False
            self._publish_sensors()

    def _publish_sensors(self) -> None:
        t = self.t_ns
        if self.object_pubs is not None:
            p, v = self.world.object_state()
            self.object_pubs[0].publish(pose_msg(p, t))
            self.object_pubs[1].publish(twist_msg(v, t))
        # The joint state goes last: the controllers run on it, and the force
        # and end-effector readings of the same tick are then already there.
        for arm, reading in self.world.sensors().items():
            js, wr, ee = self.pubs[arm]
            wr.publish(wrench_msg(reading.force, t))
            ee.publish(point_msg(reading.ee_position, t))
            js.publish(joint_state_msg(self.world.joint_names[arm], reading.q, reading.dq, reading.effort, t))
        self._sensors_at = self._running.now()
        self._sensors_k = self.k          # commands from now on are this tick's

    def _on_hold_check(self) -> None:
        """Arms whose command publisher is gone (liveliness), or whose guarded command topic has a
        foreign publisher (its commands are ignored, PublisherGuard), and whose command is not in
        after ``lost_grace_s``: hold them and step, instead of waiting for hold_timeout_s."""
        now = self._running.now()        # read on every call (see RunningTime)
        if not self.started or self.done or self._awaiting_relay or self._sensors_at is None \
                or self._waiting_recorder_since is not None:
            return
        missing = [a for a in self.world.arm_names if a not in self.commands]
        if not missing or not all(self.peers.lost(f'effort_command/{a}')
                                  or guard_untrusted(self, topics.arm_topic(a, 'effort_command')) for a in missing):
            return
        if now - self._sensors_at < self.lost_grace_s:
            return
        for a in missing:
            self.commands[a] = self.world.hold_command(a)
            self._held[a] = 'command publisher lost or untrusted: braked'
        self.held_ticks += 1
        self._step()

    # ------------------------------------------------------------------ commands
    def _on_command(self, arm: str, msg: Float64MultiArray) -> None:
        if not self.started or self.done:
            return
        try:
            cmd = array_from_msg(msg, (self._n_joints[arm],))
        except BadMessage as exc:
            self.rejections.reject('bad_command', f'{arm}: {exc}')
            return
        if self.real_time:
            self._newest[arm] = (cmd, time.monotonic())
            return
        if self._sensors_k != self.k:
            # this tick's sensors are not out yet: the command is a late one of a tick already held
            self.rejections.reject('late_command', f'{arm}: a command before tick {self.k}\'s sensors: ignored')
            return
        if arm in self.commands:
            return  # a repeat for this tick
        self.commands[arm] = cmd
        if len(self.commands) == len(self.world.arm_names):
            self._step()

    def _step(self) -> None:
        for a, machine in self.arm_states.items():
            if a in self._held:
                machine.to(SafeState.PEER_LOST, self.t_ns, self._held[a])
            else:
                machine.to(SafeState.RUNNING, self.t_ns, 'commanded')
        self._held = {}
        self.world.step(self.commands)
        self.commands = {}
        self._republished_this_tick = False
        self.k += 1
        if self.k == self.n_ticks // 2 and self.k < self.n_ticks:
            self._snapshot('middle')
        if self.k >= self.n_ticks:
            self.wall_end = time.monotonic()
            self._snapshot('end')
            self.done = True
            self.get_logger().info(f'run finished at t = {self.t_ns / 1e9:.3f} s')
            return
        if self.real_time:
            return
        if self._behind_recorder():
            self._waiting_recorder_since = time.monotonic()
            self.recorder_waits += 1
            return
        self._publish_tick()

    # ------------------------------------------------------------------ real time
    def _start_real_time(self) -> None:
        """Tick 0 goes out now, deadline 0; the wake-up timer is made after the schedule's start,
        so that its grid (rcl timers keep an absolute one) is never ahead of the deadlines."""
        self._tick_at = self.deadlines.start()
        self._publish_clock_and_sensors()
        wall_timer(self, self.scenario.dt_s, self._on_deadline)
        wall_timer(self, 1.0, self._publish_realtime_status)

    def _on_deadline(self) -> None:
        if self.done or not self.context.ok():
            return
        due = self.deadlines.due()
        if due is None:
            return
        commands = {}
        for arm in self.world.arm_names:
            cmd, arrived = self._newest.get(arm, (None, None))
            kind = realtime.classify(arrived, self._tick_at, due.now, self.stale_command_s)
            why = 'no command yet' if arrived is None else f'command {due.now - arrived:.3f} s old: braked'
            if kind != 'held' and (self.peers.lost(f'effort_command/{arm}')
                                   or guard_untrusted(self, topics.arm_topic(arm, 'effort_command'))):
                kind, why = 'held', 'command publisher lost or untrusted: braked'
            self.inputs.record(f'command_{arm}', kind, None if arrived is None else due.now - arrived)
            if kind == 'held':
                commands[arm] = self.world.hold_command(arm)
                self._held[arm] = why
            else:
                commands[arm] = cmd
        self._tick_at = due.now
        self.commands = commands
        self._step()
        if self.done:
            self._publish_realtime_status()
        else:
            self._publish_clock_and_sensors()

    def _publish_clock_and_sensors(self) -> None:
        self.clock_pub.publish(clock_msg(self.t_ns))
        self._publish_sensors()

    def realtime_stats(self) -> dict:
        """The real-time statistics (module docstring; :func:`realtime.statistics`, the commands'
        per arm as ``command_<arm>_...``), seconds."""
        return realtime.statistics(self.deadlines, self.inputs, stale_command_s=self.stale_command_s)

    def _publish_realtime_status(self) -> None:
        """The statistics on /diagnostics; the first window that misses too many deadlines is
        logged as a warning, once."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        if not self.context.ok():
            return
        passed, missed = self.deadlines.window()
        self._behind = passed > 0 and not realtime.keeping_up(missed, passed)
        if self._behind and not self._warned_behind:
            self._warned_behind = True
            self.get_logger().warning(f'the graph cannot keep up with real time: {missed} of {passed} deadlines '
                                      f'({self.scenario.dt_s * 1e3:g} ms) missed in the last second; the misses '
                                      'are counted (stats realtime), sim time falls behind wall time')
        d = self.deadlines
        message = (f'{d.ticks} ticks, {d.missed} of {d.passed} deadlines missed'
                   + (f' ({missed} of the last {passed})' if self._behind else ''))
        status = DiagnosticStatus(level=DiagnosticStatus.WARN if self._behind else DiagnosticStatus.OK,
                                  name=REALTIME_STATUS, message=message, hardware_id='plant',
                                  values=[KeyValue(key=k, value=repr(v)) for k, v in self.realtime_stats().items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = clock_msg(self.t_ns).clock
        self._diag_pub.publish(msg)

    def _snapshot(self, label: str) -> None:
        """Keep the state for ``snapshot_<label>.png`` (``snapshot_dir`` set, world can render).

        Only a copy of the state is taken during the run: rendering takes ~0.1-0.5 s, and
        blocking the executor that long mid-run would stall every node in the process
        (liveliness leases, watchdogs). At 'end', after the last tick, the three pictures
        are drawn and written."""
        state = self.world.capture() if self.snapshot_dir else None
        if state is None:
            return
        self._captured[label] = state
        if label != 'end':
            return
        from pathlib import Path
        from .transport_world import save_snapshot
        try:
            folder = Path(self.snapshot_dir)
            folder.mkdir(parents=True, exist_ok=True)
            for name, state in self._captured.items():
                self.snapshots.append(save_snapshot(self.world, folder / f'snapshot_{name}.png', state=state))
        except Exception as exc:     # a picture must never stop the run
            self.rejections.reject('snapshot_failed', f'{label}: {exc}')

    def brake(self) -> None:
        """The safe last state of a run stopped before its end (SIGINT, SIGTERM): one last sample
        with every arm's hold command (the world's brake), so the arms are left braked, not with
        whatever torque the last tick had. Nothing is published; a finished run is left as it is."""
        if not self.started or self.done:
            return
        self.world.step({a: self.world.hold_command(a) for a in self.world.arm_names})
        self.commands = {}
        self.braked = True
        self.wall_end = time.monotonic()
        self.get_logger().info(f'stopped at t = {self.t_ns / 1e9:.3f} s (tick {self.k} of {self.n_ticks}): '
                               'arms braked with the hold command')

    def flush(self, timeout_s: float = 2.0) -> None:
        """Wait until every subscriber acknowledged what was published (before the process exits)."""
        from rclpy.duration import Duration
        pubs = [self.clock_pub] + [p for trio in self.pubs.values() for p in trio] + list(self.object_pubs or ())
        if self.real_time:
            pubs.append(self._diag_pub)          # the final real-time status (a recorder elsewhere reads it)
        for pub in pubs:
            pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def stats(self) -> dict:
        wall = (self.wall_end or time.monotonic()) - (self.wall_start or time.monotonic())
        t0 = self.wall_start or 0.0
        extra = {'realtime': self.realtime_stats()} if self.real_time else {}
        return {'ticks': self.k, 'missed_ticks': self.missed_ticks, 'republished_ticks': self.republished,
                'held_ticks': self.held_ticks, 'braked': self.braked, 'recorder_waits': self.recorder_waits,
                'not_ready': list(self.not_ready), 'start_wait_s': (t0 - self._gate_since) if self.wall_start else None,
                'liveliness': [(round(t - t0, 4), label, n) for t, label, n in self.peers.events],
                'rejected': self.rejections.as_dict(), 'wall_time_s': wall, 'snapshots': list(self.snapshots), **extra}


def main(args=None) -> None:
    def finish(node: PlantNode) -> None:
        node.brake()
        node.get_logger().info(f'plant stats: {node.stats()}')
        node.flush()
        node.world.close()
    run_node(PlantNode, args, done=lambda node: node.done, on_exit=finish)


if __name__ == '__main__':
    main()
