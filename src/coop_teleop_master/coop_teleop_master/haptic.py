"""The simulated haptic master of the cooperative transport (thesis 2.2.1, 4.1.4), ROS-free.

Device: a Cartesian 3-DOF point mass (a haptic handle with its gravity
compensated), m_m pddot + b_m pdot = f_op + f_m (the Cartesian form of (2.5)
with g_m compensated as in (2.6)).

Virtual plane (2.2.1, Fig. 2.2): the plane through ``plane_point`` with unit
normal v_m pointing towards the operator. The penetration of the handle,
max(0, (plane_point - p) . v_m), sets the desired grasp force with a spring,
f_h = k_plane x penetration. The reflected force f_e from the slaves is
applied along v_m, tau_m = J^T f_e v_m (2.6) (J = I for a Cartesian device).

Operator (4.1.4: "the operator actions is modeled with a PI controller"): the
hand tracks a reference handle position with a PID law. The reference moves
in the plane with the desired object velocity of 4.1.4,
pdot^ref = (0.1 pi / 16)[-sin(pi t / 16) e1 + cos(pi t / 16) e2] / velocity_scale
((e1, e2) = :func:`plane_axes`: x and y for the horizontal plane),
and sits at the depth that asks for ``grasp_force_N`` (ramped in over
``grasp_ramp_s`` from the initial grasp force), so the operator keeps pressing
however hard the reflected force pushes back. With a device
(``master.operator.device`` joy or twist) the device moves that reference instead
(:mod:`.devices`); the hand, the plane and the reflection stay as they are.

What is sent to the slaves: the in-plane handle velocity (the desired object
velocity, (2.2.1)) and f_h.
"""

from __future__ import annotations

import math

import numpy as np

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import TransportScenario
from coop_teleop_runtime.safe_state import smooth_step



def plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """In-plane unit axes (e1, e2) of the virtual plane with unit normal v_m: e1 = the world x axis
    projected into the plane (y if x is along v_m), e2 = v_m x e1.  For v_m = z: e1 = x, e2 = y
    exactly, the horizontal circle of 4.1.4; a tilted plane makes the operator's circle, and
    hence the commanded object path, three-dimensional (the DIA10 transport)."""
    n = np.asarray(normal, dtype=float)
    for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        e1 = axis - float(axis @ n) * n
        if np.linalg.norm(e1) > 1e-6:
            e1 = e1 / np.linalg.norm(e1)
            return e1, np.cross(n, e1)
    raise ScenarioError(f'master.plane_normal {n.tolist()} has no in-plane axis')


def _unit(v, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a))
    if a.shape != (3,) or not math.isfinite(n) or n == 0.0:
        raise ScenarioError(f'{what} must be a non-zero 3-vector, got {v!r}')
    return a / n


class HapticMaster:
    """Device + virtual plane + operator; the interface of :class:`~.onedof.OneDofMaster`."""

    def __init__(self, mass=0.5, damping=2.0, plane_point=(0.0, 0.0, 0.0), plane_normal=(0.0, 0.0, 1.0),
                 plane_stiffness=500.0, kp=2000.0, kd=100.0, ki=4000.0, speed=0.1 * math.pi / 16,
                 omega=math.pi / 16, grasp_force_N=10.0, grasp_ramp_s=2.0, initial_grasp_N=0.0,
                 velocity_scale=1.0, force_scale=1.0) -> None:
        for name, v in (('mass', mass), ('plane_stiffness', plane_stiffness), ('velocity_scale', velocity_scale)):
            if not (math.isfinite(v) and v > 0):
                raise ScenarioError(f'master.{name} must be > 0, got {v!r}')
        for name, v in (('damping', damping), ('kp', kp), ('kd', kd), ('ki', ki), ('grasp_force_N', grasp_force_N),
                        ('grasp_ramp_s', grasp_ramp_s), ('initial_grasp_N', initial_grasp_N),
                        ('force_scale', force_scale)):
            if not (math.isfinite(v) and v >= 0):
                raise ScenarioError(f'master.{name} must be >= 0, got {v!r}')
        self.mass, self.damping = float(mass), float(damping)
        self.plane_point = np.asarray(plane_point, dtype=float)
        self.normal = _unit(plane_normal, 'master.plane_normal')
        self.plane_axes = plane_axes(self.normal)
        self.k_plane = float(plane_stiffness)
        self.kp, self.kd, self.ki = float(kp), float(kd), float(ki)
        self.speed, self.omega = float(speed), float(omega)
        self.grasp_force = float(grasp_force_N)
        self.ramp = float(grasp_ramp_s)
        self.initial_grasp = float(initial_grasp_N)
        self.velocity_scale, self.force_scale = float(velocity_scale), float(force_scale)
        self.t = 0.0
        # what moves the reference instead of the scripted circle (devices.DeviceReference), if anything
        self.reference_source = None
        self.p = self._reference(0.0)[0]
        self.v = np.zeros(3)
        self._integral = np.zeros(3)
        self.last_operator_force = np.zeros(3)

    @classmethod
    def from_scenario(cls, sc: TransportScenario) -> 'HapticMaster':
        cfg = dict(sc.master)
        op = dict(cfg.pop('operator'))
        for device_key in ('device', 'joy', 'twist'):      # devices.attach_device reads them
            op.pop(device_key)
        if op['initial_grasp_N'] is None:
            sq = sc.object.initial_squeeze_N
            op['initial_grasp_N'] = float(sq[0] if isinstance(sq, tuple) else sq)
        model = Phantom3RMaster if cfg.pop('device') == 'phantom3r' else cls
        return model(**cfg, **op, velocity_scale=sc.operator.velocity_scale, force_scale=sc.operator.force_scale)

    # ------------------------------------------------------------------ operator
    def _target_grasp(self, t: float) -> float:
        if self.ramp <= 0.0 or t >= self.ramp:
            return self.grasp_force
        s = smooth_step(t / self.ramp)
        return self.initial_grasp + (self.grasp_force - self.initial_grasp) * s

    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference handle position and velocity of the operator at time t."""
        if self.reference_source is not None:
            return self.reference_source.reference(t)
        a = self.speed / self.velocity_scale
        w = self.omega
        # in-plane circle (4.1.4) in the plane's (e1, e2), starting at the plane point
        e1, e2 = self.plane_axes
        c, sn = math.cos(w * t), math.sin(w * t)
        p = (a / w * (c - 1.0)) * e1 + (a / w * sn) * e2
        v = (-a * sn) * e1 + (a * c) * e2
        depth = self._target_grasp(t) / self.k_plane
        return self.plane_point + p - depth * self.normal, v

    def operator_force(self) -> np.ndarray:
        return self._operator_force()[0]

    def _operator_force(self) -> tuple[np.ndarray, np.ndarray]:
        """(the operator's force, the reference position it follows) at the device's time."""
        p_ref, v_ref = self._reference(self.t)
        e = p_ref - self.p
        return self.kp * e + self.kd * (v_ref - self.v) + self.ki * self._integral, p_ref

    # ------------------------------------------------------------------ interface
    @property
    def position(self) -> np.ndarray:
        return self.p.copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.v.copy()

    def penetration(self) -> float:
        return max(0.0, float((self.plane_point - self.p) @ self.normal))

    def reflect(self, f_e: np.ndarray) -> np.ndarray:
        """tau_m = f_e v_m  (2.6): the slaves' grasp force pushes the handle out of the plane."""
        return self.force_scale * float(np.asarray(f_e)[0]) * self.normal

    def outputs(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(position, in-plane velocity = desired object velocity, f_h = k_plane x penetration)."""
        v_plane = self.v - float(self.v @ self.normal) * self.normal
        return self.p.copy(), self.velocity_scale * v_plane, self.k_plane * self.penetration()

    def step(self, actuator_force: np.ndarray, dt: float) -> None:
        f_op, p_ref = self._operator_force()
        self.last_operator_force = f_op
        self._integral += (p_ref - self.p) * dt
        a = (f_op + np.asarray(actuator_force, dtype=float) - self.damping * self.v) / self.mass
        self.v = self.v + a * dt
        self.p = self.p + self.v * dt
        self.t += dt


class Phantom3RMaster(HapticMaster):
    """A Phantom-like 3R haptic device (``master.device: phantom3r``) instead of the Cartesian mass.

    Kinematics: base yaw q1 about z, shoulder q2 and elbow q3 about horizontal axes,
    links l1 = l2 = 0.21 m (a PHANToM Premium 1.5-like workspace):

        p = p_b + [c1 r, s1 r, l1 s2 + l2 s23],   r = l1 c2 + l2 c23.

    Dynamics in joint space, gravity compensated by the device ((2.5) with g_m
    cancelled as in (2.6)):

        M(q) q̈ + B q̇ = J(q)ᵀ (f_op + f_m),   M(q) = m Jᵀ J + I_r 1,

    i.e. the handle is a point mass m (``mass``) at the tip plus a rotor inertia
    I_r = 1e-4 kg m² per joint, B = ``damping`` x l1² per joint (the Cartesian
    device's damping seen at the tip), f_m = τ_m mapped through Jᵀ: the
    reflected force acts along the plane normal as in (2.6), τ_m = Jᵀ f_e v_m.
    Integrated semi-implicitly (q̇ then q) per sample; the handle position and
    velocity the rest of the master side sees are p(q) and J(q) q̇.  The device
    base p_b is placed so that the start of the operator's reference is reached
    at the well-conditioned pose q_home = (0, π/4, -π/2) (handle 0.30 m in front).
    """

    LINKS = (0.21, 0.21)
    ROTOR_INERTIA = 1e-4          # kg m^2 per joint
    Q_HOME = (0.0, math.pi / 4, -math.pi / 2)

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.q = np.array(self.Q_HOME, dtype=float)
        self.dq = np.zeros(3)
        self.base = self.p - self._fk(self.q)
        self.B = self.damping * self.LINKS[0] ** 2

    def _fk(self, q) -> np.ndarray:
        l1, l2 = self.LINKS
        r = l1 * math.cos(q[1]) + l2 * math.cos(q[1] + q[2])
        return np.array([math.cos(q[0]) * r, math.sin(q[0]) * r,
                         l1 * math.sin(q[1]) + l2 * math.sin(q[1] + q[2])])

    def jacobian(self, q=None) -> np.ndarray:
        q = self.q if q is None else q
        l1, l2 = self.LINKS
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        r = l1 * math.cos(q[1]) + l2 * math.cos(q[1] + q[2])
        dr2 = -l1 * math.sin(q[1]) - l2 * math.sin(q[1] + q[2])
        dr3 = -l2 * math.sin(q[1] + q[2])
        dz2 = l1 * math.cos(q[1]) + l2 * math.cos(q[1] + q[2])
        dz3 = l2 * math.cos(q[1] + q[2])
        return np.array([[-s1 * r, c1 * dr2, c1 * dr3],
                         [c1 * r, s1 * dr2, s1 * dr3],
                         [0.0, dz2, dz3]])

    def manipulability(self) -> float:
        J = self.jacobian()
        return float(abs(np.linalg.det(J)))

    def step(self, actuator_force: np.ndarray, dt: float) -> None:
        f_op, p_ref = self._operator_force()
        self.last_operator_force = f_op
        self._integral += (p_ref - self.p) * dt
        J = self.jacobian()
        M = self.mass * J.T @ J + self.ROTOR_INERTIA * np.eye(3)
        tau = J.T @ (f_op + np.asarray(actuator_force, dtype=float)) - self.B * self.dq
        self.dq = self.dq + np.linalg.solve(M, tau) * dt
        self.q = self.q + self.dq * dt
        self.p = self.base + self._fk(self.q)
        self.v = self.jacobian() @ self.dq
        self.t += dt
