"""State record and argument checks shared by the arm plants (rigid and PyBullet).

Force convention (thesis ch. 3): ``f_true[i]`` is f_i of (3.4), the force
end-effector i exerts ON THE OBJECT (pressing in along d_i gives f_i·d_i > 0).
The arm feels -f_i, the ``J_iᵀ f_i`` term of (3.32); a wrist force/torque sensor
measuring the force the environment exerts on the tool would read -f_i.
``f_meas[i]`` is ``f_true[i]`` plus seeded Gaussian noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coop_teleop_description.arm import ArmDescription

__all__ = ['PlantState', 'PlantEnergy', 'check_torques', 'check_joint_vectors',
           'check_dt', 'check_nonneg', 'check_gravity', 'check_arms']


@dataclass(frozen=True)
class PlantState:
    """Snapshot of n arms + the grasped object after a step (or at reset).

    Lists are indexed by arm.  ``t`` [s]; ``q[i]``, ``dq[i]``: (n_i,) joint
    positions/velocities; ``p_ee[i]``: (3,) end-effector position in the world;
    ``f_true[i]``/``f_meas[i]``: (3,) contact force on the object (see module
    doc); ``deformation[i]``: δ_i of (3.3); ``released[i]``: contact i inactive
    (δ_i·d_i <= 0); ``p_o``, ``v_o``: object position/velocity (None when the
    plant has no object; then f = δ = 0 and released = True); ``tau[i]``: the
    torque applied during the step that led here (zeros at reset).
    """

    t: float
    q: list
    dq: list
    p_ee: list
    f_meas: list
    f_true: list
    p_o: np.ndarray
    v_o: np.ndarray
    deformation: list
    released: list
    tau: list = field(default_factory=list)

    @property
    def n_arms(self) -> int:
        return len(self.q)


@dataclass(frozen=True)
class PlantEnergy:
    """Energy bookkeeping since reset [J].

    ``work_in`` = Σ_k Σ_i τ_i,kᵀ (q_i,k+1 - q_i,k), the port energy the actuators put
    in (what a tank counts, ΔE = τᵀΔq); ``arm_kinetic`` Σ ½ q̇ᵀ M q̇; ``arm_gravity``
    the arms' gravity potential; ``object_kinetic``, ``object_gravity``;
    ``contact_potential`` Σ P(δ_i).  Nothing in either plant dissipates, so
    ``residual = work_in - (stored - initial)`` is the integrator's energy error.
    """

    work_in: float
    arm_kinetic: float
    arm_gravity: float
    object_kinetic: float
    object_gravity: float
    contact_potential: float
    initial: float

    @property
    def stored(self) -> float:
        return (self.arm_kinetic + self.arm_gravity + self.object_kinetic
                + self.object_gravity + self.contact_potential)

    @property
    def residual(self) -> float:
        return self.work_in - (self.stored - self.initial)


def check_arms(arms) -> list:
    """A non-empty list of ArmDescription objects."""
    if arms is None or isinstance(arms, (str, bytes)):
        raise ValueError('arms must be a non-empty list of ArmDescription objects')
    try:
        arms = list(arms)
    except TypeError as exc:
        raise ValueError('arms must be a non-empty list of ArmDescription objects') from exc
    if not arms:
        raise ValueError('need at least one arm')
    for i, a in enumerate(arms):
        if not isinstance(a, ArmDescription):
            raise ValueError(f'arms[{i}] is not an ArmDescription (got {type(a).__name__})')
    return arms


def check_dt(dt) -> float:
    try:
        x = float(dt)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'dt must be a positive real, got {dt!r}') from exc
    if not math.isfinite(x) or x <= 0.0:
        raise ValueError(f'dt must be positive and finite, got {x}')
    return x


def check_nonneg(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be a real >= 0, got {value!r}') from exc
    if not math.isfinite(x) or x < 0.0:
        raise ValueError(f'{name} must be finite and >= 0, got {x}')
    return x


def check_gravity(gravity) -> np.ndarray:
    try:
        g = np.array(gravity, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'gravity must be a 3-vector, got {gravity!r}') from exc
    if g.shape != (3,) or not np.isfinite(g).all():
        raise ValueError(f'gravity must be a finite 3-vector, got {gravity!r}')
    return g


def check_joint_vectors(name: str, values, sizes, allow_none: bool = False) -> list:
    """Validate a per-arm list of joint vectors: len == n_arms, each (n_i,), finite."""
    if values is None:
        if allow_none:
            return [np.zeros(n) for n in sizes]
        raise ValueError(f'{name} must be a list of {len(sizes)} joint vectors')
    if isinstance(values, np.ndarray) and values.ndim == 1 and len(sizes) == 1:
        values = [values]
    try:
        values = list(values)
    except TypeError as exc:
        raise ValueError(f'{name} must be a list of {len(sizes)} joint vectors') from exc
    if len(values) != len(sizes):
        raise ValueError(f'{name} must have one entry per arm ({len(sizes)}), got {len(values)}')
    out = []
    for i, (v, n) in enumerate(zip(values, sizes)):
        try:
            a = np.array(v, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'{name}[{i}] must be a vector of {n} reals') from exc
        if a.shape != (n,):
            raise ValueError(f'{name}[{i}] must have {n} entries, got {a.size}')
        if not np.isfinite(a).all():
            raise ValueError(f'{name}[{i}] must be finite, got {a}')
        out.append(a)
    return out


def check_torques(tau_list, sizes) -> list:
    """Per-arm torque vectors; non-finite or mis-sized torques raise ValueError."""
    return check_joint_vectors('tau_list', tau_list, sizes)


def measured_state(t, q, dq, p_ee, obj, force_noise_std, rng, tau) -> tuple['PlantState', np.ndarray]:
    """The PlantState both arm plants report, and the true contact forces (n, 3).

    Contact forces from the object's springs (3.3)-(3.5) at the end-effector
    positions p_ee; the measured force adds seeded Gaussian noise per axis.
    Without an object every contact counts as released and has no force.
    """
    n = len(q)
    if obj is not None:
        points = np.array(p_ee)
        f, delta = obj.contact_forces_and_deformations(points)
        released = [bool(r) for r in obj.released]
        p_o, v_o = obj.position, obj.velocity
    else:
        f = np.zeros((n, 3))
        delta = np.zeros((n, 3))
        released = [True] * n
        p_o = v_o = None
    if force_noise_std > 0.0:
        f_meas = [fi + rng.normal(0.0, force_noise_std, 3) for fi in f]
    else:
        f_meas = [fi.copy() for fi in f]
    state = PlantState(
        t=t, q=[x.copy() for x in q], dq=[x.copy() for x in dq],
        p_ee=[x.copy() for x in p_ee], f_meas=f_meas, f_true=[fi.copy() for fi in f],
        p_o=p_o, v_o=v_o, deformation=[d.copy() for d in delta], released=released,
        tau=[np.array(x, dtype=float) for x in tau])
    return state, f


def stored_energy(models, q, dq, obj, p_ee, gravity, work_in: float) -> 'PlantEnergy':
    """Energy stored in the arms (Pinocchio: kinetic and gravity) and the object, with the work put in."""
    import pinocchio as pin
    ke = pe = 0.0
    for (model, data, _), qi, dqi in zip(models, q, dq):
        ke += pin.computeKineticEnergy(model, data, qi, dqi)
        pe += pin.computePotentialEnergy(model, data, qi)
    if obj is not None:
        ok, og = obj.kinetic_energy(), obj.gravity_potential(gravity)
        cp = obj.potential_energy(np.array(p_ee))
    else:
        ok = og = cp = 0.0
    return PlantEnergy(work_in=work_in, arm_kinetic=float(ke), arm_gravity=float(pe),
                       object_kinetic=ok, object_gravity=og, contact_potential=cp, initial=0.0)


def check_plant_arguments(arms, grasp_object, dt, gravity, force_noise_std):
    """Validated (arms, grasp_object, dt, gravity, force_noise_std) of an arm plant's constructor."""
    from .object_model import GraspObject
    arms = check_arms(arms)
    if grasp_object is not None:
        if not isinstance(grasp_object, GraspObject):
            raise ValueError('grasp_object must be a GraspObject or None')
        if grasp_object.n != len(arms):
            raise ValueError(f'grasp_object has {grasp_object.n} contacts for {len(arms)} arms')
    return arms, grasp_object, check_dt(dt), check_gravity(gravity), check_nonneg('force_noise_std', force_noise_std)
