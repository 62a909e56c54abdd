"""What the slave side reflects to the master, and which arms it has (ROS-free)."""

from __future__ import annotations

import numpy as np

from coop_teleop_description.scenario import ScenarioError


def slave_arms(scenario: dict) -> list[tuple[str, int]]:
    """(arm name, number of joints) of every slave arm in the scenario."""
    if scenario['kind'] == 'onedof':
        return [('slave', 1)]
    from coop_teleop_description import load_arm
    arms = scenario.get('arms')
    if not isinstance(arms, list) or not arms:
        raise ScenarioError('a transport scenario needs a non-empty list "arms"')
    out = []
    for i, spec in enumerate(arms):
        if not isinstance(spec, dict) or 'name' not in spec or 'robot' not in spec:
            raise ScenarioError(f'arms[{i}] needs at least "name" and "robot"')
        out.append((str(spec['name']), load_arm(spec['robot']).n))
    names = [a for a, _ in out]
    if len(set(names)) != len(names):
        raise ScenarioError(f'arm names must be unique, got {names}')
    return out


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
    def from_scenario(cls, scenario: dict) -> 'ForceReflection':
        if scenario['kind'] == 'onedof':
            return cls()
        normals = {}
        for spec in scenario['arms']:
            d = np.asarray(spec.get('grasp_normal', [1.0, 0.0, 0.0]), dtype=float)
            norm = np.linalg.norm(d)
            if d.shape != (3,) or not norm > 0:
                raise ScenarioError(f'arms[{spec["name"]}].grasp_normal must be a non-zero 3-vector')
            normals[spec['name']] = d / norm
        scale = float((scenario.get('operator') or {}).get('force_scale', 1.0))
        return cls(normals, scale)

    def force(self, forces: dict[str, np.ndarray]) -> np.ndarray:
        if self.normals is None:
            return np.asarray(forces['slave'], dtype=float)
        squeeze = np.mean([float(forces[a] @ d) for a, d in self.normals.items()])
        return np.array([self.force_scale * squeeze, 0.0, 0.0])
