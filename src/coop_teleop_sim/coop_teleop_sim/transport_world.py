"""The world of a transport scenario (thesis 4.1.4 / 4.2.2): n slave arms carrying the object.

Built from a ``kind: transport`` scenario (``config/scenarios/transport_base.yaml``)
behind the interface of :class:`~coop_teleop_sim.world.OneDofWorld` (``sensors``,
``step``, ``hold_command``, ``dt``, ``arm_names``, ``joint_names``, ``t``, ``close``)
plus ``object_state``, ``ground_truth`` and ``render``.  ROS-free.

Sections read here: ``plant``, ``object`` and ``arms`` of the typed scenario
(``coop_teleop_description.scenario_model``: TransportPlant, GraspObject, Arm hold every
key's unit, default and bounds). Without ``object.half_extents`` the box drawn (and its
inertia) reaches 90 % of the way to the contacts; ``plant.gui`` without a display warns
and runs headless.

Grasp at t = 0: the arms are built with their TRUE parameters, p_i = FK(q0_i), and
the object with ``GraspObject.grasping(p_i, d_i, squeeze = initial_squeeze_N / k)``
and ``position = object.position``: p_o is the scenario's position and the contact
offsets r_i are chosen from the end-effectors so that each spring starts with
δ_i = squeeze d_i, i.e. f_i = initial_squeeze_N d_i exactly (plus noise in the
reading).  So the given position must fit the arms' initial poses; it is checked:
(p_o - p_i)·d_i > 0 for every arm (the object is on the inner side of every contact)
and |p_o - centroid(p_i)| <= max(0.05 m, max_i |p_i - centroid|).  A wrong q0 or
base therefore gives a ScenarioError instead of a silently odd grasp.

Sensors (``sensors()``): q, q̇, the torque applied over the last sample (zeros at
t = 0), ``force`` = the measured f_i (force of end-effector i ON the object, world
frame, plus the plant's seeded Gaussian noise, the thesis's f_i) and ``ee_position``
= p_i (world, noise-free: the joint encoders are exact in this simulation).

Hold (``hold_command(arm)``): the robot's own brake when its controller is silent,
τ = g_i(q_i) + τ_0 + K_b (q_0 - q_i) - D q̇_i with the TRUE model (Pinocchio, the
plant's gravity): gravity compensation, and a joint spring K_b and damper D around the
configuration q_0 the arm had when the hold began, preloaded with the torque it had then
(τ_0 = the torque applied over the last sample less g_i(q_0); before the first sample the
contact torque J_i(q_0)ᵀ f_i), so the hold takes over without a torque step and a
squeezing arm keeps its grasp instead of relaxing onto the object's spring. The set point and preload stay fixed while the hold lasts
(latched on its first sample): a passive spring, it brings no energy in.

Rendering (``render()``): PyBullet's TinyRenderer, camera looking down -z at the
arms and the object for a planar (gravity-free, horizontal) scene, from an oblique
angle (yaw 60°, pitch -25°) otherwise.  With ``engine: rigid`` a private render-only
:class:`PyBulletArmsPlant` (its own DIRECT client, never stepped) is created on the
first call and posed to the current state before each snapshot; the same mirror
draws a state saved earlier with ``capture()`` (``render(state=...)``).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pinocchio as pin

from coop_teleop_description import load_arm
from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import TransportPlant, TransportScenario

from .object_model import GraspObject
from .world import ArmReading

__all__ = ['TransportWorld', 'save_snapshot']

# ---------------------------------------------------------------------------- world
class TransportWorld:
    """n arms (true parameters) grasping the deformable object, in PyBullet or Pinocchio."""

    HOLD_DAMPING = TransportPlant.model_fields['hold_damping'].default       # D of hold_command [N m s/rad]
    HOLD_STIFFNESS = TransportPlant.model_fields['hold_stiffness'].default   # K_b of hold_command [N m/rad]

    def __init__(self, sc: TransportScenario) -> None:
        if sc.kind != 'transport':
            raise ScenarioError(f'TransportWorld needs a kind: transport scenario, got {sc.kind!r}')
        plant_cfg, obj_cfg = sc.plant, sc.object
        n_arms = len(sc.arms)
        engine, gui = plant_cfg.engine, plant_cfg.gui
        gravity = np.array(plant_cfg.gravity)
        noise = plant_cfg.force_noise_std
        self.hold_damping = plant_cfg.hold_damping
        self.hold_stiffness = plant_cfg.hold_stiffness
        mass, stiffness, k_t = obj_cfg.mass, obj_cfg.stiffness, obj_cfg.tangential_stiffness
        p_o = np.array(obj_cfg.position)
        sq = obj_cfg.initial_squeeze_N
        squeeze_N = np.array(sq) if isinstance(sq, tuple) else np.full(n_arms, sq)

        self.dt = sc.dt_s
        seed = sc.seed
        self.engine = engine
        self.gravity = gravity
        self.arm_names = [a.name for a in sc.arms]

        arms, q0, normals = [], [], []
        for i, spec in enumerate(sc.arms):
            where = f'arms[{i}] ({spec.name})'
            try:
                base = load_arm(spec.robot)
            except ValueError as exc:
                raise ScenarioError(f'{where}.robot: {exc}') from None
            arm = base.placed(np.array(spec.base_xyz), np.array(spec.base_rpy), name=spec.name)
            if len(spec.q0) != arm.n:
                raise ScenarioError(f'arms[{i}].q0: expected {arm.n} numbers (the joints of {spec.robot}), '
                                    f'got {len(spec.q0)}')
            q0.append(np.array(spec.q0))
            d = np.array(spec.grasp_normal)
            normals.append(d / np.linalg.norm(d))
            arms.append(arm)
        self.arms = arms
        self.joint_names = {a.name: list(a.joint_names) for a in arms}
        self._sizes = {a.name: a.n for a in arms}

        p_ee = np.array([a.ee_position(q) for a, q in zip(arms, q0)])
        self._check_object_position(p_o, p_ee, np.array(normals))
        obj = GraspObject.grasping(p_ee, normals, mass=mass, stiffness=stiffness,
                                   squeeze=squeeze_N / stiffness, position=p_o,
                                   tangential_stiffness=k_t)
        if obj_cfg.half_extents is None:
            # a box that reaches (almost) to the contacts: 90 % of the largest offsets
            he = np.clip(0.9 * np.abs(obj.r).max(axis=0), 0.02, None)
        else:
            he = np.array(obj_cfg.half_extents)
        self._half_extents = he

        # true-model Pinocchio copies for the hold command's gravity and contact terms
        from .rigid_plant import build_pinocchio_model
        self._pin = {a.name: build_pinocchio_model(a, gravity) for a in arms}
        self._brakes: dict[str, tuple] = {}   # arm -> (q0, tau0, step it was last applied in)
        self._steps = 0

        if engine == 'pybullet':
            from .pybullet_plant import PyBulletArmsPlant
            self.plant = PyBulletArmsPlant(arms, obj, self.dt, gravity=gravity, force_noise_std=noise,
                                           seed=seed, object_half_extents=he, gui=gui)
        else:
            from .rigid_plant import RigidArmsPlant
            self.plant = RigidArmsPlant(arms, obj, self.dt, gravity=gravity, force_noise_std=noise,
                                        seed=seed)
        self._state = self.plant.reset(q0)
        # Re-anchor the contacts on the plant's own forward kinematics (PyBullet keeps
        # link frames in single precision: ~3e-8 m from the DH chain, 1e-5 N at 500 N/m)
        # so that f_i(0) = initial_squeeze_N d_i holds to rounding in either engine.
        p_ee_plant = np.array(self._state.p_ee)
        self.plant.obj.r = p_ee_plant - (squeeze_N / stiffness)[:, None] * self.plant.obj.d - p_o
        self._state = self.plant.reset(q0)
        self._render_obj = copy.deepcopy(self.plant.obj)   # copy for a render-only mirror
        self._renderer = None
        self.q0 = {a.name: q.copy() for a, q in zip(arms, q0)}
        self.t = 0.0

    @staticmethod
    def _check_object_position(p_o, p_ee, normals) -> None:
        centroid = p_ee.mean(axis=0)
        for i, (p, d) in enumerate(zip(p_ee, normals)):
            if float((p_o - p) @ d) <= 0.0:
                raise ScenarioError(
                    f'object.position {p_o.tolist()} is not on the inner side of arm {i}\'s grasp: '
                    f'(p_o - p_ee)·grasp_normal = {float((p_o - p) @ d):.4g} <= 0 with the end-effector '
                    f'at {np.round(p, 4).tolist()} (q0) and normal {d.tolist()}; check q0, base_xyz, '
                    'grasp_normal or object.position')
        spread = float(np.max(np.linalg.norm(p_ee - centroid, axis=1)))
        limit = max(0.05, spread)
        off = float(np.linalg.norm(p_o - centroid))
        if off > limit:
            raise ScenarioError(
                f'object.position {p_o.tolist()} is {off:.3f} m from the centroid '
                f'{np.round(centroid, 4).tolist()} of the end-effectors at q0 (allowed {limit:.3f} m); '
                'check q0, base_xyz or object.position')

    # ------------------------------------------------------------------ interface
    def _index(self, arm: str) -> int:
        try:
            return self.arm_names.index(arm)
        except ValueError:
            raise KeyError(f'unknown arm {arm!r}; arms: {self.arm_names}') from None

    def sensors(self) -> dict[str, ArmReading]:
        s = self._state
        return {name: ArmReading(q=s.q[i].copy(), dq=s.dq[i].copy(), effort=s.tau[i].copy(),
                                 force=np.array(s.f_meas[i], dtype=float),
                                 ee_position=np.array(s.p_ee[i], dtype=float))
                for i, name in enumerate(self.arm_names)}

    def hold_command(self, arm: str) -> np.ndarray:
        """The robot's own brake when its controller is silent (true model, see module doc):
        g_i(q) + tau_0 + K_b (q_0 - q) - D q̇, latched on the first sample of a run of holds."""
        i = self._index(arm)
        model, data, ee = self._pin[arm]
        q, dq = self._state.q[i], self._state.dq[i]
        brake = self._brakes.get(arm)
        g = np.asarray(pin.computeGeneralizedGravity(model, data, q), dtype=float).copy()
        if brake is None or brake[2] < self._steps - 1:          # not held in the last sample: latch
            if self._steps == 0:                                 # nothing applied yet: the contact torque
                J = pin.computeFrameJacobian(model, data, q, ee, pin.LOCAL_WORLD_ALIGNED)[:3]
                tau0 = J.T @ np.asarray(self._state.f_true[i], dtype=float)
            else:                                                # the torque the arm had, less gravity
                tau0 = np.asarray(self._state.tau[i], dtype=float) - g
            brake = (np.array(q, dtype=float), tau0)
        self._brakes[arm] = (brake[0], brake[1], self._steps)
        q0, tau0 = brake[0], brake[1]
        return g + tau0 + self.hold_stiffness * (q0 - q) - self.hold_damping * dq

    def step(self, commands: dict[str, np.ndarray]) -> None:
        """One sample with one torque vector per arm; missing, extra, mis-sized or
        non-finite commands raise ValueError before anything is integrated."""
        if not isinstance(commands, dict):
            raise ValueError('commands must be a dict arm name -> torque vector')
        missing = [a for a in self.arm_names if a not in commands]
        extra = sorted(set(commands) - set(self.arm_names))
        if missing or extra:
            raise ValueError(f'commands: missing arm(s) {missing}, unknown arm(s) {extra}; '
                             f'arms: {self.arm_names}')
        taus = []
        for a in self.arm_names:
            try:
                tau = np.array(commands[a], dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise ValueError(f'command for {a!r} is not a vector of numbers') from None
            if tau.shape != (self._sizes[a],):
                raise ValueError(f'command for {a!r} has {tau.size} entries, expected {self._sizes[a]}')
            if not np.isfinite(tau).all():
                raise ValueError(f'command for {a!r} is not finite: {tau}')
            taus.append(tau)
        self._state = self.plant.step(taus)
        self._steps += 1
        self.t = self._state.t

    def object_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(p_o, ṗ_o), world frame."""
        return np.array(self._state.p_o, dtype=float), np.array(self._state.v_o, dtype=float)

    def ground_truth(self) -> dict:
        """Per-arm true quantities (dicts keyed by arm name) and the object's state."""
        s = self._state
        obj = self.plant.obj
        e = self.plant.energy()
        names = self.arm_names
        return {
            't': s.t,
            'deformation': {a: s.deformation[i].copy() for i, a in enumerate(names)},
            'normal_deformation': {a: float(s.deformation[i] @ obj.d[i]) for i, a in enumerate(names)},
            'released': {a: bool(s.released[i]) for i, a in enumerate(names)},
            'ever_released': {a: bool(obj.ever_released[i]) for i, a in enumerate(names)},
            'force_true': {a: s.f_true[i].copy() for i, a in enumerate(names)},
            'ee_position': {a: s.p_ee[i].copy() for i, a in enumerate(names)},
            'object_position': np.array(s.p_o, dtype=float),
            'object_velocity': np.array(s.v_o, dtype=float),
            'energy': {'work_in': e.work_in, 'stored': e.stored, 'initial': e.initial,
                       'residual': e.residual, 'contact_potential': e.contact_potential,
                       'object_kinetic': e.object_kinetic, 'arm_kinetic': e.arm_kinetic},
        }

    def capture(self):
        """A copy of the current state, to :meth:`render` later (cheap: no rendering now)."""
        return copy.deepcopy(self._state)

    def render(self, width: int = 640, height: int = 480, state=None) -> np.ndarray:
        """RGB (height, width, 3) uint8 snapshot of the current state, or of a ``state`` from
        :meth:`capture` (drawn in the render-only mirror plant, the live plant is untouched)."""
        s = self._state if state is None else state
        if self.engine == 'pybullet' and state is None:
            plant = self.plant
        else:
            if self._renderer is None:
                from .pybullet_plant import PyBulletArmsPlant
                self._renderer = PyBulletArmsPlant(self.arms, self._render_obj, self.dt,
                                                   gravity=self.gravity,
                                                   object_half_extents=self._half_extents)
            plant = self._renderer
            plant.reset(s.q, object_position=s.p_o)
        pts = np.array([a.base[:3, 3] for a in self.arms] + list(s.p_ee) + [s.p_o])
        target = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        fov = 50.0
        # planar (horizontal, gravity-free) scenes from above; 3-D scenes from an oblique angle
        planar = bool(np.allclose(self.gravity, 0.0)) and float(np.ptp(pts[:, 2])) < 1e-6
        half = 0.5 * float(np.max(np.ptp(pts, axis=0) if not planar else np.ptp(pts[:, :2], axis=0))) + 0.2
        distance = max(0.8, half / math.tan(math.radians(fov / 2)))
        if planar:
            return plant.render(width, height, target=target, distance=distance, fov=fov)
        return plant.render(width, height, target=target, distance=1.3 * distance, fov=fov, yaw=60.0, pitch=-25.0)

    def close(self) -> None:
        for plant in (getattr(self, 'plant', None), getattr(self, '_renderer', None)):
            if plant is not None and hasattr(plant, 'close'):
                plant.close()
        self._renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def save_snapshot(world, path, width: int = 640, height: int = 480, state=None) -> str:
    """Write ``world.render(width, height[, state])`` to ``path`` as a PNG (matplotlib.image.imsave)."""
    from matplotlib import image as mpimg   # no GUI backend needed
    img = world.render(width, height) if state is None else world.render(width, height, state=state)
    mpimg.imsave(str(path), img)
    return str(path)
