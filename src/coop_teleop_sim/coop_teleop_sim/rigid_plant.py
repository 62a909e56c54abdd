"""Reference plant: n rigid arms (Pinocchio ABA) grasping the deformable object.

Each arm i follows the robot dynamics (3.32)

    M_i(q_i) q̈_i + C_i(q_i, q̇_i) q̇_i + g_i(q_i) = τ_i - J_iᵀ(q_i) f_i

with its TRUE parameters (the model Pinocchio builds from ``arm.urdf()``), where
``f_i`` is the contact force of the object model (3.3)-(3.4) (force of
end-effector i on the object) and ``J_i`` the 3×n_i translational Jacobian of the
end-effector link in world axes.  The object follows (3.7),
``m_o p̈_o = Σ f_i + m_o g``, with the same forces.

Integration: semi-implicit (symplectic) Euler at the fixed step ``dt``, the same
scheme PyBullet's multibody integrator uses, for arms and object alike:

    q̈ = ABA(q, q̇, τ - Jᵀ f),  q̇⁺ = q̇ + dt q̈,  q⁺ = q ⊕ dt q̇⁺

with the contact forces and Jacobians evaluated at the start of the step.  There
is no joint damping or friction: the only energy sinks/sources are the actuators
(and the integrator's O(dt) error, see ``energy()``).

Gravity: ``gravity`` (default ``DEFAULT_GRAVITY`` of the scenario model) acts on the arms (through
Pinocchio's model) and on the object.  For the planar arms moving in the x-y
plane (joint axes along z) it produces no joint torque; the object's weight is
then carried by the contact springs' tangential stiffness (it sags by
``m_o g / Σ k_t`` along -z and the contact forces get a +z component).  Pass
``gravity=(0, 0, 0)`` for the thesis's planar scenarios to keep the forces in the
plane (and always when ``tangential_stiffness=0``, or the object falls out).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_teleop_description.scenario_model import DEFAULT_GRAVITY

from .plant_state import (PlantEnergy, PlantState, check_gravity, check_joint_vectors, check_plant_arguments,
                          check_torques, measured_state, stored_energy)

__all__ = ['RigidArmsPlant', 'build_pinocchio_model']


def build_pinocchio_model(arm, gravity=DEFAULT_GRAVITY):
    """Pinocchio model, data and end-effector frame id of ``arm``.

    The model is built from ``arm.urdf()`` (which contains the fixed world <- base
    joint, so every frame is in world coordinates) with
    ``pinocchio.buildModelFromXML`` (fixed base).  Raises ValueError for a model
    with nq != nv (e.g. URDF ``continuous`` joints) or a missing end-effector link.
    """
    model = pin.buildModelFromXML(arm.urdf())
    if model.nq != model.nv:
        raise ValueError(f'arm {getattr(arm, "name", "?")}: nq={model.nq} != nv={model.nv}; '
                         'only revolute/prismatic joints are supported')
    if model.nv != arm.n:
        raise ValueError(f'URDF has {model.nv} joints but arm.n = {arm.n}')
    model.gravity.linear = check_gravity(gravity)
    if not model.existFrame(arm.ee_link_name):
        raise ValueError(f'end-effector link {arm.ee_link_name!r} not in the URDF')
    fid = model.getFrameId(arm.ee_link_name)
    return model, model.createData(), fid


class RigidArmsPlant:
    """n arms (Pinocchio ABA, true parameters) + grasped object, eqs. (3.1)-(3.7), (3.32).

    ``arms``: list of ``coop_teleop_description.ArmDescription``; ``grasp_object``:
    a :class:`GraspObject` with one contact per arm (contact i ↔ arm i), or None
    for free arms; ``dt`` [s]; ``gravity`` world gravity; ``force_noise_std`` [N]
    standard deviation of the Gaussian noise added to each component of the
    measured contact force (seeded by ``seed``).  The plant owns and steps
    ``grasp_object`` (do not share one instance between two plants).
    """

    def __init__(self, arms, grasp_object, dt, gravity=DEFAULT_GRAVITY,
                 force_noise_std=0.0, seed=0):
        self.arms, self.obj, self.dt, self.gravity, self.force_noise_std = check_plant_arguments(
            arms, grasp_object, dt, gravity, force_noise_std)
        self._seed = seed
        self._models = [build_pinocchio_model(a, self.gravity) for a in self.arms]
        self.sizes = [m.nv for m, _, _ in self._models]
        if self.obj is not None:
            self._obj0 = (self.obj.position, self.obj.velocity)
        self.reset([np.zeros(n) for n in self.sizes])

    # ------------------------------------------------------------------ kinematics
    def fk(self, i: int, q) -> np.ndarray:
        """World end-effector position of arm i at q."""
        model, data, fid = self._models[i]
        pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        return data.oMf[fid].translation.copy()

    def jacobian(self, i: int, q) -> np.ndarray:
        """3×n_i translational Jacobian of arm i's end-effector, world axes."""
        model, data, fid = self._models[i]
        return pin.computeFrameJacobian(model, data, np.asarray(q, dtype=float), fid,
                                        pin.LOCAL_WORLD_ALIGNED)[:3].copy()

    # ------------------------------------------------------------------ API
    def reset(self, q0_list, dq0_list=None, object_position=None, object_velocity=None,
              seed=None) -> PlantState:
        """Set the arms' joint state (and optionally the object's); restart time, energy, noise.

        The object goes back to its state at construction unless
        ``object_position``/``object_velocity`` are given.
        """
        q0 = check_joint_vectors('q0_list', q0_list, self.sizes)
        dq0 = check_joint_vectors('dq0_list', dq0_list, self.sizes, allow_none=True)
        if seed is not None:
            self._seed = seed
        self._rng = np.random.default_rng(self._seed)
        if self.obj is not None:
            p_o = self._obj0[0] if object_position is None else object_position
            v_o = self._obj0[1] if object_velocity is None else object_velocity
            self.obj.reset(p_o, v_o)
        self._q = [q.copy() for q in q0]
        self._dq = [dq.copy() for dq in dq0]
        self._t = 0.0
        self._steps = 0
        self._work_in = 0.0
        self._update(tau=[np.zeros(n) for n in self.sizes])
        self._energy0 = self._stored_energy()
        return self._state

    @property
    def state(self) -> PlantState:
        return self._state

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    def step(self, tau_list) -> PlantState:
        """Advance one ``dt`` under joint torques ``tau_list`` (one (n_i,) vector per arm).

        Applies ``τ_i - J_iᵀ f_i`` (3.32) to arm i and ``Σ f_i`` to the object (3.7).
        Wrong sizes or non-finite torques raise ValueError (nothing is integrated).
        """
        taus = check_torques(tau_list, self.sizes)
        dt = self.dt
        f = self._f_true
        new_q, new_dq = [], []
        for i, (model, data, _) in enumerate(self._models):
            q, dq = self._q[i], self._dq[i]
            tau_tot = taus[i] - self._J[i].T @ f[i]
            ddq = pin.aba(model, data, q, dq, tau_tot)
            if not np.all(np.isfinite(ddq)):
                raise RuntimeError(f'arm {i}: non-finite acceleration from ABA')
            dq_n = dq + dt * ddq
            q_n = pin.integrate(model, q, dt * dq_n)
            self._work_in += float(taus[i] @ pin.difference(model, q, q_n))
            new_q.append(q_n)
            new_dq.append(dq_n)
        if self.obj is not None:
            self.obj.step(dt, f, self.gravity)
        self._q, self._dq = new_q, new_dq
        self._steps += 1
        self._t = self._steps * dt
        self._update(tau=taus)
        return self._state

    # ------------------------------------------------------------------ energy
    def _stored_energy(self) -> PlantEnergy:
        return stored_energy(self._models, self._q, self._dq, self.obj, self._p_ee, self.gravity,
                             self._work_in)

    def energy(self) -> PlantEnergy:
        """Energy bookkeeping since reset (see :class:`PlantEnergy`)."""
        e = self._stored_energy()
        return PlantEnergy(**{**e.__dict__, 'initial': self._energy0.stored})

    # ------------------------------------------------------------------ internals
    def _update(self, tau) -> None:
        self._p_ee = [self.fk(i, q) for i, q in enumerate(self._q)]
        self._J = [self.jacobian(i, q) for i, q in enumerate(self._q)]
        self._state, self._f_true = measured_state(self._t, self._q, self._dq, self._p_ee, self.obj,
                                                   self.force_noise_std, self._rng, tau)
