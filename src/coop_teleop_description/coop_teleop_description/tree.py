"""A robot made of serial arms sharing their first joints: the 15-joint Motoman DIA10 (Appendix D).

Table D.1 gives the DIA10 as two 8-row DH chains, right (q1, q2..q8) and left
(q1, q9..q15), whose first row is the same rotating torso.  A :class:`RobotTree`
is built from such per-arm files (``config/robots/motoman_dia10.yaml`` names
them): the ``shared_joints`` leading rows become the ``root`` chain, the rest of
each file a branch hanging from the root's last frame.  The shared rows must be
identical in every file (DH values, name, limits, inertia): checked on loading.

* :meth:`RobotTree.urdf` is one URDF (``urdf.tree_to_urdf``) with every joint
  once, loadable by PyBullet and Pinocchio alike; its joint order is q_M of
  (D.3a): root joints, then each branch's joints in file order.
* :meth:`RobotTree.chain` is the full serial chain of one branch (root rows +
  its rows: exactly that arm file, placed at the tree's base), the reference for
  its forward kinematics (the DH product) and what a per-arm controller uses.
* :meth:`RobotTree.ee_transforms` is the DH product for each branch at a q_M.

ROS-free: numpy and PyYAML.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .arm import ArmDescription, _homogeneous, load_arm, rpy_to_matrix
from .paths import config_dir

__all__ = ['RobotTree', 'load_tree', 'is_tree_file']

_TREE_KEYS = {'name', 'description', 'base', 'shared_joints', 'branches', 'units', 'notes'}


def is_tree_file(spec) -> bool:
    return isinstance(spec, dict) and 'branches' in spec


@dataclass(frozen=True)
class RobotTree:
    name: str
    base: np.ndarray          # world <- DH frame 0 of the root
    root: ArmDescription      # the shared rows (base = identity)
    branches: dict            # branch name -> ArmDescription of its own rows (base = identity)
    chains: dict              # branch name -> full serial chain (root + branch rows, placed at base)

    @property
    def n(self) -> int:
        return self.root.n + sum(b.n for b in self.branches.values())

    @property
    def joint_names(self) -> list:
        """q_M order: root joints, then each branch's joints."""
        return list(self.root.joint_names) + [j for b in self.branches.values() for j in b.joint_names]

    @property
    def total_mass(self) -> float:
        return self.root.total_mass + sum(b.total_mass for b in self.branches.values())

    def ee_link(self, branch: str) -> str:
        return f'{branch}_{self.branches[branch].ee_link_name}'

    def branch_indices(self, branch: str) -> list:
        """Indices into q_M of ``chain(branch)``'s joints (root first)."""
        names = self.joint_names
        return [names.index(j) for j in self.chains[branch].joint_names]

    def branch_base(self, q_root) -> np.ndarray:
        """World <- last frame of the shared rows at ``q_root``: where the branch arms
        (``load_arm('<tree>:<branch>')``) sit while the shared joints are held at q_root."""
        return self.base @ self.root.frame_transforms(q_root)[-1]

    def chain(self, branch: str) -> ArmDescription:
        return self.chains[branch]

    def ee_transforms(self, q_M) -> dict:
        """World <- end-effector of every branch at q_M (the DH product of its chain)."""
        q = np.asarray(q_M, dtype=float).reshape(-1)
        if q.shape != (self.n,):
            raise ValueError(f'q_M must have {self.n} entries, got {q.size}')
        return {b: self.chains[b].frame_transforms(q[self.branch_indices(b)])[-1] for b in self.branches}

    def urdf(self, prefix: str = '', include_base: bool = True) -> str:
        from .urdf import tree_to_urdf
        return tree_to_urdf(self, prefix=prefix, include_base=include_base)


def _same_row(a: ArmDescription, b: ArmDescription, i: int) -> bool:
    ja, jb = a.joints[i], b.joints[i]
    la, lb = a.links[i], b.links[i]
    return ((ja.d, ja.a, ja.alpha, ja.theta, ja.kind) == (jb.d, jb.a, jb.alpha, jb.theta, jb.kind)
            and a.joint_names[i] == b.joint_names[i] and a.joint_limits[i] == b.joint_limits[i]
            and la.mass == lb.mass and np.array_equal(la.com, lb.com) and np.array_equal(la.inertia, lb.inertia))


def tree_from_dict(spec: dict, default_name: str = 'tree') -> RobotTree:
    unknown = sorted(set(spec) - _TREE_KEYS)
    if unknown:
        raise ValueError(f'unknown key(s) {unknown}; known: {sorted(_TREE_KEYS)}')
    branches = spec.get('branches')
    if not isinstance(branches, dict) or len(branches) < 2:
        raise ValueError('branches must map at least two branch names to robot files')
    k = spec.get('shared_joints', 1)
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f'shared_joints must be an integer >= 1, got {k!r}')
    arms = {}
    for name, robot in branches.items():
        arm = load_arm(robot)
        if arm.n <= k:
            raise ValueError(f'branch {name!r} ({robot}) has {arm.n} joints, needs more than shared_joints = {k}')
        if not np.allclose(arm.base, np.eye(4)):
            raise ValueError(f'branch {name!r} ({robot}) must have its base at the origin (the tree places it)')
        arms[name] = arm
    first = next(iter(arms.values()))
    for name, arm in arms.items():
        for i in range(k):
            if not _same_row(first, arm, i):
                raise ValueError(f'shared row {i + 1} ({arm.joint_names[i]}) of branch {name!r} differs from '
                                 f'that of branch {next(iter(arms))!r}: the shared joints must be identical')
    base = spec.get('base') or {}
    T = _homogeneous(rpy_to_matrix(base.get('rpy', [0.0, 0.0, 0.0])), base.get('xyz', [0.0, 0.0, 0.0]))

    def part(arm, lo, hi, name):
        return ArmDescription(name=name, joints=arm.joints[lo:hi], links=arm.links[lo:hi],
                              joint_names=arm.joint_names[lo:hi], ee_link_name=arm.ee_link_name,
                              joint_limits=arm.joint_limits[lo:hi], visual_radius=arm.visual_radius)
    root = part(first, 0, k, 'root')
    own = {name: part(arm, k, arm.n, name) for name, arm in arms.items()}
    names = list(root.joint_names) + [j for b in own.values() for j in b.joint_names]
    if len(set(names)) != len(names):
        raise ValueError(f'joint names must be distinct across the branches, got {names}')
    chains = {name: arm._replace(base=T, name=name) for name, arm in arms.items()}
    return RobotTree(name=str(spec.get('name', default_name)), base=T, root=root, branches=own, chains=chains)


def load_tree(name_or_path) -> RobotTree:
    """Load a robot tree by name (``config/robots/<name>.yaml``) or path; ValueError if it is bad."""
    p = Path(str(name_or_path))
    if not p.is_file():
        p = config_dir() / 'robots' / f'{name_or_path}.yaml'
    if not p.is_file():
        raise ValueError(f'unknown robot tree {str(name_or_path)!r}')
    spec = yaml.safe_load(p.read_text())
    if not is_tree_file(spec):
        raise ValueError(f'{p.name} is not a robot tree (no "branches"): load it with load_arm')
    try:
        return tree_from_dict(spec, default_name=p.stem)
    except ValueError as e:
        raise ValueError(f'{p.name}: {e}') from None
