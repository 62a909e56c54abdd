"""Grasped deformable object and its contact springs, thesis eqs. (3.1)-(3.7).

The object translates only (constant orientation, (3.2)); each end-effector i
presses on it at the contact point

    p_ci = p_o + r_i                                    (3.1) with R_o = I, (3.2)

and deforms it by

    δ_i = p_i - p_ci                                    (3.3)

which produces the force the end-effector exerts on the object

    f_i = ∇P(δ_i) = K_i δ_i,   P(δ_i) = ½ δ_iᵀ K_i δ_i   (3.4)-(3.6)

with ``K_i = k_n d_i d_iᵀ + k_t (I - d_i d_iᵀ)`` (isotropic ``K_i = k I`` by default,
``k_t = k_n``).  ``d_i`` is the unit contact normal pointing from the end-effector
into the object, so pressing in (δ_i·d_i > 0) pushes the object along d_i.  The
arm feels the opposite force, -f_i (the ``J_iᵀ f_i`` term of (3.32)).

Unilateral contact: contact i exists only while its normal deformation
``δ_i·d_i > 0``; otherwise it is released, exerts no force and stores no energy
(``released[i]`` is True).  Note that with tangential stiffness the potential is
discontinuous at release when the tangential deformation is not zero: P drops from
``½ k_t |δ_t|²`` to 0 (energy lost) and jumps back up at re-contact (energy
created).  Energy balances across a release/re-contact must account for that.

The object dynamics (3.7), ``m_o p̈_o = Σ f_i (+ m_o g)``, are integrated with
semi-implicit (symplectic) Euler: ``v⁺ = v + dt (Σ f_i / m_o + g)``,
``p⁺ = p + dt v⁺`` (the same scheme PyBullet and the rigid plant use).
"""

from __future__ import annotations

import numpy as np

from coop_teleop_description.checks import real

__all__ = ['GraspObject', 'as_vec3', 'as_points']


def as_vec3(name: str, value) -> np.ndarray:
    """Return ``value`` as a finite float array of shape (3,), else raise ValueError."""
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be a 3-vector of reals, got {value!r}') from exc
    if arr.shape != (3,):
        raise ValueError(f'{name} must have shape (3,), got {arr.shape}')
    if not np.isfinite(arr).all():
        raise ValueError(f'{name} must be finite, got {arr}')
    return arr


def as_points(name: str, value, n: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float array of shape (n, 3), else raise ValueError."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be an (n, 3) array of reals') from exc
    if arr.ndim == 1 and arr.shape == (3,) and n in (None, 1):
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f'{name} must have shape (n, 3), got {arr.shape}')
    if n is not None and arr.shape[0] != n:
        raise ValueError(f'{name} must have {n} rows (one per contact), got {arr.shape[0]}')
    if not np.isfinite(arr).all():
        raise ValueError(f'{name} must be finite')
    return arr


class GraspObject:
    """Deformable, purely translating object grasped at n contacts, eqs. (3.1)-(3.7).

    Parameters
    ----------
    mass : m_o [kg], > 0.
    stiffness : normal stiffness k_n [N/m], > 0.
    contact_offsets : (n, 3) r_i, contact points relative to p_o (object frame = world
        orientation, (3.2)).
    normals : (n, 3) d_i, contact normals from the end-effector into the object
        (normalised here; a zero vector is rejected).
    position, velocity : p_o, ṗ_o, shape (3,).
    tangential_stiffness : k_t [N/m] >= 0; default ``stiffness`` (isotropic spring).
    """

    def __init__(self, mass, stiffness, contact_offsets, normals, position,
                 velocity=(0.0, 0.0, 0.0), tangential_stiffness=None):
        self.mass = real('mass', mass, 0.0, strict=True)
        self.stiffness = real('stiffness', stiffness, 0.0, strict=True)
        self.tangential_stiffness = (self.stiffness if tangential_stiffness is None
                                     else real('tangential_stiffness', tangential_stiffness, 0.0))
        self.r = as_points('contact_offsets', contact_offsets)
        self.n = self.r.shape[0]
        if self.n < 1:
            raise ValueError('need at least one contact')
        d = as_points('normals', normals, self.n)
        norms = np.linalg.norm(d, axis=1)
        if np.any(norms < 1e-9):
            raise ValueError('contact normals must be non-zero vectors')
        self.d = d / norms[:, None]
        eye = np.eye(3)
        self.K = np.array([self.stiffness * np.outer(di, di)
                           + self.tangential_stiffness * (eye - np.outer(di, di))
                           for di in self.d])
        self.released = np.zeros(self.n, dtype=bool)
        self.ever_released = np.zeros(self.n, dtype=bool)
        self.reset(position, velocity)

    @classmethod
    def grasping(cls, p_ee, normals, mass, stiffness, squeeze=0.0, position=None,
                 velocity=(0.0, 0.0, 0.0), tangential_stiffness=None) -> 'GraspObject':
        """Object grasped at the current end-effector positions with a preload.

        Chooses r_i (3.1) so that the initial deformation (3.3) is
        ``δ_i = squeeze_i d_i``: ``r_i = p_i - squeeze_i d_i - p_o``.  ``position``
        (p_o) defaults to the centroid of ``p_ee``; ``squeeze`` is a scalar or (n,)
        normal preload [m] (>= 0 keeps every contact closed at the start).
        """
        p_ee = as_points('p_ee', p_ee)
        d = as_points('normals', normals, p_ee.shape[0])
        norms = np.linalg.norm(d, axis=1)
        if np.any(norms < 1e-9):
            raise ValueError('contact normals must be non-zero vectors')
        d = d / norms[:, None]
        s = np.broadcast_to(np.asarray(squeeze, dtype=float), (p_ee.shape[0],))
        if not np.isfinite(s).all():
            raise ValueError('squeeze must be finite')
        p_o = p_ee.mean(axis=0) if position is None else as_vec3('position', position)
        r = p_ee - s[:, None] * d - p_o[None, :]
        return cls(mass, stiffness, r, d, p_o, velocity, tangential_stiffness)

    # ------------------------------------------------------------------ state
    def reset(self, position, velocity=(0.0, 0.0, 0.0)) -> None:
        """Set p_o and ṗ_o; clears the release record."""
        self.p = as_vec3('position', position)
        self.v = as_vec3('velocity', velocity)
        self.released[:] = False
        self.ever_released[:] = False

    @property
    def position(self) -> np.ndarray:
        return self.p.copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.v.copy()

    # ------------------------------------------------------------------ kinematics
    def contact_points(self) -> np.ndarray:
        """Undeformed contact points p_ci = p_o + r_i, eqs. (3.1)-(3.2); shape (n, 3)."""
        return self.p[None, :] + self.r

    def deformations(self, p_ee) -> np.ndarray:
        """Deformation vectors δ_i = p_i - p_ci, eq. (3.3); shape (n, 3)."""
        return as_points('p_ee', p_ee, self.n) - self.contact_points()

    def normal_deformations(self, p_ee) -> np.ndarray:
        """δ_i·d_i (> 0: pressing into the object); shape (n,)."""
        return np.einsum('ij,ij->i', self.deformations(p_ee), self.d)

    def in_contact(self, p_ee) -> np.ndarray:
        """Boolean mask of active contacts, δ_i·d_i > 0."""
        return self.normal_deformations(p_ee) > 0.0

    # ------------------------------------------------------------------ forces / energy
    def _forces_from_delta(self, delta: np.ndarray):
        active = np.einsum('ij,ij->i', delta, self.d) > 0.0
        f = np.einsum('ijk,ik->ij', self.K, delta)
        f[~active] = 0.0
        return f, active

    def contact_forces(self, p_ee, record: bool = True) -> np.ndarray:
        """Forces f_i = ∇P(δ_i) = K_i δ_i the end-effectors exert ON THE OBJECT, eq. (3.4).

        ``p_ee``: (n, 3) end-effector positions p_i.  Released contacts
        (δ_i·d_i <= 0) give f_i = 0 and, if ``record``, set ``released[i]`` (and the
        latched ``ever_released[i]``).  The arm i feels -f_i, eq. (3.32).
        """
        return self.contact_forces_and_deformations(p_ee, record)[0]

    def contact_forces_and_deformations(self, p_ee, record: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`contact_forces`, :meth:`deformations`) of ``p_ee``, the deformations computed once."""
        delta = self.deformations(p_ee)
        f, active = self._forces_from_delta(delta)
        if record:
            self.released = ~active
            self.ever_released |= ~active
        return f, delta

    def potentials(self, p_ee) -> np.ndarray:
        """Contact potentials P(δ_i) = ½ δ_iᵀ K_i δ_i (0 when released), eqs. (3.4)-(3.5); (n,)."""
        delta = self.deformations(p_ee)
        active = np.einsum('ij,ij->i', delta, self.d) > 0.0
        P = 0.5 * np.einsum('ij,ijk,ik->i', delta, self.K, delta)
        P[~active] = 0.0
        return P

    def potential_energy(self, p_ee) -> float:
        """Total elastic energy Σ_i P(δ_i) stored in the object [J]."""
        return float(np.sum(self.potentials(p_ee)))

    def kinetic_energy(self) -> float:
        """½ m_o |ṗ_o|² [J]."""
        return 0.5 * self.mass * float(self.v @ self.v)

    def gravity_potential(self, gravity=(0.0, 0.0, 0.0)) -> float:
        """-m_o gᵀ p_o [J] (zero reference at the world origin)."""
        return -self.mass * float(as_vec3('gravity', gravity) @ self.p)

    def momentum(self) -> np.ndarray:
        return self.mass * self.v

    # ------------------------------------------------------------------ dynamics
    def acceleration(self, forces, gravity=(0.0, 0.0, 0.0)) -> np.ndarray:
        """p̈_o = Σ f_i / m_o + g, eq. (3.7)."""
        f = as_points('forces', forces, self.n)
        return f.sum(axis=0) / self.mass + as_vec3('gravity', gravity)

    def step(self, dt, forces, gravity=(0.0, 0.0, 0.0)) -> None:
        """Advance (3.7) ``m_o p̈_o = Σ f_i + m_o g`` by ``dt`` with semi-implicit Euler.

        ``v⁺ = v + dt p̈_o``, ``p⁺ = p + dt v⁺``.  ``forces``: (n, 3) forces on the
        object (e.g. from :meth:`contact_forces`).  Bad shapes / non-finite values
        raise ValueError and leave the state untouched.
        """
        dt = real('dt', dt, 0.0, strict=True)
        acc = self.acceleration(forces, gravity)
        v = self.v + dt * acc
        self.p = self.p + dt * v
        self.v = v
