"""The arm controller of the cooperative transport, as the arm controller node uses it (ROS-free).

Wraps :class:`~coop_teleop_slave.cooperative.CooperativeArmController` with
what the node graph adds around the control law:

* the arm's *nominal* model, built from the robot file and the scenario's
  ``controller.nominal_error`` (4.1.4: kinematic and dynamic parameters 10 %
  high); the plant's true parameters are never read;
* the desired contact force of this arm from the delivered grasp force,
  (3.21) via :class:`ContactForces`;
* what the slave side does not trust from the wire: the commanded velocity
  and grasp force are limited to configured bounds, and a command older than
  ``command_timeout_s`` (lost link) makes the desired velocity zero; when
  commands come again the velocity is blended back in over
  ``resume_ramp_s`` (2 s, a smooth step);
* operator scaling: master velocity x ``operator.velocity_scale``, grasp force
  x ``operator.grasp_scale``;
* the torque split of Remark 4: the estimated gravity torque g^(q) = Y(q,0,0,0) a^
  goes around the slave tank, the rest through it.

Requests (:mod:`coop_teleop_slave.arm_request`): a torque-controlled arm asks for a
:class:`TorqueRequest` (the torque the slave tank meters, the gravity compensation around
it); a position-controlled arm (``controller.mode: velocity``, the hardware bridge) runs the
kinematic cooperative control of Table 3.1 / Theorem 2 and asks for a :class:`PositionRequest`
with qdot_ref = u (3.16) and q_ref = integral of u dt, which the slave tank meters and saturates
as a servo spring (``slave_side``); its hold request is q_ref = q (stay in place), the
position-mode analogue of the damping-plus-gravity hold of torque mode.
"""

from __future__ import annotations

import math

import numpy as np

from coop_teleop_description import load_arm
from coop_teleop_description.checks import real
from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import TransportScenario
from coop_teleop_runtime.safe_state import Ramp, SafeState, SafeStateMachine
from coop_teleop_runtime.tunable import refuse_unknown

from .arm_request import ArmRequest, PositionRequest, TorqueRequest
from .cooperative import ContactForces, CooperativeArmController, CooperativeGains


def diagnostics_layout(n: int, m: int, n_b: int, n_a: int) -> list[tuple[str, int]]:
    """Names and sizes of the blocks of an arm's diagnostics array (after the stamp)."""
    return [('sigma', n), ('eps', m), ('f_tilde', m), ('f_tilde_f', m), ('pdot_o_d', m), ('f_d', m),
            ('b_hat', n_b), ('a_hat', n_a), ('command_age_s', 1)]


def nominal_arm_model(sc: TransportScenario, arm: str):
    """The arm as its controller knows it: the robot file placed at the base, with the scenario's
    ``controller.nominal_error`` (4.1.4: kinematic and dynamic parameters 10 % high)."""
    spec = sc.arm(arm)
    err = sc.controller.nominal_error
    nominal = load_arm(spec.robot).placed(spec.base_xyz, spec.base_rpy, name=arm)
    return nominal.scaled(1.0 + err.kinematic, 1.0 + err.dynamic)


class TransportArmController:
    def __init__(self, controller: CooperativeArmController, arm_index: int, normals: np.ndarray,
                 object_mass: float, gravity, command_timeout_s: float = 0.5, max_velocity: float = 0.5,
                 max_grasp_force_N: float = 50.0, velocity_scale: float = 1.0, grasp_scale: float = 1.0,
                 hold_damping: float = 5.0, resume_ramp_s: float = 2.0, name: str | None = None) -> None:
        self.ctrl = controller
        self.n = controller.n
        self.index = arm_index
        self._contact = ContactForces(normals, object_mass, gravity)   # f_i^d of (3.21)
        self.command_timeout_ns = int(command_timeout_s * 1e9)
        self.max_velocity = float(max_velocity)
        self.max_grasp = float(max_grasp_force_N)
        self.velocity_scale = float(velocity_scale)
        self.grasp_scale = float(grasp_scale)
        self.hold_damping = float(hold_damping)
        self.resume_ramp_s = float(resume_ramp_s)
        # WAITING for the first command, RUNNING, PEER_LOST (stale link or lost master: velocity 0),
        # BLENDING (the velocity command, or after join_running the torque, ramps back in)
        self.state = SafeStateMachine(name or f'arm_controller_{arm_index}', SafeState.WAITING)
        self._resume = Ramp(self.resume_ramp_s, controller.dt, start=0.0)   # velocity after a lost link
        self._join = Ramp(self.resume_ramp_s, controller.dt)                # hold -> law (join_running)
        self._master_lost_at = -1              # newest command stamp when the master was reported gone
        self.last_output = None
        self.position_mode = controller.mode == 'velocity'     # position-controlled arm (hardware bridge)
        self.request_type = PositionRequest if self.position_mode else TorqueRequest
        n_a = 0 if controller.a_hat is None else controller.a_hat.size
        self.layout = diagnostics_layout(self.n, controller.m, controller.l, n_a)

    @classmethod
    def from_scenario(cls, sc: TransportScenario, arm: str) -> 'TransportArmController':
        spec = sc.arm(arm)
        index = sc.arms.index(spec)
        cfg, op = sc.controller, sc.operator
        nominal = nominal_arm_model(sc, arm)
        gravity = sc.plant.gravity
        try:
            gains = CooperativeGains.from_section(cfg.gains)
            ctrl = CooperativeArmController(nominal, gains, mode=cfg.mode, dt=sc.dt_s,
                                            task_axes=None if spec.task_axes is None else list(spec.task_axes),
                                            gravity=gravity)
        except ValueError as exc:
            raise ScenarioError(f'controller for arm {arm!r}: {exc}') from exc
        normals = np.array([a.grasp_normal for a in sc.arms], dtype=float)
        return cls(ctrl, index, normals, sc.object.mass, gravity,
                   command_timeout_s=cfg.command_timeout_s, max_velocity=cfg.max_velocity,
                   max_grasp_force_N=cfg.max_grasp_force_N, velocity_scale=op.velocity_scale,
                   grasp_scale=op.grasp_scale, hold_damping=cfg.hold_damping,
                   resume_ramp_s=max(cfg.resume_ramp_s, 1e-9), name=f'arm_controller_{arm}')

    # ------------------------------------------------------------------ helpers
    def desired(self, t_ns: int, command) -> tuple[np.ndarray, float, float]:
        """(pdot_o^d, grasp force, command age) after scaling, bounds and the link-loss rule."""
        if command.stamp_ns < 0:
            return np.zeros(3), 0.0, -1.0          # nothing received yet (age -1)
        age_ns = t_ns - command.stamp_ns
        v = self.velocity_scale * np.asarray(command.velocity, dtype=float)
        speed = math.hypot(*v.tolist())
        if speed > self.max_velocity:
            v = v * (self.max_velocity / speed)
        if age_ns > self.command_timeout_ns or command.stamp_ns <= self._master_lost_at:
            v = np.zeros(3)                    # lost link or master: the velocity command falls to zero
            self._resume.restart()
            if self.state.state is not SafeState.PEER_LOST:     # the reason is worded once, at the change
                self.state.to(SafeState.PEER_LOST, t_ns, 'master lost' if command.stamp_ns <= self._master_lost_at
                              else f'command {age_ns * 1e-9:.3f} s old')
        elif not self._resume.done:
            # the link is back (or first command): blend the velocity in, so nothing jumps
            v = self._resume.advance() * v
            self.state.to(SafeState.BLENDING, t_ns, 'command back: blending the velocity in')
        grasp = min(max(self.grasp_scale * float(command.grasp_force), 0.0), self.max_grasp)
        return v, grasp, age_ns * 1e-9

    def desired_contact_force(self, grasp: float) -> np.ndarray:
        """This arm's f_i^d of (3.21) for the grasp force ``grasp``, with p̈_o^d = 0."""
        return self._contact(grasp)[self.index]

    def gravity_torque(self, q) -> np.ndarray:
        """g^(q) = Y(q, 0, 0, 0) a^ of the nominal model (zero in velocity mode)."""
        if self.ctrl.dyn is None:
            return np.zeros(self.n)
        z = np.zeros(self.n)
        return self.ctrl.dyn.torque_regressor(q, z, z) @ self.ctrl.a_hat

    # ------------------------------------------------------------------ one tick
    def request(self, t_ns, q, dq, force, ee, command) -> tuple[ArmRequest, np.ndarray | None]:
        """One tick: (TorqueRequest or, in position mode, PositionRequest; diagnostics)."""
        if ee is None:
            raise ValueError('no end-effector position measured yet')
        if command.stamp_ns < 0:
            # nothing from the master yet: hold, do not squeeze or let go on a guess
            return self.hold_request(q, dq, force), None
        v, grasp, age = self.desired(t_ns, command)
        f_d = self.desired_contact_force(grasp)
        gravity = self.gravity_torque(q)
        out = self.ctrl.step(q, dq, ee, force, v, f_d)
        self.last_output = out
        ax = list(self.ctrl.task_axes)
        diag = np.concatenate([out.sigma if out.sigma is not None else np.zeros(self.n), out.eps, out.f_tilde,
                               out.f_tilde_f, v[ax], f_d[ax], out.b_hat,
                               out.a_hat if out.a_hat is not None else [], [age]])
        if self.position_mode:
            self._running_when_blended(t_ns)
            return PositionRequest(out.q_ref, out.qdot_ref), diag   # Theorem 2: q_ref = integral of u, qdot_ref = u (3.16)
        metered = out.tau - gravity
        if not self._join.done:
            # joined a running loop (restarted): blend from the grasp-keeping hold into the law
            s = self._join.advance()
            metered = s * metered + (1.0 - s) * self.hold_request(q, dq, force).metered
        self._running_when_blended(t_ns)
        return TorqueRequest.of_fresh(metered, gravity), diag

    def _running_when_blended(self, t_ns: int) -> None:
        if self._resume.done and self._join.done:
            self.state.to(SafeState.RUNNING, t_ns, 'the control law is in charge')

    def master_lost(self, command) -> None:
        """The master is gone (liveliness): what it sent is not followed any more; commands sent
        after this (a restarted master) are blended in again like after a lost link."""
        self._master_lost_at = max(command.stamp_ns, 0)

    def join_running(self) -> bool:
        """This controller starts inside a loop that is already running (a restarted node): its
        estimates start again from the nominal model, so its torque is blended in from the
        grasp-keeping hold over ``resume_ramp_s`` (smooth step) instead of switched on."""
        self._join.restart()
        return True

    # ------------------------------------------------------------------ run-time parameters
    GAIN_PREFIX = 'gains.'
    RUNTIME = {     # name -> description (the controller's run-time gains, then this wrapper's settings)
        'gains.K_v': 'K_v of (3.19), times the identity; > 0',
        'gains.lambda_k': 'lambda_k of (3.20); > 0',
        'gains.K_d': 'K_d of (3.40), times the identity; > 0 (torque mode)',
        'velocity_scale': 'the received master velocity is scaled by this; > 0',
        'grasp_scale': 'the received grasp force is scaled by this; > 0',
        'max_velocity': 'limit of the desired object speed [m/s]; >= 0',
        'max_grasp_force_N': 'limit of the desired grasp force [N]; > 0',
    }
    _ATTRIBUTE = {'velocity_scale': 'velocity_scale', 'grasp_scale': 'grasp_scale', 'max_velocity': 'max_velocity',
                  'max_grasp_force_N': 'max_grasp'}        # setting -> attribute

    def runtime_parameters(self) -> dict[str, float]:
        """Name -> current value, in the order of RUNTIME (``gains.K_d`` in torque mode only)."""
        c = self.ctrl
        gains = {'K_v': c.K_v[0, 0], 'lambda_k': c.lambda_k, 'K_d': None if c.K_d is None else c.K_d[0, 0]}
        out = {self.GAIN_PREFIX + g: float(gains[g]) for g in c.runtime_gains}
        out.update({name: float(getattr(self, attr)) for name, attr in self._ATTRIBUTE.items()})
        return out

    def _checked(self, changes: dict[str, float]) -> dict[str, float]:
        """The values ``changes`` would set; ValueError naming the first refused key and why."""
        refuse_unknown(changes, self.runtime_parameters())
        out = {}
        for name, value in changes.items():
            out[name] = real(name, value, 0.0, strict=name != 'max_velocity')
        return out

    def check_parameters(self, changes: dict[str, float]) -> None:
        self._checked(changes)

    def apply_parameters(self, changes: dict[str, float]) -> None:
        """All of ``changes`` or none (ValueError); a gain takes its derived constants along."""
        for name, value in self._checked(changes).items():
            if name.startswith(self.GAIN_PREFIX):
                self.ctrl.set_gain(name[len(self.GAIN_PREFIX):], value)
            else:
                setattr(self, self._ATTRIBUTE[name], value)

    def hold_request(self, q, dq, force=None) -> ArmRequest:
        """Safe request when this tick's inputs cannot be used: damping plus gravity compensation
        (torque mode), or stay where the arm is, q_ref = q and qdot_ref = 0 (position mode).

        With the measured contact ``force`` (torque mode; used before the first master command,
        when the inputs are fine but there is nothing to do yet) the hold also carries the
        estimated contact torque F(q, f) b^ = J^(q)ᵀ f of (3.40), so the arm keeps the grasp it
        has instead of relaxing onto the object's spring (with 200 ms of delay that relaxation
        would open a contact before the first command arrives)."""
        if self.position_mode:
            return PositionRequest(q, np.zeros(self.n))
        metered = -self.hold_damping * np.asarray(dq, dtype=float)
        if force is not None:
            f = np.asarray(force, dtype=float)
            if f.shape == (3,) and np.isfinite(f).all():
                metered = metered + self.ctrl.kin.terms(np.asarray(q, float), None).F(f) @ self.ctrl.b_hat
        return TorqueRequest(metered, self.gravity_torque(q))
