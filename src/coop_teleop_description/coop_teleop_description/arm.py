"""Serial arms described by standard Denavit–Hartenberg tables (thesis 3.1, Table D.1).

Convention (standard DH, as in the thesis):

    T_{i-1,i}(q_i) = Rz(θ_i + q_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)      (revolute)
    T_{i-1,i}(q_i) = Rz(θ_i) · Tz(d_i + q_i) · Tx(a_i) · Rx(α_i)      (prismatic)

Frame 0 is the arm base; ``ArmDescription.base`` is the fixed world <- base
transform (4x4).  The end-effector point is the origin of DH frame n.

Units: metres, radians, kilograms, kg·m².  A link's ``LinkInertia`` (mass, centre of
mass, inertia tensor about the centre of mass) is expressed in DH frame i, the frame
at the distal end of link i, which moves rigidly with link i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .checks import real
from .paths import config_dir

__all__ = ['DHJoint', 'LinkInertia', 'ArmDescription', 'load_arm', 'available_arms',
           'rpy_to_matrix', 'matrix_to_rpy', 'manipulability']

JOINT_KINDS = ('revolute', 'prismatic')


# ---------------------------------------------------------------------------- helpers
def _rot_x(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def manipulability(J) -> float:
    """Yoshikawa's w = sqrt(det(J Jᵀ)) of position Jacobian rows ``J``: the measure the thesis keeps
    within 0.1-0.2 for the DIA10 arms (0 at a singularity)."""
    J = np.asarray(J, dtype=float)
    return float(math.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in np.asarray(rpy, dtype=float).reshape(3))
    return _rot_z(y) @ _rot_y(p) @ _rot_x(r)


def matrix_to_rpy(R) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (roll, pitch, yaw); handles pitch = ±π/2."""
    R = np.asarray(R, dtype=float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: only roll ∓ yaw is defined; put it all in roll
        yaw = 0.0
        roll = math.atan2(-R[1, 2], R[1, 1])
    return np.array([roll, pitch, yaw])


def _homogeneous(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(p, dtype=float).reshape(3)
    return T


def _vector(where: str, value, size: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{where}: expected {size} numbers, got {value!r}') from None
    if a.shape != (size,):
        raise ValueError(f'{where}: expected {size} numbers, got shape {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{where}: must be finite, got {value!r}')
    return a


def _inertia_matrix(where: str, value) -> np.ndarray:
    """3x3 list, 6 numbers (ixx, iyy, izz, ixy, ixz, iyz) or 3 numbers (diagonal)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{where}: expected an inertia tensor, got {value!r}') from None
    if a.shape == (3,):
        a = np.diag(a)
    elif a.shape == (6,):
        ixx, iyy, izz, ixy, ixz, iyz = a
        a = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    elif a.shape != (3, 3):
        raise ValueError(f'{where}: expected a 3x3 matrix, 6 numbers (ixx iyy izz ixy ixz iyz) '
                         f'or 3 numbers (diagonal), got shape {a.shape}')
    return a


def cylinder_inertia(mass: float, radius: float, length: float, axis) -> np.ndarray:
    """Inertia about the centre of mass of a uniform solid cylinder with the given axis."""
    u = np.asarray(axis, dtype=float)
    nu = np.linalg.norm(u)
    u = u / nu if nu > 0 else np.array([0.0, 0.0, 1.0])
    uu = np.outer(u, u)
    perp = mass * (3.0 * radius ** 2 + length ** 2) / 12.0
    axial = 0.5 * mass * radius ** 2
    return perp * (np.eye(3) - uu) + axial * uu


# ---------------------------------------------------------------------------- data
@dataclass(frozen=True)
class DHJoint:
    """One standard-DH row: T = Rz(θ + q) Tz(d) Tx(a) Rx(α); for 'prismatic' q adds to d."""

    d: float
    a: float
    alpha: float
    theta: float = 0.0
    kind: str = 'revolute'

    def __post_init__(self):
        for k in ('d', 'a', 'alpha', 'theta'):
            object.__setattr__(self, k, real(f'DHJoint.{k}', getattr(self, k)))
        if self.kind not in JOINT_KINDS:
            raise ValueError(f'DHJoint.kind must be one of {JOINT_KINDS}, got {self.kind!r}')

    def fixed_transform(self) -> np.ndarray:
        """Rz(θ) Tz(d) Tx(a) Rx(α): the joint's transform at q = 0 (4x4)."""
        return self.transform(0.0)

    def transform(self, q: float) -> np.ndarray:
        """T_{i-1,i}(q) (4x4)."""
        th = self.theta + (q if self.kind == 'revolute' else 0.0)
        d = self.d + (q if self.kind == 'prismatic' else 0.0)
        R = _rot_z(th) @ _rot_x(self.alpha)
        p = np.array([self.a * math.cos(th), self.a * math.sin(th), d])
        return _homogeneous(R, p)


@dataclass(frozen=True, eq=False)
class LinkInertia:
    """Mass [kg], centre of mass [m] and inertia about the centre of mass [kg m²], in DH frame i."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        m = real('LinkInertia.mass', self.mass)
        if m < 0:
            raise ValueError(f'LinkInertia.mass must be >= 0, got {m}')
        c = _vector('LinkInertia.com', self.com, 3)
        I = _inertia_matrix('LinkInertia.inertia', self.inertia)
        if not np.all(np.isfinite(I)):
            raise ValueError('LinkInertia.inertia must be finite')
        if not np.allclose(I, I.T, rtol=0, atol=1e-12 * max(1.0, np.abs(I).max())):
            raise ValueError('LinkInertia.inertia must be symmetric')
        I = 0.5 * (I + I.T)
        ev = np.linalg.eigvalsh(I)
        tol = 1e-12 * max(1.0, np.abs(ev).max())
        if ev.min() < -tol:
            raise ValueError(f'LinkInertia.inertia must be positive semi-definite (eigenvalues {ev})')
        # principal moments of a physical body satisfy the triangle inequality
        s = np.sort(ev)
        if s[0] + s[1] < s[2] - 1e-9 * max(1.0, s[2]):
            raise ValueError(f'LinkInertia.inertia violates the triangle inequality (principal moments {s})')
        c.setflags(write=False)
        I.setflags(write=False)
        object.__setattr__(self, 'mass', m)
        object.__setattr__(self, 'com', c)
        object.__setattr__(self, 'inertia', I)

    def scaled(self, factor: float) -> 'LinkInertia':
        """Mass and inertia times ``factor``, centre of mass unchanged."""
        return LinkInertia(self.mass * factor, self.com.copy(), self.inertia * factor)

    def __repr__(self):
        return f'LinkInertia(mass={self.mass!r}, com={self.com.tolist()!r}, inertia={self.inertia.tolist()!r})'


def combine_inertias(parts) -> LinkInertia:
    """One LinkInertia for rigidly joined bodies given as (mass, com, inertia about com) in one frame."""
    parts = [(float(m), np.asarray(c, float), np.asarray(I, float)) for m, c, I in parts]
    M = sum(m for m, _, _ in parts)
    if M <= 0:
        return LinkInertia(0.0, np.zeros(3), np.zeros((3, 3)))
    com = sum(m * c for m, c, _ in parts) / M
    I_tot = np.zeros((3, 3))
    for m, c, I in parts:
        r = c - com
        I_tot += I + m * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return LinkInertia(M, com, I_tot)


@dataclass(frozen=True, eq=False)
class ArmDescription:
    """A serial arm: DH rows, link inertias, base placement and names.

    Attributes
    ----------
    name : str
    joints : tuple of DHJoint (n rows)
    links : tuple of LinkInertia (n, link i in DH frame i)
    base : (4, 4) world <- base (DH frame 0) homogeneous transform
    joint_names : tuple of n str
    ee_link_name : name of the fixed end-effector link (DH frame n) in the URDF
    kinematic_parameter_mask : (n, 2) bool, [i, 0] -> d_i is in b, [i, 1] -> a_i is in b
    joint_limits : tuple of n (lower, upper, velocity, effort) for the URDF
    visual_radius : radius [m] of the cylinders drawn for the links
    """

    name: str
    joints: tuple
    links: tuple
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    joint_names: tuple = None
    ee_link_name: str = 'ee'
    kinematic_parameter_mask: np.ndarray = None
    joint_limits: tuple = None
    visual_radius: float = 0.03

    def __post_init__(self):
        joints = tuple(self.joints)
        links = tuple(self.links)
        if not joints:
            raise ValueError('ArmDescription needs at least one joint')
        if any(not isinstance(j, DHJoint) for j in joints):
            raise ValueError('ArmDescription.joints must be DHJoint instances')
        if len(links) != len(joints):
            raise ValueError(f'ArmDescription: {len(joints)} joints but {len(links)} links')
        if any(not isinstance(l, LinkInertia) for l in links):
            raise ValueError('ArmDescription.links must be LinkInertia instances')
        n = len(joints)
        base = np.asarray(self.base, dtype=float)
        if base.shape != (4, 4) or not np.all(np.isfinite(base)):
            raise ValueError(f'ArmDescription.base must be a finite 4x4 transform, got shape {base.shape}')
        R = base[:3, :3]
        if (not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0
                or not np.allclose(base[3], [0, 0, 0, 1])):
            raise ValueError('ArmDescription.base must be a rigid transform (rotation + translation)')
        base = base.copy()
        base.setflags(write=False)
        names = self.joint_names
        if names is None:
            names = tuple(f'joint{i + 1}' for i in range(n))
        names = tuple(str(s) for s in names)
        if len(names) != n or len(set(names)) != n:
            raise ValueError(f'ArmDescription.joint_names must be {n} distinct names, got {names}')
        mask = self.kinematic_parameter_mask
        if mask is None:
            mask = np.array([[j.d != 0.0, j.a != 0.0] for j in joints], dtype=bool)
        mask = np.array(mask, dtype=bool)
        if mask.shape != (n, 2):
            raise ValueError(f'kinematic_parameter_mask must have shape ({n}, 2), got {mask.shape}')
        mask.setflags(write=False)
        limits = self.joint_limits
        if limits is None:
            limits = tuple((-2 * math.pi, 2 * math.pi, 10.0, 1000.0) if j.kind == 'revolute'
                           else (-1.0, 1.0, 2.0, 1000.0) for j in joints)
        limits = tuple(tuple(float(v) for v in l) for l in limits)
        if len(limits) != n or any(len(l) != 4 for l in limits):
            raise ValueError('joint_limits must be n tuples (lower, upper, velocity, effort)')
        object.__setattr__(self, 'name', str(self.name))
        object.__setattr__(self, 'joints', joints)
        object.__setattr__(self, 'links', links)
        object.__setattr__(self, 'base', base)
        object.__setattr__(self, 'joint_names', names)
        object.__setattr__(self, 'kinematic_parameter_mask', mask)
        object.__setattr__(self, 'joint_limits', limits)
        object.__setattr__(self, 'ee_link_name', str(self.ee_link_name))
        object.__setattr__(self, 'visual_radius', float(self.visual_radius))

    # ------------------------------------------------------------------ basic facts
    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def total_mass(self) -> float:
        return float(sum(l.mass for l in self.links))

    @property
    def joint_kinds(self) -> tuple:
        return tuple(j.kind for j in self.joints)

    def __repr__(self):
        return f'ArmDescription(name={self.name!r}, n={self.n}, b={self.kinematic_parameters().tolist()})'

    # ------------------------------------------------------------------ kinematic parameters b
    @property
    def kinematic_parameter_names(self) -> list:
        """[(i, 'd'|'a'), ...] (i 0-based joint index) naming each entry of b, in order d1, a1, ..., dn, an."""
        out = []
        for i in range(self.n):
            if self.kinematic_parameter_mask[i, 0]:
                out.append((i, 'd'))
            if self.kinematic_parameter_mask[i, 1]:
                out.append((i, 'a'))
        return out

    @property
    def kinematic_parameter_labels(self) -> list:
        """Thesis-style labels of b: ['d1', 'a2', ...] (1-based)."""
        return [f'{k}{i + 1}' for i, k in self.kinematic_parameter_names]

    def kinematic_parameters(self) -> np.ndarray:
        """b of (3.8): the structurally nonzero d_i, a_i in order (d1, a1, ..., dn, an)."""
        return np.array([getattr(self.joints[i], k) for i, k in self.kinematic_parameter_names], dtype=float)

    def with_kinematic_parameters(self, b) -> 'ArmDescription':
        """Same arm with b replaced (the structure, i.e. which d_i, a_i are parameters, is kept)."""
        names = self.kinematic_parameter_names
        b = np.asarray(b, dtype=float)
        if b.shape != (len(names),):
            raise ValueError(f'{self.name}: b must have shape ({len(names)},), got {b.shape}')
        if not np.all(np.isfinite(b)):
            raise ValueError(f'{self.name}: b must be finite')
        vals = {(i, k): float(v) for (i, k), v in zip(names, b)}
        joints = tuple(DHJoint(d=vals.get((i, 'd'), j.d), a=vals.get((i, 'a'), j.a), alpha=j.alpha,
                               theta=j.theta, kind=j.kind) for i, j in enumerate(self.joints))
        return self._replace(joints=joints)

    # ------------------------------------------------------------------ variants
    def _replace(self, **kw) -> 'ArmDescription':
        args = dict(name=self.name, joints=self.joints, links=self.links, base=self.base,
                    joint_names=self.joint_names, ee_link_name=self.ee_link_name,
                    kinematic_parameter_mask=self.kinematic_parameter_mask,
                    joint_limits=self.joint_limits, visual_radius=self.visual_radius)
        args.update(kw)
        return ArmDescription(**args)

    def placed(self, base_xyz, base_rpy=(0.0, 0.0, 0.0), name=None) -> 'ArmDescription':
        """Same arm with its base (DH frame 0) at ``base_xyz`` [m], ``base_rpy`` [rad] in the world."""
        xyz = _vector('base_xyz', base_xyz, 3)
        rpy = _vector('base_rpy', base_rpy, 3)
        return self._replace(base=_homogeneous(rpy_to_matrix(rpy), xyz),
                             name=self.name if name is None else name)

    def scaled(self, kinematic: float = 1.0, dynamic: float = 1.0) -> 'ArmDescription':
        """Nominal model: b times ``kinematic``; masses and inertias times ``dynamic``.

        Centres of mass stay where they are in DH frame i (they are not scaled).
        A 10 % high nominal model is ``scaled(1.1, 1.1)``.
        """
        k = real('kinematic', kinematic)
        dyn = real('dynamic', dynamic)
        if k <= 0 or dyn <= 0:
            raise ValueError(f'scale factors must be > 0, got kinematic={k}, dynamic={dyn}')
        arm = self.with_kinematic_parameters(self.kinematic_parameters() * k)
        return arm._replace(links=tuple(l.scaled(dyn) for l in self.links))

    # ------------------------------------------------------------------ kinematics (reference, not fast)
    def frame_transforms(self, q) -> np.ndarray:
        """World <- DH frame i transforms for i = 0..n, shape (n+1, 4, 4) (reference implementation)."""
        q = _vector('q', q, self.n)
        out = np.empty((self.n + 1, 4, 4))
        T = self.base.copy()
        out[0] = T
        for i, (j, qi) in enumerate(zip(self.joints, q)):
            T = T @ j.transform(qi)
            out[i + 1] = T
        return out

    def ee_position(self, q) -> np.ndarray:
        """End-effector position (origin of DH frame n) in the world (reference implementation)."""
        return self.frame_transforms(q)[-1, :3, 3].copy()

    def position_jacobian(self, q) -> np.ndarray:
        """Geometric position Jacobian J_p (3, n) of the end-effector, world frame:
        column i = z_{i-1} x (p_n - o_{i-1}) (revolute) or z_{i-1} (prismatic)."""
        F = self.frame_transforms(q)
        p = F[-1, :3, 3]
        J = np.empty((3, self.n))
        for i, j in enumerate(self.joints):
            z, o = F[i, :3, 2], F[i, :3, 3]
            J[:, i] = np.cross(z, p - o) if j.kind == 'revolute' else z
        return J

    def manipulability(self, q, axes=None) -> float:
        """:func:`manipulability` of the position Jacobian rows ``axes`` (default all 3) at ``q``."""
        J = self.position_jacobian(q)
        return manipulability(J if axes is None else J[list(axes)])

    # ------------------------------------------------------------------ URDF
    def urdf(self, prefix: str = '', include_base: bool = True) -> str:
        """URDF loadable by PyBullet and Pinocchio; see :func:`coop_teleop_description.urdf.arm_to_urdf`."""
        from .urdf import arm_to_urdf
        return arm_to_urdf(self, prefix=prefix, include_base=include_base)


# ---------------------------------------------------------------------------- YAML
_TOP_KEYS = {'name', 'description', 'base', 'ee_link', 'joints', 'visual_radius', 'units', 'notes'}
_JOINT_KEYS = {'name', 'd', 'a', 'alpha', 'theta', 'kind', 'limits', 'link'}
_LINK_KEYS = {'mass', 'com', 'inertia', 'rod', 'point_masses'}
_ROD_KEYS = {'mass', 'radius'}
_POINT_KEYS = {'mass', 'at'}
_LIMIT_KEYS = {'lower', 'upper', 'velocity', 'effort'}
_BASE_KEYS = {'xyz', 'rpy'}


def _check_keys(where: str, d, allowed: set, required: set = frozenset()):
    if not isinstance(d, dict):
        raise ValueError(f'{where}: expected a mapping, got {type(d).__name__}')
    unknown = set(d) - allowed
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}')
    missing = set(required) - set(d)
    if missing:
        raise ValueError(f'{where}: missing key(s) {sorted(missing)}')


def _link_from_dict(where: str, spec: dict, joint: DHJoint) -> LinkInertia:
    _check_keys(where, spec, _LINK_KEYS)
    parts = []
    if 'rod' in spec:
        if {'mass', 'com', 'inertia'} & set(spec):
            raise ValueError(f'{where}: give either rod or mass/com/inertia, not both')
        rod = spec['rod']
        _check_keys(f'{where}.rod', rod, _ROD_KEYS, {'mass', 'radius'})
        m = real(f'{where}.rod.mass', rod['mass'], 0.0)
        r = real(f'{where}.rod.radius', rod['radius'], 0.0)
        # segment from the origin of frame i-1 to the origin of frame i, in frame i (q = 0)
        o_prev = np.linalg.inv(joint.fixed_transform())[:3, 3]
        L = float(np.linalg.norm(o_prev))
        parts.append((m, 0.5 * o_prev, cylinder_inertia(m, r, L, o_prev if L > 0 else [0, 0, 1])))
    elif {'mass', 'com', 'inertia'} & set(spec):
        missing = {'mass', 'com', 'inertia'} - set(spec)
        if missing:
            raise ValueError(f'{where}: missing key(s) {sorted(missing)} (mass, com and inertia go together)')
        m = real(f'{where}.mass', spec['mass'], 0.0)
        parts.append((m, _vector(f'{where}.com', spec['com'], 3), _inertia_matrix(f'{where}.inertia', spec['inertia'])))
    for k, pm in enumerate(spec.get('point_masses') or []):
        _check_keys(f'{where}.point_masses[{k}]', pm, _POINT_KEYS, {'mass', 'at'})
        parts.append((real(f'{where}.point_masses[{k}].mass', pm['mass'], 0.0),
                      _vector(f'{where}.point_masses[{k}].at', pm['at'], 3), np.zeros((3, 3))))
    if not parts:
        raise ValueError(f'{where}: no mass given (use rod, mass/com/inertia and/or point_masses)')
    if len(parts) == 1:
        try:
            return LinkInertia(*parts[0])
        except ValueError as e:
            raise ValueError(f'{where}: {e}') from None
    try:
        return combine_inertias(parts)
    except ValueError as e:
        raise ValueError(f'{where}: {e}') from None


def arm_from_dict(spec: dict, default_name: str = 'arm') -> ArmDescription:
    """Build an ArmDescription from the YAML mapping (see config/robots/*.yaml for the schema)."""
    _check_keys('robot', spec, _TOP_KEYS, {'joints'})
    name = str(spec.get('name', default_name))
    where0 = f'robot {name!r}'
    base = spec.get('base') or {}
    _check_keys(f'{where0}.base', base, _BASE_KEYS)
    base_T = _homogeneous(rpy_to_matrix(_vector(f'{where0}.base.rpy', base.get('rpy', [0, 0, 0]), 3)),
                          _vector(f'{where0}.base.xyz', base.get('xyz', [0, 0, 0]), 3))
    jspecs = spec['joints']
    if not isinstance(jspecs, list) or not jspecs:
        raise ValueError(f'{where0}.joints: expected a non-empty list')
    joints, links, names, limits = [], [], [], []
    for i, js in enumerate(jspecs):
        where = f'{where0}.joints[{i}]'
        _check_keys(where, js, _JOINT_KEYS, {'d', 'a', 'alpha', 'link'})
        kind = js.get('kind', 'revolute')
        if kind not in JOINT_KINDS:
            raise ValueError(f'{where}.kind: must be one of {JOINT_KINDS}, got {kind!r}')
        j = DHJoint(d=real(f'{where}.d', js['d']), a=real(f'{where}.a', js['a']),
                    alpha=real(f'{where}.alpha', js['alpha']),
                    theta=real(f'{where}.theta', js.get('theta', 0.0)), kind=kind)
        joints.append(j)
        links.append(_link_from_dict(f'{where}.link', js['link'], j))
        names.append(str(js.get('name', f'joint{i + 1}')))
        default_lim = ({'lower': -2 * math.pi, 'upper': 2 * math.pi, 'velocity': 10.0, 'effort': 1000.0}
                       if kind == 'revolute' else
                       {'lower': -1.0, 'upper': 1.0, 'velocity': 2.0, 'effort': 1000.0})
        lim = js.get('limits') or {}
        _check_keys(f'{where}.limits', lim, _LIMIT_KEYS)
        lim = {**default_lim, **lim}
        lo, hi = real(f'{where}.limits.lower', lim['lower']), real(f'{where}.limits.upper', lim['upper'])
        if lo > hi:
            raise ValueError(f'{where}.limits: lower {lo} > upper {hi}')
        limits.append((lo, hi, real(f'{where}.limits.velocity', lim['velocity'], 0.0),
                       real(f'{where}.limits.effort', lim['effort'], 0.0)))
    if len(set(names)) != len(names):
        raise ValueError(f'{where0}: joint names must be distinct, got {names}')
    vr = real(f'{where0}.visual_radius', spec.get('visual_radius', 0.03), 0.0)
    return ArmDescription(name=name, joints=tuple(joints), links=tuple(links), base=base_T,
                          joint_names=tuple(names), ee_link_name=str(spec.get('ee_link', 'ee')),
                          joint_limits=tuple(limits), visual_radius=vr)


def available_arms() -> list:
    """Names of the robot files under config/robots/."""
    try:
        d = config_dir() / 'robots'
    except FileNotFoundError:
        return []
    return sorted(p.stem for p in d.glob('*.yaml'))


def load_arm(name_or_path) -> ArmDescription:
    """Load a robot by name (``config/robots/<name>.yaml``) or from a YAML path.

    ``'<tree>:<branch>'`` (e.g. ``'motoman_dia10:right'``) is one branch of a robot
    tree without its shared rows (the DIA10 arm without the torso: joints 2-8), see
    :meth:`coop_teleop_description.tree.RobotTree.branch_base`.

    Raises ValueError for an unknown name, unknown/missing keys, wrong sizes,
    negative masses or non-physical inertias (the message says where).
    """
    if isinstance(name_or_path, dict):
        return arm_from_dict(name_or_path)
    s = str(name_or_path)
    if ':' in s and '/' not in s:
        # 'tree:branch': the branch's own rows of a robot tree, base = identity (the shared
        # rows are held fixed; place the arm at their end frame with base_xyz / base_rpy)
        from .tree import load_tree
        tree_name, branch = s.split(':', 1)
        tree = load_tree(tree_name)
        if branch not in tree.branches:
            raise ValueError(f'robot tree {tree_name!r} has no branch {branch!r}; branches: {list(tree.branches)}')
        return tree.branches[branch]
    p = Path(s).expanduser()
    if not (p.suffix in ('.yaml', '.yml') or p.is_file() or '/' in s):
        try:
            p = config_dir() / 'robots' / f'{s}.yaml'
        except FileNotFoundError as e:
            raise ValueError(f'unknown robot {s!r}: {e}') from None
        if not p.is_file():
            raise ValueError(f'unknown robot {s!r}; available: {available_arms()} (or give a YAML path)')
    if not p.is_file():
        raise ValueError(f'robot file {str(p)!r} not found')
    try:
        spec = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f'robot file {str(p)!r} is not valid YAML: {e}') from None
    if not isinstance(spec, dict):
        raise ValueError(f'robot file {str(p)!r}: expected a mapping at the top level')
    if 'branches' in spec:
        raise ValueError(f'robot file {p.name} is a robot tree (arms sharing joints), not one serial arm: '
                         'load it with coop_teleop_description.load_tree, or use one of its branch files')
    try:
        return arm_from_dict(spec, default_name=p.stem)
    except ValueError as e:
        raise ValueError(f'{p.name}: {e}') from None
