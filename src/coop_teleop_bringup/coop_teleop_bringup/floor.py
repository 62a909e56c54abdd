"""The graph's computation in one plain Python loop, without ROS (the "floor").

Same cores, same order as the lockstep graph: per tick the links deliver what
is due, the master side runs, the plant's sensors are read, every arm
controller runs, the shared slave tank serves them, and the plant steps. It
is the reference the node graph is tested against (same seed, same numbers)
and the baseline of the benchmarks: whatever the graph costs beyond this loop
is executor and messaging.
"""

from __future__ import annotations

import time

import numpy as np

from coop_teleop_channel.relay_node import links_from_scenario
from coop_teleop_channel.tank_port import EnergyPacketError
from coop_teleop_master.master_side import MasterSide
from coop_teleop_sim.world import build_world
from coop_teleop_slave.arm_control import MasterCommand, build_arm_controller
from coop_teleop_slave.slave_side import SlaveTankSide


def run_floor(scenario: dict, tank_death: tuple[float, float] | None = None,
              record_object: bool = False) -> dict:
    """Run the scenario; returns recorded arrays (the same quantities the graph records).

    ``tank_death = (dies_s, restarts_s)``: the slave tank is gone from ``dies_s`` on (the plant
    holds every arm with its brake, ``hold_command``, nothing goes to the master) and a new one
    joins at ``restarts_s`` (``SlaveTankSide.rejoin``), as in the node-death test without ROS.
    """
    world = build_world(scenario)
    master = MasterSide(scenario)
    tank = SlaveTankSide(scenario)
    dt_s = float(scenario['dt_s'])
    dies_k, restarts_k = ((int(round(tank_death[0] / dt_s)), int(round(tank_death[1] / dt_s)))
                          if tank_death is not None else (None, None))
    links = links_from_scenario(scenario)
    controllers = {a: build_arm_controller(scenario, a) for a, _ in tank.arms}
    command = MasterCommand()
    dt_ns = int(round(scenario['dt_s'] * 1e9))
    n_ticks = int(round(scenario['duration_s'] / scenario['dt_s']))
    rec = {'tank_master': [], 'tank_slave': [], 'master_state': [],
           'joints': {a: [] for a in controllers}, 'commands': {a: [] for a in controllers}, 'object': []}
    m2s, s2m = links['master_to_slave'], links['slave_to_master']
    rejected: dict[str, int] = {}

    def receive(port, data) -> None:                        # as the nodes: a bad packet is counted
        try:
            port.receive(data)
        except EnergyPacketError as exc:
            rejected[f'energy_{exc.reason}'] = rejected.get(f'energy_{exc.reason}', 0) + 1

    cost = {'master': 0.0, 'controllers': 0.0, 'tank': 0.0, 'plant': 0.0, 'links': 0.0}
    wall0 = time.perf_counter()
    try:
        for k in range(n_ticks):
            t = k * dt_ns
            c0 = time.perf_counter()
            for name, value, stamp in m2s.poll(t):          # relay, master -> slave
                if name == 'energy':
                    receive(tank.port, value)
                elif name == 'pose':
                    command.update('position', value, stamp)
                elif name == 'twist':
                    command.update('velocity', value, stamp)
                elif name == 'grasp_force':
                    command.update('grasp_force', value, stamp)
            for name, value, _ in s2m.poll(t):              # relay, slave -> master
                if name == 'energy':
                    receive(master.port, value)
                else:
                    master.f_env = value
            c1 = time.perf_counter()
            out = master.tick(t)                            # master node
            if out.packet is not None:
                m2s.send(t, ('energy', out.packet, t))
            m2s.send(t, ('pose', out.position, t))
            m2s.send(t, ('twist', out.velocity, t))
            m2s.send(t, ('grasp_force', float(out.grasp_force), t))
            rec['tank_master'].append(out.telemetry)
            rec['master_state'].append(np.concatenate([[t * 1e-9], out.state]))
            master.advance()
            c2 = time.perf_counter()
            readings = world.sensors()                      # plant publishes sensors
            requests, q, dq, forces = {}, {}, {}, {}
            for a, ctrl in controllers.items():             # arm controller nodes
                r = readings[a]
                try:
                    metered, gravity, _ = ctrl.step(t, r.q, r.dq, r.force, r.ee_position, command)
                except ValueError:                           # as the node: count, hold
                    rejected['controller_input'] = rejected.get('controller_input', 0) + 1
                    metered, gravity, _ = ctrl.hold(r.q, r.dq)
                requests[a] = np.vstack([metered, gravity])
                q[a], dq[a], forces[a] = r.q, r.dq, r.force
                rec['joints'][a].append(np.concatenate([[t * 1e-9], r.q, r.dq, r.effort]))
            c3 = time.perf_counter()
            if k == restarts_k:                             # a new slave tank joins the running loop
                tank = SlaveTankSide(scenario)
                tank.rejoin(t)
            if dies_k is not None and dies_k <= k < restarts_k:
                commands = {a: world.hold_command(a) for a in controllers}   # no tank: the plant holds
            else:
                served = tank.serve(t, q, dq, requests, forces,  # slave tank node
                                    {a: r.effort for a, r in readings.items()})
                if served.packet is not None:
                    s2m.send(t, ('energy', served.packet, t))
                s2m.send(t, ('reflected_force', served.reflected_force, t))
                rec['tank_slave'].append(served.telemetry)
                commands = served.commands
            for a, cmd in commands.items():
                rec['commands'][a].append(cmd)
            c4 = time.perf_counter()
            world.step(commands)                            # plant steps
            c5 = time.perf_counter()
            if record_object:                               # after the step: the state at t + dt
                gt = world.ground_truth()
                rec['object'].append(np.concatenate([[t * 1e-9 + dt_s], gt['object_position'],
                                                     gt['object_velocity'],
                                                     list(gt['normal_deformation'].values())]))
            cost['links'] += c1 - c0
            cost['master'] += c2 - c1
            cost['controllers'] += c3 - c2
            cost['tank'] += c4 - c3
            cost['plant'] += c5 - c4
    finally:
        world.close()
    wall = time.perf_counter() - wall0
    out = {'tank_master': np.array(rec['tank_master']), 'tank_slave': np.array(rec['tank_slave']),
           'master_state': np.array(rec['master_state']),
           'joints': {a: np.array(v) for a, v in rec['joints'].items()},
           'commands': {a: np.array(v) for a, v in rec['commands'].items()},
           'object': np.array(rec['object']),   # record_object: [t, p_o (3), pdot_o (3), deformation per arm]
           'wall_time_s': wall, 'ticks': n_ticks, 'rejected': rejected,
           'cost_per_tick_us': {k: v / n_ticks * 1e6 for k, v in cost.items()}}
    return out
