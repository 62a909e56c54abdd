"""The contact force the bridge reports, from the measured end-effector positions (thesis 4.2.2, (4.30)),
and :class:`BridgeModel`, what the bridge node computes from each reading (ROS-free)."""

from __future__ import annotations

import numpy as np

from coop_teleop_description import load_arm
from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import TransportScenario

from .config import BridgeConfig


def deformation_forces(positions: dict, normals: dict, length_m: float, stiffness: float) -> dict:
    """Contact forces from the end-effector positions alone, thesis 4.2.2, (4.30).

    (4.30): delta = |p_c,x - p_R,x| - L/2 with p_c,x = (p_R,x + p_L,x)/2, for two
    end-effectors holding an object of length L along x. Written with each arm's
    grasp normal d_i (end-effector -> object, unit) and the centre p_c = mean p_i,
    the compression seen by arm i is c = L/2 - (p_c - p_i) . d_i, which for the
    two facing arms of 4.2.2 is -delta of (4.30) (the same for both arms). The
    returned f_i = k max(c, 0) d_i is the force the end-effector exerts ON the
    object (the plant's convention, (3.4)); a released contact gives zero.
    """
    names = list(positions)
    p = {a: np.asarray(positions[a], dtype=float) for a in names}
    centre = np.mean([p[a] for a in names], axis=0)
    out = {}
    for a in names:
        d = np.asarray(normals[a], dtype=float)
        d = d / np.linalg.norm(d)
        compression = 0.5 * length_m - float((centre - p[a]) @ d)
        out[a] = stiffness * max(compression, 0.0) * d
    return out


def object_length_from_poses(positions: dict, normals: dict, squeeze_N: float, stiffness: float) -> float:
    """L of (4.30) such that the initial poses squeeze the object with ``squeeze_N``."""
    names = list(positions)
    centre = np.mean([np.asarray(positions[a], float) for a in names], axis=0)
    a = names[0]
    d = np.asarray(normals[a], float) / np.linalg.norm(normals[a])
    half = float((centre - np.asarray(positions[a], float)) @ d)
    return 2.0 * (half + squeeze_N / stiffness)


class BridgeModel:
    """What the node computes from the readings (ROS-free): end-effector positions and forces."""

    def __init__(self, sc: TransportScenario, cfg: BridgeConfig) -> None:
        if sc.kind != 'transport':
            raise ScenarioError('the hardware bridge drives transport scenarios (arms: [...])')
        self.cfg = cfg
        self.arms = {}
        self.normals = {}
        self.q0 = {}
        for spec in sc.arms:
            arm = load_arm(spec.robot).placed(spec.base_xyz, spec.base_rpy, name=spec.name)
            self.arms[spec.name] = arm
            d = np.asarray(spec.grasp_normal, dtype=float)
            self.normals[spec.name] = d / np.linalg.norm(d)
            self.q0[spec.name] = np.asarray(spec.q0, dtype=float)
        self.stiffness = cfg.force_stiffness if cfg.force_stiffness is not None else sc.object.stiffness
        if cfg.force_length_m is not None:
            self.length = cfg.force_length_m
        else:
            squeeze = sc.object.initial_squeeze_N
            if isinstance(squeeze, tuple):
                if any(v != squeeze[0] for v in squeeze):
                    raise ScenarioError('object.initial_squeeze_N: the (4.30) force model needs one squeeze '
                                        f'for both arms, got {list(squeeze)}')
                squeeze = squeeze[0]
            p0 = {a: arm.ee_position(self.q0[a]) for a, arm in self.arms.items()}
            self.length = object_length_from_poses(p0, self.normals, float(squeeze), self.stiffness)
        self.rng = np.random.default_rng(sc.seed)

    def ee_positions(self, q: dict) -> dict:
        return {a: self.arms[a].ee_position(q[a]) for a in self.arms}

    def forces(self, positions: dict, service_forces: dict | None = None) -> dict:
        if self.cfg.force_source == 'service':
            out = {a: np.asarray(service_forces[a], dtype=float) for a in self.arms}
        else:
            out = deformation_forces(positions, self.normals, self.length, self.stiffness)   # (4.30)
        if self.cfg.force_noise_std_N > 0:
            out = {a: f + self.rng.normal(0.0, self.cfg.force_noise_std_N, 3) for a, f in out.items()}
        return out
