"""URDF text generated from an ArmDescription (one file for PyBullet and Pinocchio).

Structure (``P`` = prefix)::

    P world --(P base_joint, fixed, origin = arm.base)--> P base_link      [DH frame 0]
    P base_link --(joint_names[0], axis z at DH frame 0)--> P link1
    P link{i}   --(joint_names[i], origin = Rz(θ_i)Tz(d_i)Tx(a_i)Rx(α_i), axis z)--> P link{i+1}
    P link{n}   --(P ee_joint, fixed, origin = DH row n at q = 0)--> P <ee_link_name>   [DH frame n]

The URDF frame of ``link{i}`` is DH frame i-1 moved by q_i (rotated about / slid
along its z axis), so each joint frame sits on the z axis of DH frame i-1 as DH
requires; the constant part of row i is the origin of the next joint.  Because
Rz and Tz commute, θ_i and d_i can be put in that constant part exactly.

Inertials come from ``arm.links`` (given in DH frame i) re-expressed in the link's
URDF frame and rotated to principal axes, so the tensor written is diagonal:
PyBullet reads only ixx, iyy, izz, and Pinocchio then sees the same body.  Load in
PyBullet with ``useFixedBase=True`` and ``flags=p.URDF_USE_INERTIA_FROM_FILE`` at
the world origin (the base transform is inside the file when ``include_base``);
PyBullet also adds default link damping (linearDamping/angularDamping 0.04) unless
changed with ``changeDynamics``.  Joint damping and friction are 0.  Links carry
visual geometry only (cylinders, spheres, a box for the base): no collision shapes.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from .arm import matrix_to_rpy

__all__ = ['arm_to_urdf', 'tree_to_urdf']


def _f(x: float) -> str:
    x = float(x)
    if x == 0.0:
        return '0'
    return repr(x)


def _vec(v) -> str:
    return ' '.join(_f(x) for x in v)


def _origin(T: np.ndarray) -> str:
    return f'<origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(matrix_to_rpy(T[:3, :3]))}"/>'


def _origin_rp(R: np.ndarray, p) -> str:
    return f'<origin xyz="{_vec(p)}" rpy="{_vec(matrix_to_rpy(R))}"/>'


def _rotation_z_to(u: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis to the unit vector u."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ u)
    v = np.cross(z, u)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = v / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    ang = math.atan2(s, c)
    return np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * (K @ K)


def _principal(I: np.ndarray):
    """Eigen-decomposition I = R diag(ev) R^T with det R = +1."""
    ev, R = np.linalg.eigh(0.5 * (I + I.T))
    if np.linalg.det(R) < 0:
        R[:, 0] = -R[:, 0]
    ev = np.clip(ev, 0.0, None)
    return ev, R


# massless links get an explicit zero inertial: PyBullet would otherwise give them 1 kg
_NULL_INERTIAL = ('<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>'
                  '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')

_COLORS = [(0.85, 0.45, 0.10), (0.20, 0.45, 0.80), (0.30, 0.70, 0.35), (0.75, 0.25, 0.55)]


def _header(name: str, r: float) -> list:
    lines = ['<?xml version="1.0"?>', f'<robot name={quoteattr(name)}>',
             '  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>',
             '  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>']
    for k, c in enumerate(_COLORS):
        lines.append(f'  <material name="c{k}"><color rgba="{_vec(c)} 1"/></material>')
    return lines


def _emit_base(lines: list, P: str, base: np.ndarray, r: float, include_base: bool) -> None:
    """``world`` (optional, fixed joint at ``base``) and ``base_link`` = DH frame 0."""
    if include_base:
        lines.append(f'  <link name={quoteattr(P + "world")}>{_NULL_INERTIAL}</link>')
        lines.append(f'  <joint name={quoteattr(P + "base_joint")} type="fixed">')
        lines.append(f'    <parent link={quoteattr(P + "world")}/><child link={quoteattr(P + "base_link")}/>')
        lines.append(f'    {_origin(base)}')
        lines.append('  </joint>')
    lines.append(f'  <link name={quoteattr(P + "base_link")}>')
    lines.append(f'    {_NULL_INERTIAL}')
    lines.append('    <visual><origin xyz="0 0 0" rpy="0 0 0"/>'
                 f'<geometry><box size="{_vec([4 * r, 4 * r, 2 * r])}"/></geometry><material name="dark"/></visual>')
    lines.append('  </link>')


def _emit_chain(lines: list, P: str, arm, parent: str, link_names: list, first_origin: np.ndarray,
                r: float, color0: int = 0) -> None:
    """The DH rows of ``arm`` as revolute/prismatic joints and links, hanging from ``parent``.

    Joint i's origin is the constant part of row i-1 (``first_origin`` for the first row:
    identity at DH frame 0, or the last constant part of the chain it continues)."""
    fixed = [j.fixed_transform() for j in arm.joints]
    for i, (j, link) in enumerate(zip(arm.joints, arm.links)):
        child = link_names[i]
        T_origin = first_origin if i == 0 else fixed[i - 1]
        lo, hi, vel, eff = arm.joint_limits[i]
        lines.append(f'  <joint name={quoteattr(P + arm.joint_names[i])} type="{j.kind}">')
        lines.append(f'    <parent link={quoteattr(P + parent)}/><child link={quoteattr(P + child)}/>')
        lines.append(f'    {_origin(T_origin)}')
        lines.append('    <axis xyz="0 0 1"/>')
        lines.append(f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" velocity="{_f(vel)}" effort="{_f(eff)}"/>')
        lines.append('    <dynamics damping="0" friction="0"/>')
        lines.append('  </joint>')
        lines.append(f'  <link name={quoteattr(P + child)}>')
        # inertial: DH frame i -> URDF frame of link i+1 is fixed[i]
        Ti = fixed[i]
        com_u = Ti[:3, :3] @ link.com + Ti[:3, 3]
        ev, Rp = _principal(link.inertia)
        lines.append(f'    <inertial>{_origin_rp(Ti[:3, :3] @ Rp, com_u)}<mass value="{_f(link.mass)}"/>'
                     f'<inertia ixx="{_f(ev[0])}" ixy="0" ixz="0" iyy="{_f(ev[1])}" iyz="0" izz="{_f(ev[2])}"/>'
                     '</inertial>')
        color = f'c{(color0 + i) % len(_COLORS)}'
        # joint housing: cylinder along the joint axis (z of this frame)
        shape = (f'<cylinder radius="{_f(1.2 * r)}" length="{_f(2.5 * r)}"/>' if j.kind == 'revolute'
                 else f'<box size="{_vec([2.4 * r, 2.4 * r, 2.5 * r])}"/>')
        lines.append(f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry>{shape}</geometry>'
                     '<material name="grey"/></visual>')
        # link body: cylinder from this frame's origin (o_{i-1}) to o_i
        seg = Ti[:3, 3]
        L = float(np.linalg.norm(seg))
        if L > 1e-6:
            R = _rotation_z_to(seg / L)
            lines.append(f'    <visual>{_origin_rp(R, 0.5 * seg)}<geometry><cylinder radius="{_f(r)}" '
                         f'length="{_f(L)}"/></geometry><material name="{color}"/></visual>')
        lines.append('  </link>')
        parent = child


def _emit_ee(lines: list, P: str, joint: str, parent: str, name: str, T: np.ndarray, r: float) -> None:
    lines.append(f'  <joint name={quoteattr(P + joint)} type="fixed">')
    lines.append(f'    <parent link={quoteattr(P + parent)}/><child link={quoteattr(P + name)}/>')
    lines.append(f'    {_origin(T)}')
    lines.append('  </joint>')
    lines.append(f'  <link name={quoteattr(P + name)}>')
    lines.append(f'    {_NULL_INERTIAL}')
    lines.append(f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="{_f(0.8 * r)}"/>'
                 '</geometry><material name="dark"/></visual>')
    lines.append('  </link>')


def arm_to_urdf(arm, prefix: str = '', include_base: bool = True) -> str:
    P = prefix
    r = max(arm.visual_radius, 1e-3)
    lines = _header(P + arm.name, r)
    _emit_base(lines, P, arm.base, r, include_base)
    _emit_chain(lines, P, arm, 'base_link', [f'link{i + 1}' for i in range(arm.n)], np.eye(4), r)
    _emit_ee(lines, P, 'ee_joint', f'link{arm.n}', arm.ee_link_name, arm.joints[-1].fixed_transform(), r)
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'


def tree_to_urdf(tree, prefix: str = '', include_base: bool = True) -> str:
    """URDF of a :class:`~coop_teleop_description.tree.RobotTree`: the shared root rows
    (``root_link{i}``), then each branch's rows (``<branch>_link{k}``, k = the row's
    index in the branch file, 1-based) and its end-effector ``<branch>_<ee_link>``."""
    P = prefix
    r = max(tree.root.visual_radius, 1e-3)
    lines = _header(P + tree.name, r)
    _emit_base(lines, P, tree.base, r, include_base)
    root_links = [f'root_link{i + 1}' for i in range(tree.root.n)]
    _emit_chain(lines, P, tree.root, 'base_link', root_links, np.eye(4), r)
    last = tree.root.joints[-1].fixed_transform()
    for name, branch in tree.branches.items():
        links = [f'{name}_link{tree.root.n + k + 1}' for k in range(branch.n)]
        _emit_chain(lines, P, branch, root_links[-1], links, last, r, color0=tree.root.n)
        _emit_ee(lines, P, f'{name}_ee_joint', links[-1], tree.ee_link(name),
                 branch.joints[-1].fixed_transform(), r)
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'
