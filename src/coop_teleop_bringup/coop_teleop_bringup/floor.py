"""The graph's computation in one plain Python loop, without ROS (the "floor").

Same cores, same order as the lockstep graph: per tick the links deliver what
is due, the master side runs, the plant's sensors are read, every arm
controller runs, the shared slave tank serves them, and the plant steps. It
is the reference the node graph is tested against (same seed, same numbers)
and the baseline of the benchmarks: whatever the graph costs beyond this loop
is executor and messaging.

What a study needs beyond the recorded arrays (the plant's ground truth at
each sensor read, the controllers' diagnostics, each rejection, the tank's
death) it gets from :class:`FloorObserver` objects passed as
``run_floor(..., observers=(...))``: the loop tells them what happened and
they only read, so a run with observers has the numbers of a run without.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from coop_teleop_description.scenario_model import Scenario
from coop_teleop_channel.relay_node import links_from_scenario
from coop_teleop_channel.tank_port import EnergyPacketError
from coop_teleop_master.master_side import MasterSide
from coop_teleop_sim.world import build_world
from coop_teleop_slave.arm_control import MasterCommand, build_arm_controller
from coop_teleop_slave.slave_side import SlaveTankSide


class TankDeath(NamedTuple):
    """The slave tank is gone from ``dies_s`` on and a new one joins at ``restarts_s`` [s]."""

    dies_s: float
    restarts_s: float


class FloorObserver:
    """The events of a floor run, each a no-op here: subclass and override the ones you need.

    An observer only reads what it is given (the world and the readings are the loop's own
    objects): whatever it does, the run's numbers are those of a run without it. ``who`` names
    the node that would count a rejection in the graph: ``master``, ``slave_tank``,
    ``arm_<arm>``.
    """

    def after_sensors(self, t_ns: int, world, readings: dict) -> None:
        """The plant's sensors were read at ``t_ns`` (``world.ground_truth()`` is that instant)."""

    def after_control(self, t_ns: int, arm: str, result: tuple | None) -> None:
        """``arm``'s controller ran: ``result = (request, diagnostics)`` of its ``request``
        (a TorqueRequest; diagnostics None while it holds), or None when it rejected the input
        and held the arm instead."""

    def after_plant_step(self, t_ns: int, world) -> None:
        """The plant stepped from ``t_ns`` to ``t_ns + dt`` (``world`` is in the new state)."""

    def on_send(self, t_ns: int, direction: str, name: str, value) -> None:
        """A side sent channel payload ``name`` into the ``direction`` link at ``t_ns`` (stamped
        ``t_ns``): what the master (``master_to_slave``) or the slave tank (``slave_to_master``)
        publishes on its transmit topic, in ``topics.SEND_ORDER``."""

    def on_delivery(self, t_ns: int, direction: str, name: str, value, stamp_ns: int) -> None:
        """The ``direction`` link delivered payload ``name`` (sent stamped ``stamp_ns``) at
        ``t_ns``: what the relay publishes on the receiving side's topic, before the receiver
        takes it."""

    def on_rejection(self, who: str, reason: str) -> None:
        """A node rejected an input (counted under ``reason`` in the run's ``rejected``)."""

    def on_tank_death(self, t_ns: int) -> None:
        """The slave tank is gone from this tick on (``tank_death``): the plant brakes the arms."""

    def on_tank_rejoin(self, t_ns: int) -> None:
        """A new slave tank joins the running loop at this tick (``SlaveTankSide.rejoin``)."""


class _ObjectRecorder(FloorObserver):
    """``record_object``: [t, p_o (3), pdot_o (3), normal deformation per arm] after each step."""

    def __init__(self, dt_s: float) -> None:
        self.dt_s, self.rows = dt_s, []

    def after_plant_step(self, t_ns: int, world) -> None:
        gt = world.ground_truth()                           # the state at t + dt
        self.rows.append(np.concatenate([[t_ns * 1e-9 + self.dt_s], gt['object_position'],
                                         gt['object_velocity'], list(gt['normal_deformation'].values())]))


def run_floor(scenario: Scenario, tank_death: TankDeath | tuple[float, float] | None = None,
              record_object: bool = False, *, observers: Sequence[FloorObserver] = (),
              stop: Callable[[], bool] | None = None) -> dict:
    """Run the scenario; returns recorded arrays (the same quantities the graph records).

    ``tank_death = TankDeath(dies_s, restarts_s)``: the slave tank is gone from ``dies_s`` on
    (the plant holds every arm with its brake, ``hold_command``, nothing goes to the master)
    and a new one joins at ``restarts_s`` (``SlaveTankSide.rejoin``), as in the node-death
    test without ROS. ``observers`` are told the events of the run (:class:`FloorObserver`).
    ``stop``, asked before each tick, ends the run early when it returns True (``ticks`` then
    says how many ran).
    """
    if tank_death is not None:
        tank_death = TankDeath(*tank_death)
        if not 0.0 <= tank_death.dies_s < tank_death.restarts_s:
            raise ValueError(f'tank_death {tuple(tank_death)}: need 0 <= dies_s < restarts_s')
    if scenario.kind == 'transport' and scenario.controller.position_mode:
        raise ValueError('the plain loop runs torque-mode scenarios: position mode (controller.position_mode) '
                         'drives position-controlled arms through the hardware bridge (docs/hardware.md)')
    if scenario.kind == 'transport' and scenario.master.operator.device != 'model':
        raise ValueError(f'master.operator.device {scenario.master.operator.device}: an operator device publishes '
                         'on a ROS topic, so it needs the node graph (engine graph); the plain loop runs the '
                         'scripted operator (device model)')
    objects = _ObjectRecorder(scenario.dt_s) if record_object else None
    floor = _Floor(scenario, tank_death, tuple(observers) + ((objects,) if objects else ()))
    dt_ns = int(round(scenario.dt_s * 1e9))
    n_ticks = int(round(scenario.duration_s / scenario.dt_s))
    cost = {'master': 0.0, 'controllers': 0.0, 'tank': 0.0, 'plant': 0.0, 'links': 0.0}
    wall0 = time.perf_counter()
    done = 0
    try:
        for k in range(n_ticks):
            if stop is not None and stop():
                break
            t = k * dt_ns
            c0 = time.perf_counter()
            floor.relay(t)
            c1 = time.perf_counter()
            floor.master_node(t)
            c2 = time.perf_counter()
            arms = floor.arm_nodes(t)
            c3 = time.perf_counter()
            commands = floor.slave_tank_node(k, t, *arms)
            c4 = time.perf_counter()
            floor.world.step(commands)                      # plant steps
            c5 = time.perf_counter()
            for o in floor.observers:
                o.after_plant_step(t, floor.world)
            cost['links'] += c1 - c0
            cost['master'] += c2 - c1
            cost['controllers'] += c3 - c2
            cost['tank'] += c4 - c3
            cost['plant'] += c5 - c4
            done = k + 1
    finally:
        floor.world.close()
    wall = time.perf_counter() - wall0
    rec = floor.rec
    return {'tank_master': np.array(rec['tank_master']), 'tank_slave': np.array(rec['tank_slave']),
            'master_state': np.array(rec['master_state']),
            'joints': {a: np.array(v) for a, v in rec['joints'].items()},
            'commands': {a: np.array(v) for a, v in rec['commands'].items()},
            'object': np.array(objects.rows if objects else []),   # record_object: see _ObjectRecorder
            'wall_time_s': wall, 'ticks': done, 'rejected': floor.rejected,
            'cost_per_tick_us': {k: v / max(done, 1) * 1e6 for k, v in cost.items()}}


class _Floor:
    """The graph's nodes as plain objects; one method per step of a tick, in the graph's order."""

    def __init__(self, scenario: Scenario, tank_death: TankDeath | None, observers: tuple) -> None:
        self.scenario = scenario
        self.world = build_world(scenario)
        self.master = MasterSide(scenario)
        self.tank = SlaveTankSide(scenario)
        dt_s = scenario.dt_s
        self.dies_k, self.restarts_k = (None, None) if tank_death is None else \
            (int(round(tank_death.dies_s / dt_s)), int(round(tank_death.restarts_s / dt_s)))
        links = links_from_scenario(scenario)
        self.m2s, self.s2m = links['master_to_slave'], links['slave_to_master']
        self.controllers = {a: build_arm_controller(scenario, a) for a, _ in self.tank.arms}
        self.command = MasterCommand()
        self.observers = observers
        self.rec = {'tank_master': [], 'tank_slave': [], 'master_state': [],
                    'joints': {a: [] for a in self.controllers}, 'commands': {a: [] for a in self.controllers}}
        self.rejected: dict[str, int] = {}

    def _reject(self, who: str, reason: str) -> None:       # as the nodes: a bad input is counted
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        for o in self.observers:
            o.on_rejection(who, reason)

    def _receive(self, who: str, port, data) -> None:
        try:
            port.receive(data)
        except EnergyPacketError as exc:
            self._reject(who, f'energy_{exc.reason}')

    def relay(self, t: int) -> None:
        """The relay: what each link delivers at ``t``."""
        for name, value, stamp in self.m2s.poll(t):         # master -> slave
            for o in self.observers:
                o.on_delivery(t, 'master_to_slave', name, value, stamp)
            if name == 'energy':
                self._receive('slave_tank', self.tank.port, value)
            elif name == 'pose':
                self.command.update('position', value, stamp)
            elif name == 'twist':
                self.command.update('velocity', value, stamp)
            elif name == 'grasp_force':
                self.command.update('grasp_force', value, stamp)
        for name, value, stamp in self.s2m.poll(t):         # slave -> master
            for o in self.observers:
                o.on_delivery(t, 'slave_to_master', name, value, stamp)
            if name == 'energy':
                self._receive('master', self.master.port, value)
            else:
                self.master.f_env = value

    def _send(self, t: int, direction: str, name: str, value) -> None:
        (self.m2s if direction == 'master_to_slave' else self.s2m).send(t, (name, value, t))
        for o in self.observers:
            o.on_send(t, direction, name, value)

    def master_node(self, t: int) -> None:
        out = self.master.tick(t)
        if out.packet is not None:
            self._send(t, 'master_to_slave', 'energy', out.packet)
        self._send(t, 'master_to_slave', 'pose', out.position)
        self._send(t, 'master_to_slave', 'twist', out.velocity)
        self._send(t, 'master_to_slave', 'grasp_force', float(out.grasp_force))
        self.rec['tank_master'].append(out.telemetry)
        self.rec['master_state'].append(np.concatenate([[t * 1e-9], out.state]))
        self.master.advance()

    def arm_nodes(self, t: int) -> tuple[dict, dict, dict, dict, dict]:
        """The plant's sensors, then every arm controller: (readings, requests, q, dq, forces)."""
        readings = self.world.sensors()                     # plant publishes sensors
        for o in self.observers:
            o.after_sensors(t, self.world, readings)
        requests, q, dq, forces = {}, {}, {}, {}
        for a, ctrl in self.controllers.items():
            r = readings[a]
            try:
                result = ctrl.request(t, r.q, r.dq, r.force, r.ee_position, self.command)
                requests[a] = result[0]
            except ValueError:                               # as the node: count, hold
                result = None
                self._reject(f'arm_{a}', 'controller_input')
                requests[a] = ctrl.hold_request(r.q, r.dq)
            for o in self.observers:
                o.after_control(t, a, result)
            q[a], dq[a], forces[a] = r.q, r.dq, r.force
            self.rec['joints'][a].append(np.concatenate([[t * 1e-9], r.q, r.dq, r.effort]))
        return readings, requests, q, dq, forces

    def slave_tank_node(self, k: int, t: int, readings, requests, q, dq, forces) -> dict:
        """The shared slave tank serves the arms; while it is dead the plant holds them."""
        if k == self.dies_k:
            for o in self.observers:
                o.on_tank_death(t)
        if k == self.restarts_k:                            # a new slave tank joins the running loop
            self.tank = SlaveTankSide(self.scenario)
            self.tank.rejoin(t)
            for o in self.observers:
                o.on_tank_rejoin(t)
        if self.dies_k is not None and self.dies_k <= k < self.restarts_k:
            commands = {a: self.world.hold_command(a) for a in self.controllers}   # no tank: the plant holds
        else:
            served = self.tank.serve(t, q, dq, requests, forces, {a: r.effort for a, r in readings.items()})
            if served.packet is not None:
                self._send(t, 'slave_to_master', 'energy', served.packet)
            self._send(t, 'slave_to_master', 'reflected_force', served.reflected_force)
            self.rec['tank_slave'].append(served.telemetry)
            commands = served.commands
        for a, cmd in commands.items():
            self.rec['commands'][a].append(cmd)
        return commands
