"""Arms placed around one object: the ``arm_ring`` section of a transport scenario (ROS-free).

The planar transport of thesis 4.1.4 has two planar 3R arms facing each other
across the object (``config/scenarios/transport_base.yaml``).  ``arm_ring``
generalises that to N arms spaced evenly around the object, so the 3- and
4-arm scenarios, the scaling benchmark and the tests all use one generator
(``--set arm_ring.n=8`` makes an 8-arm scenario from the same file).

Geometry (planar arms whose joints all turn about the base z axis, the DH
rows having α = d = θ = 0, e.g. ``planar3``).  Arm i sits on the ray
u_i = (cos θ_i, sin θ_i, 0), θ_i = θ_0 + 2π i / N, from the object centre p_o:

    p_i(0) = p_o + r_c u_i,    d_i = -u_i (grasp normal, into the object),
    base_i = p_i(0) + ℓ u_i    (ℓ = ``base_distance_m``, default a_n + 0.45 m),

with the last link along -u_i (pointing at the object centre) and the
first two links solving the planar IK of the wrist, elbow clockwise of the
ray (looking out from the object) for arm 0; ``elbows: alternate`` (default) mirrors every other arm (so the
ring is mirror-symmetric for even N; ``same`` gives every arm the same elbow).
For planar3 the wrist is 0.45 m from the base (the links reach 0.72 m), so
the ±0.2 m excursions of the 4.1.4 circle keep every arm away from its
stretched and folded singularities.

With the normals evenly spread, Σ_i d_i = 0 (N ≥ 2), so the squeeze f_g d_i
of (3.21) is self-equilibrated as it stands (desired_contact_forces then
returns f_g d_i exactly).

The keys, their defaults and bounds are those of ``scenario_model.ArmRing``.
``arm_ring`` and a non-empty ``arms`` are exclusive (a file extending
transport_base writes ``arms: []``).
"""

from __future__ import annotations

import math

import numpy as np

from .scenario import ScenarioError

__all__ = ['ring_arms', 'expand_arm_ring', 'planar_ring_q0']

WRIST_TO_BASE_M = 0.45          # default |wrist - base| [m]


def _planar_links(robot: str) -> list[float]:
    from .arm import load_arm
    try:
        arm = load_arm(robot)
    except ValueError as exc:
        raise ScenarioError(f'arm_ring.robot: {exc}') from None
    if arm.n != 3 or any(abs(j.alpha) > 1e-12 or abs(j.d) > 1e-12 or abs(j.theta) > 1e-12
                         or getattr(j, 'kind', 'revolute') != 'revolute' for j in arm.joints):
        raise ScenarioError(f'arm_ring.robot {robot!r} is not a planar 3R arm (alpha = d = theta = 0); '
                            'write the arms out in an "arms" list instead')
    return [float(j.a) for j in arm.joints]


def planar_ring_q0(links, base_distance: float, elbow: float = 1.0) -> list[float]:
    """q0 of a planar 3R arm (link lengths ``links``) at angle θ = 0 of the ring, in its base
    frame: end-effector at (-ℓ, 0), last link along -x; ``elbow`` ±1 picks the IK branch."""
    a1, a2, a3 = links
    w = a3 - base_distance                       # wrist x (y = 0), relative to the base
    c2 = (w * w - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    if not -1.0 < c2 < 1.0:
        raise ScenarioError(f'arm_ring.base_distance_m = {base_distance:.3f} m: the wrist '
                            f'({abs(w):.3f} m from the base) is out of reach of links {a1} and {a2}')
    q2 = -elbow * math.acos(c2)                  # elbow = +1: elbow at -y (clockwise of the ray)
    q1 = math.atan2(0.0, w) - math.atan2(a2 * math.sin(q2), a1 + a2 * math.cos(q2))
    q3 = math.pi - q1 - q2
    return [q1, q2, q3]


def ring_arms(n: int, object_position, **keys) -> list[dict]:
    """The ``arms`` list of N arms evenly around ``object_position`` (see the module doc); ``keys``
    are the other keys of ``arm_ring`` (scenario_model.ArmRing)."""
    from .scenario_model import ArmRing, validate_section
    ring = validate_section(ArmRing, {'n': n, **keys}, 'arm_ring')
    n, robot, elbows, task_axes = ring.n, ring.robot, ring.elbows, ring.task_axes
    r_c = ring.contact_radius_m
    theta0 = math.radians(ring.first_angle_deg)
    p_o = np.asarray(object_position, dtype=float).reshape(3)
    links = _planar_links(robot)
    ell = links[2] + WRIST_TO_BASE_M if ring.base_distance_m is None else ring.base_distance_m
    names = list(ring.names) if ring.names is not None else [f'arm{i}' for i in range(n)]
    if len(names) != n or len(set(names)) != n:
        raise ScenarioError(f'arm_ring.names: expected {n} distinct names, got {names!r}')
    arms = []
    for i in range(n):
        th = theta0 + 2.0 * math.pi * i / n
        u = np.array([math.cos(th), math.sin(th), 0.0])
        elbow = -1.0 if (elbows == 'alternate' and i % 2) else 1.0
        q = planar_ring_q0(links, ell, elbow)
        q[0] = math.remainder(q[0] + th, 2.0 * math.pi)   # the whole arm turned by θ about the vertical
        p_ee = p_o + r_c * u
        arms.append({'name': names[i], 'robot': robot,
                     'base_xyz': [round(float(x), 12) for x in p_ee + ell * u], 'base_rpy': [0.0, 0.0, 0.0],
                     'q0': [round(float(x), 12) for x in q],
                     'grasp_normal': [round(float(x), 15) for x in -u],
                     'task_axes': list(task_axes)})
    return arms


def expand_arm_ring(data: dict) -> dict:
    """Replace a scenario's ``arm_ring`` section by the ``arms`` list it stands for (in place)."""
    ring = data.pop('arm_ring', None)
    if ring is None:
        return data
    if not isinstance(ring, dict):
        raise ScenarioError(f'arm_ring: expected a mapping, got {ring!r}')
    if 'n' not in ring:
        raise ScenarioError('arm_ring.n: missing (required; the number of arms)')
    if data.get('arms'):
        raise ScenarioError('a scenario gives either "arms" or "arm_ring", not both '
                            '(write "arms: []" when extending a file that lists arms)')
    obj = data.get('object') or {}
    if 'position' not in obj:
        raise ScenarioError('arm_ring needs object.position (the centre of the ring)')
    kw = {k: v for k, v in ring.items() if k != 'n'}
    data['arms'] = ring_arms(ring['n'], obj['position'], **kw)
    return data
