"""What the slave side reflects to the master, and which arms it has (ROS-free)."""

from __future__ import annotations

import numpy as np

from coop_teleop_description.scenario_model import Scenario


def slave_arms(sc: Scenario) -> list[tuple[str, int]]:
    """(arm name, number of joints) of every slave arm in the scenario."""
    if sc.kind == 'onedof':
        return [('slave', 1)]
    from coop_teleop_description import load_arm
    return [(spec.name, load_arm(spec.robot).n) for spec in sc.arms]


class ForceReflection:
    """f_e sent to the master.

    1-DOF (4.19a): the slave's measured wall force. Cooperative transport
    (2.2.1, (2.6)): the grasp force the arms actually apply, i.e. the mean over
    the arms of the squeeze component f_i . d_i, reported on the x axis as a
    magnitude the master applies along its virtual-plane normal, scaled by
    ``force_scale`` (slave -> master force scaling).
    """

    def __init__(self, normals: dict[str, np.ndarray] | None = None, force_scale: float = 1.0) -> None:
        self.normals = normals
        self.force_scale = float(force_scale)

    @classmethod
    def from_scenario(cls, sc: Scenario) -> 'ForceReflection':
        if sc.kind == 'onedof':
            return cls()
        normals = {}
        for spec in sc.arms:
            d = np.asarray(spec.grasp_normal, dtype=float)
            normals[spec.name] = d / np.linalg.norm(d)
        return cls(normals, sc.operator.force_scale)

    def force(self, forces: dict[str, np.ndarray]) -> np.ndarray:
        if self.normals is None:
            return np.asarray(forces['slave'], dtype=float)
        # np.mean's own sum and division, without its dispatch
        squeeze = float(np.add.reduce(np.array([float(forces[a] @ d) for a, d in self.normals.items()]))) \
            / len(self.normals)
        return np.array([self.force_scale * squeeze, 0.0, 0.0])
