"""1-DOF slave of the thesis testbed (section 4.1.3) simulated in PyBullet.

The slave manipulator (4.18b)

    m_t p̈_s + b_t ṗ_s = f_s + f_e

is a single prismatic joint of mass ``m_t`` driven in force (torque) control,
touching the compliant wall (4.21)

    f_e = -k_e p_u - b_e |p_u| ṗ_u,   p_u = max(0, p_s - p_sw).

Modelling choices (all deliberate and tested in ``test/sim/test_onedof_plant.py``):

* PyBullet integrates the joint (Featherstone ABA + semi-implicit Euler at the
  fixed step ``dt``: ``v⁺ = v + dt·F/m``, ``p⁺ = p + dt·v⁺``).
* PyBullet adds **no** damping of its own: the default velocity motor is disabled
  (``VELOCITY_CONTROL`` with ``force=0``), ``linearDamping``, ``angularDamping``
  and ``jointDamping`` are set to 0.  The viscous term ``-b_t ṗ_s`` of (4.18b) and
  the wall force (4.21) are computed here from the state at the beginning of the
  step and applied, together with ``f_s``, as one joint force via
  ``TORQUE_CONTROL`` (explicit in the forces, which is what a force-controlled
  plant with a force sensor sees).
* The joint axis is the world x axis and the world gravity is along -z, so
  gravity has no component along the joint (the testbed moves horizontally).
* ``numSubSteps=0``: one ``stepSimulation`` is exactly one step of ``dt``.
* The force-sensor reading ``f_e`` is the true wall force at the reported state
  plus optional Gaussian noise from a private ``numpy`` generator seeded with
  ``seed`` (same seed → identical trajectory and readings).

Energy bookkeeping uses the position increment ``Δp = p⁺ - p`` of each step, the
same discrete port energy a passivity layer counts (``ΔE = f Δp``)::

    work_in           = Σ f_s Δp                       (energy put in by the actuator)
    dissipated_damping = Σ b_t v Δp                    (viscous loss of (4.18b))
    dissipated_wall    = Σ b_e |p_u| ṗ_u Δp            (loss of the wall damper of (4.21))
    wall_spring_work   = Σ k_e p_u Δp                  (work stored in the wall spring)
    kinetic            = ½ m_t v²,  wall_potential = ½ k_e p_u²

and ``residual = work_in - (ΔKE + dissipated + ΔP_wall)`` measures the
integrator's own energy error (``O(dt)`` in total; see the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from coop_teleop_description.checks import real
from coop_teleop_description.scenario_model import DEFAULT_GRAVITY

from .pybullet_client import OwnsPhysicsClient

__all__ = ['OneDofState', 'OneDofEnergy', 'OneDofPlant', 'wall_force']


def wall_force(p_s: float, v_s: float, wall_position: float, stiffness: float,
               damping: float) -> float:
    """Environment force of the compliant wall, thesis eq. (4.21).

    ``f_e = -k_e p_u - b_e |p_u| ṗ_u`` with ``p_u = 0`` if ``p_s < p_sw`` and
    ``p_u = p_s - p_sw`` otherwise (so ``ṗ_u = ṗ_s`` while in contact).  The
    damping term vanishes at first touch (``p_u = 0``), so the force is
    continuous in ``p_s``.
    """
    p_u = p_s - wall_position
    if p_u <= 0.0:
        return 0.0
    return -stiffness * p_u - damping * abs(p_u) * v_s


@dataclass(frozen=True)
class OneDofState:
    """State of the 1-DOF slave after a step (or at reset).

    ``t`` [s], ``p`` [m], ``v`` [m/s]; ``f_e`` is the (noisy) force-sensor reading,
    ``f_e_true`` the wall force (4.21) at (p, v); ``f_s`` the actuator force of the
    step that led here; ``p_u`` the wall penetration of (4.21).
    """

    t: float
    p: float
    v: float
    f_e: float
    f_e_true: float
    f_s: float
    p_u: float
    in_contact: bool


@dataclass(frozen=True)
class OneDofEnergy:
    """Cumulative energy bookkeeping since the last reset (joules)."""

    work_in: float
    dissipated_damping: float
    dissipated_wall: float
    wall_spring_work: float
    kinetic: float
    wall_potential: float
    initial_energy: float

    @property
    def dissipated(self) -> float:
        return self.dissipated_damping + self.dissipated_wall

    @property
    def stored(self) -> float:
        return self.kinetic + self.wall_potential

    @property
    def residual(self) -> float:
        """work_in - (ΔKE + ΔP_wall + dissipated): the integrator's energy error."""
        return self.work_in - (self.stored - self.initial_energy + self.dissipated)


class OneDofPlant(OwnsPhysicsClient):
    """PyBullet prismatic-joint slave of section 4.1.3 (eqs. 4.18b, 4.21), Table 4.1 defaults.

    Parameters: ``mass`` m_t [kg] (> 0), ``damping`` b_t [N s/m] (>= 0),
    ``wall_position`` p_sw [m], ``wall_stiffness`` k_e [N/m] (>= 0),
    ``wall_damping`` b_e [N s/m²] (>= 0), ``dt`` [s] (> 0), ``p0`` initial
    position, ``force_noise_std`` [N] (>= 0) standard deviation of the sensor noise,
    ``seed`` for the noise generator, ``v0`` initial velocity.  Each instance owns its own PyBullet
    physics client (``p.DIRECT``), so several plants can coexist in a process.
    """

    JOINT = 0

    def __init__(self, mass: float = 1.0, damping: float = 1.0, wall_position: float = 0.15,
                 wall_stiffness: float = 25.0, wall_damping: float = 10.0, dt: float = 0.001,
                 p0: float = 0.0, force_noise_std: float = 0.0, seed: int = 0, v0: float = 0.0):
        self.mass = real('mass', mass, 0.0, strict=True)
        self.damping = real('damping', damping, 0.0)
        self.wall_position = real('wall_position', wall_position)
        self.wall_stiffness = real('wall_stiffness', wall_stiffness, 0.0)
        self.wall_damping = real('wall_damping', wall_damping, 0.0)
        self.dt = real('dt', dt, 0.0, strict=True)
        self.force_noise_std = real('force_noise_std', force_noise_std, 0.0)
        self._seed = seed
        self._cid = p.connect(p.DIRECT)
        if self._cid < 0:
            raise RuntimeError('could not start a PyBullet DIRECT physics client')
        self._build()
        self.reset(p0, v0, seed=seed)

    # ------------------------------------------------------------------ set-up
    def _build(self) -> None:
        cid = self._cid
        p.resetSimulation(physicsClientId=cid)
        # gravity along -z, joint along x: no gravity component along the joint axis
        p.setGravity(*DEFAULT_GRAVITY, physicsClientId=cid)
        p.setTimeStep(self.dt, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=cid)
        rail = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.5, 0.005, 0.005],
                                   rgbaColor=[0.5, 0.5, 0.5, 1], physicsClientId=cid)
        cart = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.02, 0.02, 0.02],
                                   rgbaColor=[0.1, 0.3, 0.9, 1], physicsClientId=cid)
        # fixed base (mass 0), one prismatic link along x; no collision shapes at all:
        # the wall is the analytic force (4.21), not a PyBullet contact.
        self._body = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=rail,
            basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1],
            linkMasses=[self.mass], linkCollisionShapeIndices=[-1],
            linkVisualShapeIndices=[cart], linkPositions=[[0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
            linkJointTypes=[p.JOINT_PRISMATIC], linkJointAxis=[[1, 0, 0]],
            physicsClientId=cid)
        for link in (-1, self.JOINT):
            p.changeDynamics(self._body, link, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, physicsClientId=cid)
        p.changeDynamics(self._body, self.JOINT, maxJointVelocity=1.0e4, physicsClientId=cid)
        # disable the default velocity motor: pure force control
        p.setJointMotorControl2(self._body, self.JOINT, p.VELOCITY_CONTROL, force=0.0,
                                physicsClientId=cid)

    def reset(self, p0: float = 0.0, v0: float = 0.0, seed: int | None = None) -> OneDofState:
        """Reset position, velocity, time, energy bookkeeping and (optionally) the noise seed."""
        p0 = real('p0', p0)
        v0 = real('v0', v0)
        if seed is not None:
            self._seed = seed
        self._rng = np.random.default_rng(self._seed)
        p.resetJointState(self._body, self.JOINT, p0, v0, physicsClientId=self._cid)
        self._t = 0.0
        self._steps = 0
        self._p, self._v = self._read_joint()
        self._work_in = 0.0
        self._diss_damp = 0.0
        self._diss_wall = 0.0
        self._spring_work = 0.0
        self._initial_energy = self._kinetic() + self._wall_potential()
        self._state = self._make_state(f_s=0.0)
        return self._state

    # ------------------------------------------------------------------ helpers
    def _read_joint(self) -> tuple[float, float]:
        pos, vel, _, _ = p.getJointState(self._body, self.JOINT, physicsClientId=self._cid)
        return float(pos), float(vel)

    def _p_u(self, pos: float) -> float:
        return max(0.0, pos - self.wall_position)

    def _kinetic(self) -> float:
        return 0.5 * self.mass * self._v * self._v

    def _wall_potential(self) -> float:
        pu = self._p_u(self._p)
        return 0.5 * self.wall_stiffness * pu * pu

    def _make_state(self, f_s: float) -> OneDofState:
        f_true = wall_force(self._p, self._v, self.wall_position, self.wall_stiffness,
                            self.wall_damping)
        f_meas = f_true
        if self.force_noise_std > 0.0:
            f_meas = f_true + float(self._rng.normal(0.0, self.force_noise_std))
        pu = self._p_u(self._p)
        return OneDofState(t=self._t, p=self._p, v=self._v, f_e=f_meas, f_e_true=f_true,
                           f_s=f_s, p_u=pu, in_contact=pu > 0.0)

    # ------------------------------------------------------------------ API
    @property
    def state(self) -> OneDofState:
        return self._state

    @property
    def physics_client(self) -> int:
        return self._cid

    @property
    def body_id(self) -> int:
        return self._body

    @property
    def energy(self) -> OneDofEnergy:
        return OneDofEnergy(work_in=self._work_in, dissipated_damping=self._diss_damp,
                            dissipated_wall=self._diss_wall, wall_spring_work=self._spring_work,
                            kinetic=self._kinetic(), wall_potential=self._wall_potential(),
                            initial_energy=self._initial_energy)

    @property
    def work_done(self) -> float:
        """Energy put in by the actuator force since reset, Σ f_s Δp."""
        return self._work_in

    def step(self, f_s: float) -> OneDofState:
        """Advance one step ``dt`` of (4.18b) under actuator force ``f_s`` [N].

        The joint force applied for the step is ``f_s - b_t ṗ_s + f_e`` with
        ``f_e`` from (4.21), all evaluated at the state at the start of the step.
        Raises ``ValueError`` for a non-finite ``f_s`` (nothing is integrated).
        """
        f_s = real('f_s', f_s)
        p_k, v_k = self._p, self._v
        f_damp = -self.damping * v_k
        f_e = wall_force(p_k, v_k, self.wall_position, self.wall_stiffness, self.wall_damping)
        pu_k = self._p_u(p_k)
        f_total = f_s + f_damp + f_e
        p.setJointMotorControl2(self._body, self.JOINT, p.TORQUE_CONTROL, force=f_total,
                                physicsClientId=self._cid)
        p.stepSimulation(physicsClientId=self._cid)
        p_n, v_n = self._read_joint()
        if not (math.isfinite(p_n) and math.isfinite(v_n)):  # pragma: no cover - defensive
            raise RuntimeError('PyBullet returned a non-finite joint state')
        dp = p_n - p_k
        self._work_in += f_s * dp
        self._diss_damp += self.damping * v_k * dp
        self._diss_wall += self.wall_damping * pu_k * v_k * dp
        self._spring_work += self.wall_stiffness * pu_k * dp
        self._p, self._v = p_n, v_n
        self._steps += 1
        self._t = self._steps * self.dt
        self._state = self._make_state(f_s=f_s)
        return self._state

