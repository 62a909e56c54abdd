"""PyBullet plant: n arms grasping the deformable object, same interface as RigidArmsPlant.

* Arms are loaded from ``arm.urdf()`` (written to a temporary file, fixed base,
  ``URDF_USE_INERTIA_FROM_FILE`` so PyBullet keeps the URDF's inertias instead of
  recomputing them from collision shapes) into this plant's own ``p.DIRECT``
  physics client.  Every call passes ``physicsClientId`` so several plants can
  live in one process.
* Torque control: the default velocity motors are disabled (``VELOCITY_CONTROL``,
  ``force=0``); ``linearDamping``, ``angularDamping`` and ``jointDamping`` are 0 on
  every link, so PyBullet adds no dissipation of its own.
* No PyBullet contacts at all (collision filter masks 0 on every link and on the
  object): the grasp contacts are the springs of (3.3)-(3.5) from
  :class:`~coop_teleop_sim.object_model.GraspObject`.  With f_i the force of
  end-effector i on the object (3.4), ``-f_i`` is applied to the end-effector link
  at its link-frame origin (the point whose forward kinematics is ``p_i``) and
  ``Σ f_i`` to the object's centre of mass, both with ``applyExternalForce`` in
  ``WORLD_FRAME`` (PyBullet clears external forces after each ``stepSimulation``,
  so they are re-applied every step).  That is (3.32) for the arms and (3.7) for
  the object.
* The object is a PyBullet rigid body of mass m_o: a box with a visual shape and a
  collision shape used only for its inertia (collisions filtered out).  Forces act
  at its centre of mass, so it does not rotate (constant orientation, (3.2)).
* Fixed step ``dt`` (``setTimeStep``, ``numSubSteps=0``); PyBullet's multibody
  integrator is semi-implicit Euler, the same scheme as RigidArmsPlant.
* Gravity: default ``DEFAULT_GRAVITY`` like RigidArmsPlant; see that module for the
  consequences for planar arms in the x-y plane (no gravity torques; the object
  hangs on the springs' tangential stiffness).  ``gravity=(0, 0, 0)`` gives the
  pure horizontal-plane world of the thesis's planar scenarios.
* ``render(width, height)`` draws an RGB snapshot with the TinyRenderer (works
  headless).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pybullet as p

from coop_teleop_description.scenario_model import DEFAULT_GRAVITY

from .pybullet_client import OwnsPhysicsClient
from .plant_state import (PlantEnergy, PlantState, check_joint_vectors, check_plant_arguments, check_torques,
                          measured_state, stored_energy)
from .rigid_plant import build_pinocchio_model

__all__ = ['PyBulletArmsPlant', 'gui_available']


def gui_available(warn: bool = False) -> bool:
    """True if a display exists for PyBullet's GUI (``DISPLAY`` or ``WAYLAND_DISPLAY`` set).

    With ``warn`` a missing display is reported once per call as a
    ``RuntimeWarning`` saying that the run goes on headless (DIRECT)."""
    if os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY'):
        return True
    if warn:
        import warnings
        warnings.warn('PyBullet GUI requested but no display (DISPLAY is not set): running headless '
                      '(DIRECT); snapshots still work', RuntimeWarning, stacklevel=3)
    return False

_MOVABLE = (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)


def _links_without_inertial(urdf: str) -> set:
    """Names of the URDF links that have no <inertial> element."""
    root = ET.fromstring(urdf)
    return {link.get('name') for link in root.iter('link') if link.find('inertial') is None}


class PyBulletArmsPlant(OwnsPhysicsClient):
    """n arms + grasped object in PyBullet; interface identical to RigidArmsPlant.

    ``arms``: ``coop_teleop_description.ArmDescription`` list; ``grasp_object``: a
    :class:`GraspObject` with one contact per arm, or None; ``dt`` [s];
    ``gravity``; ``force_noise_std`` [N] per-component Gaussian noise of the
    measured contact force (seeded by ``seed``).  ``object_half_extents`` sets the
    box drawn for the object (and its inertia).  The plant owns ``grasp_object``
    (it keeps it in sync with PyBullet's body; do not share one instance).
    ``gui=True`` opens PyBullet's GUI window instead of the headless DIRECT
    client when a display exists (``DISPLAY`` or ``WAYLAND_DISPLAY`` set);
    without one it warns and stays DIRECT (see :func:`gui_available`).  The
    dynamics are the same either way (lockstep: the window shows each tick).
    """

    def __init__(self, arms, grasp_object, dt, gravity=DEFAULT_GRAVITY,
                 force_noise_std=0.0, seed=0, object_half_extents=(0.08, 0.03, 0.03), gui=False):
        self.arms, self.obj, self.dt, self.gravity, self.force_noise_std = check_plant_arguments(
            arms, grasp_object, dt, gravity, force_noise_std)
        he = np.asarray(object_half_extents, dtype=float).reshape(-1)
        if he.shape != (3,) or not np.isfinite(he).all() or (he <= 0).any():
            raise ValueError('object_half_extents must be three positive numbers')
        self._half_extents = he
        self._seed = seed
        # Pinocchio models of the same URDFs: energy bookkeeping only (not the dynamics)
        self._pin = [build_pinocchio_model(a, self.gravity) for a in self.arms]
        self.gui = bool(gui) and gui_available(warn=True)
        self._cid = p.connect(p.GUI if self.gui else p.DIRECT)
        if self._cid < 0:
            raise RuntimeError(f'could not start a PyBullet {"GUI" if self.gui else "DIRECT"} physics client')
        try:
            self._build()
        except Exception:
            self.close()
            raise
        if self.obj is not None:
            self._obj0 = (self.obj.position, self.obj.velocity)
        self.reset([np.zeros(n) for n in self.sizes])
        self._sync_gui()

    # ------------------------------------------------------------------ set-up
    def _build(self) -> None:
        cid = self._cid
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(*self.gravity.tolist(), physicsClientId=cid)
        p.setTimeStep(self.dt, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=cid)
        self._bodies, self._joints, self._ee = [], [], []
        for i, arm in enumerate(self.arms):
            body = self._load_urdf(arm)
            by_name, links = {}, {}
            for j in range(p.getNumJoints(body, physicsClientId=cid)):
                info = p.getJointInfo(body, j, physicsClientId=cid)
                by_name[info[1].decode()] = (j, info[2])
                links[info[12].decode()] = j
            idx = []
            for name in arm.joint_names:
                if name not in by_name or by_name[name][1] not in _MOVABLE:
                    raise ValueError(f'arm {i}: joint {name!r} is not a movable joint of the URDF')
                idx.append(by_name[name][0])
            n_movable = sum(1 for j, t in by_name.values() if t in _MOVABLE)
            if n_movable != len(idx) or len(idx) != arm.n:
                raise ValueError(f'arm {i}: URDF has {n_movable} movable joints, '
                                 f'arm.n = {arm.n}, joint_names has {len(idx)}')
            if arm.ee_link_name not in links:
                raise ValueError(f'arm {i}: end-effector link {arm.ee_link_name!r} not found')
            massless = _links_without_inertial(arm.urdf())
            for name, link in links.items():
                if name in massless:
                    # PyBullet gives a link without <inertial> 1 kg and unit inertia;
                    # Pinocchio (and the URDF spec) treat it as massless.
                    p.changeDynamics(body, link, mass=0.0, localInertiaDiagonal=[0.0, 0.0, 0.0],
                                     physicsClientId=cid)
            for link in range(-1, p.getNumJoints(body, physicsClientId=cid)):
                p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0,
                                 jointDamping=0.0, physicsClientId=cid)
                p.setCollisionFilterGroupMask(body, link, 0, 0, physicsClientId=cid)
            p.changeDynamics(body, -1, maxJointVelocity=1.0e4, physicsClientId=cid)
            p.setJointMotorControlArray(body, idx, p.VELOCITY_CONTROL,
                                        forces=[0.0] * len(idx), physicsClientId=cid)
            self._bodies.append(body)
            self._joints.append(idx)
            self._ee.append(links[arm.ee_link_name])
        self.sizes = [len(j) for j in self._joints]
        self._obj_body = None
        if self.obj is not None:
            he = self._half_extents.tolist()
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=he, physicsClientId=cid)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=he, rgbaColor=[0.9, 0.6, 0.1, 1],
                                      physicsClientId=cid)
            self._obj_body = p.createMultiBody(baseMass=self.obj.mass,
                                               baseCollisionShapeIndex=col,
                                               baseVisualShapeIndex=vis,
                                               basePosition=self.obj.position.tolist(),
                                               physicsClientId=cid)
            p.changeDynamics(self._obj_body, -1, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=cid)
            p.setCollisionFilterGroupMask(self._obj_body, -1, 0, 0, physicsClientId=cid)

    def _load_urdf(self, arm) -> int:
        fd, path = tempfile.mkstemp(suffix='.urdf', prefix='coop_teleop_arm_')
        try:
            with os.fdopen(fd, 'w') as fh:
                fh.write(arm.urdf())
            # the URDF holds the world <- base joint: load it at the world origin
            body = p.loadURDF(path, basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1],
                              useFixedBase=True,
                              flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=self._cid)
        finally:
            os.unlink(path)
        if body < 0:
            raise ValueError('PyBullet could not load the arm URDF')
        return body

    # ------------------------------------------------------------------ API
    @property
    def physics_client(self) -> int:
        return self._cid

    @property
    def body_ids(self) -> list:
        return list(self._bodies)

    @property
    def object_body_id(self):
        return self._obj_body

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    @property
    def state(self) -> PlantState:
        return self._state

    def reset(self, q0_list, dq0_list=None, object_position=None, object_velocity=None,
              seed=None) -> PlantState:
        """Set joint states (and optionally the object's); restart time, energy, noise."""
        q0 = check_joint_vectors('q0_list', q0_list, self.sizes)
        dq0 = check_joint_vectors('dq0_list', dq0_list, self.sizes, allow_none=True)
        if seed is not None:
            self._seed = seed
        self._rng = np.random.default_rng(self._seed)
        cid = self._cid
        for body, idx, q, dq in zip(self._bodies, self._joints, q0, dq0):
            for j, qj, dqj in zip(idx, q, dq):
                p.resetJointState(body, j, float(qj), float(dqj), physicsClientId=cid)
        if self.obj is not None:
            p_o = self._obj0[0] if object_position is None else object_position
            v_o = self._obj0[1] if object_velocity is None else object_velocity
            self.obj.reset(p_o, v_o)
            p.resetBasePositionAndOrientation(self._obj_body, self.obj.position.tolist(),
                                              [0, 0, 0, 1], physicsClientId=cid)
            p.resetBaseVelocity(self._obj_body, self.obj.velocity.tolist(), [0, 0, 0],
                                physicsClientId=cid)
        self._t = 0.0
        self._steps = 0
        self._work_in = 0.0
        self._read()
        self._update(tau=[np.zeros(n) for n in self.sizes])
        self._energy0 = self._stored_energy()
        return self._state

    def step(self, tau_list) -> PlantState:
        """Advance one ``dt``: torques ``tau_list`` on the joints, -f_i on end-effector i
        (3.32), Σ f_i on the object (3.7).  Bad sizes / non-finite torques raise
        ValueError before anything is applied."""
        taus = check_torques(tau_list, self.sizes)
        cid = self._cid
        f = self._f_true
        for i, (body, idx) in enumerate(zip(self._bodies, self._joints)):
            p.setJointMotorControlArray(body, idx, p.TORQUE_CONTROL, forces=taus[i].tolist(),
                                        physicsClientId=cid)
            if self.obj is not None and (f[i] != 0.0).any():
                p.applyExternalForce(body, self._ee[i], (-f[i]).tolist(), self._p_ee[i].tolist(),
                                     p.WORLD_FRAME, physicsClientId=cid)
        if self.obj is not None:
            total = f.sum(axis=0)
            if (total != 0.0).any():
                p.applyExternalForce(self._obj_body, -1, total.tolist(),
                                     self.obj.position.tolist(), p.WORLD_FRAME,
                                     physicsClientId=cid)
        q_prev = [q.copy() for q in self._q]
        p.stepSimulation(physicsClientId=cid)
        self._read()
        for i, (model, _, _) in enumerate(self._pin):
            self._work_in += float(taus[i] @ pin.difference(model, q_prev[i], self._q[i]))
        self._steps += 1
        self._t = self._steps * self.dt
        self._update(tau=taus)
        return self._state

    def _sync_gui(self) -> None:
        """Point the GUI camera at the scene once (no-op without a GUI)."""
        if self.gui:
            pts = list(self._p_ee) + ([self.obj.position] if self.obj is not None else [])
            p.resetDebugVisualizerCamera(cameraDistance=1.6, cameraYaw=0.0, cameraPitch=-60.0,
                                         cameraTargetPosition=np.mean(pts, axis=0).tolist(),
                                         physicsClientId=self._cid)

    def render(self, width: int = 320, height: int = 240, target=None, distance: float = 1.6,
               yaw: float = 0.0, pitch: float = -89.0, fov: float = 50.0) -> np.ndarray:
        """RGB snapshot (height, width, 3) uint8 from the TinyRenderer (headless).

        Default camera: looking down the -z axis (top view of the x-y plane) at
        ``target`` (default: mean of the end-effectors and the object).
        """
        width, height = int(width), int(height)
        if width <= 0 or height <= 0:
            raise ValueError('width and height must be positive')
        if target is None:
            pts = list(self._p_ee) + ([self.obj.position] if self.obj is not None else [])
            target = np.mean(pts, axis=0)
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=np.asarray(target, dtype=float).tolist(), distance=distance,
            yaw=yaw, pitch=pitch, roll=0.0, upAxisIndex=2, physicsClientId=self._cid)
        proj = p.computeProjectionMatrixFOV(fov=fov, aspect=width / height, nearVal=0.01,
                                            farVal=20.0, physicsClientId=self._cid)
        img = p.getCameraImage(width, height, viewMatrix=view, projectionMatrix=proj,
                               renderer=p.ER_TINY_RENDERER, physicsClientId=self._cid)
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))
        return rgba[:, :, :3].copy()

    def energy(self) -> PlantEnergy:
        """Energy bookkeeping since reset (see :class:`PlantEnergy`); the arms' kinetic and
        gravity energies are evaluated with Pinocchio models of the same URDFs."""
        e = self._stored_energy()
        return PlantEnergy(**{**e.__dict__, 'initial': self._energy0.stored})


    # ------------------------------------------------------------------ internals
    def _read(self) -> None:
        cid = self._cid
        self._q, self._dq, self._p_ee = [], [], []
        for body, idx, ee in zip(self._bodies, self._joints, self._ee):
            js = p.getJointStates(body, idx, physicsClientId=cid)
            self._q.append(np.array([s[0] for s in js], dtype=float))
            self._dq.append(np.array([s[1] for s in js], dtype=float))
            ls = p.getLinkState(body, ee, computeForwardKinematics=True, physicsClientId=cid)
            self._p_ee.append(np.array(ls[4], dtype=float))   # link frame origin (URDF frame)
        if self.obj is not None:
            pos, _ = p.getBasePositionAndOrientation(self._obj_body, physicsClientId=cid)
            vel, _ = p.getBaseVelocity(self._obj_body, physicsClientId=cid)
            # keep the object model (which computes the springs) in sync with PyBullet
            self.obj.p = np.array(pos, dtype=float)
            self.obj.v = np.array(vel, dtype=float)
        for arr in self._q + self._dq + self._p_ee:
            if not np.isfinite(arr).all():  # pragma: no cover - defensive
                raise RuntimeError('PyBullet returned a non-finite state')

    def _stored_energy(self) -> PlantEnergy:
        return stored_energy(self._pin, self._q, self._dq, self.obj, self._p_ee, self.gravity,
                             self._work_in)

    def _update(self, tau) -> None:
        self._state, self._f_true = measured_state(self._t, self._q, self._dq, self._p_ee, self.obj,
                                                   self.force_noise_std, self._rng, tau)
