"""ROS-free closed-loop harness for the slave controllers (thesis Theorems 2 and 4 + cascade).

n arms with their TRUE parameters grasp the deformable object of (3.1)-(3.7)
(linear-spring contacts, :class:`coop_teleop_sim.object_model.GraspObject`); one
:class:`coop_teleop_slave.cooperative.CooperativeArmController` per arm starts from a
nominal model that is wrong by ``controller.nominal_error`` (10 % high in 4.1.4).

Integration (fixed step ``dt_s``, inputs held over a step, controllers sampled at the
start of each step):

* ``controller.mode: velocity`` (Table 3.1, u = q̇ imposed, (3.10)): the joints are
  integrated directly, q⁺ = q + dt u (exact for a velocity held over the step), and the
  object by semi-implicit Euler (``GraspObject.step``), forces from the start of the step;
* ``controller.mode: torque`` (Table 3.2 + cascade): :class:`coop_teleop_sim.rigid_plant.
  RigidArmsPlant` (Pinocchio ABA, semi-implicit Euler for arms and object).

Storage functions evaluated at every sample (with ṗ̃_o = ṗ_o - ṗ_o^d as in the proofs):

    V_k = ½ m_o |ṗ̃_o|² + Σ_i [ Δ_i + ½ f̃_fᵀ λ_l f̃_f + ½ b̃ᵀ Γ_k⁻¹ b̃ ]        (3.27), λ_l = K_v/λ_k
    V_d = Σ_i [ ½ σᵀ M(q) σ + ½ ãᵀ Γ_d⁻¹ ã + ½ b̃ᵀ Γ_k⁻¹ b̃ ]                 (3.44)
    Δ_i = P(δ_i) - P(δ_i^d) - f_i^dᵀ (δ_i - δ_i^d),  δ_i^d = K_i⁻¹ f_i^d

(V_k is the theorem's function only for constant f^d, i.e. zero or constant desired
velocity; V_d needs w2 = 0 and the (3.42) law.)  Both theorems also assume that the
estimated Jacobian Ĵ(q; b̂) keeps full rank (Ĵ† of (3.16)/(3.47) exists): its smallest
singular value is logged at every logged sample (``jacobian_sigma_min``, its minimum per arm
in the summary).  Near Ĵ's singular set u = Ĵ†v grows without bound and the sampled V_k can
rise at any step.  "Non-increasing within tolerance" is
reported as the largest single-step increase and the sum of all increases, both
relative to V(0); ``checks.storage_rel_tol`` bounds the sum.

Scenario: ``kind: harness`` (``scenario_model.HarnessScenario``: every key with its unit,
default and bounds, listed in docs/scenario-reference.md), e.g.
config/scenarios/harness_dynamic.yaml; ``desired.velocity`` is zero, constant (``value``)
or the circle ṗ_o^d = (2π r/T)[-sin(2πt/T), cos(2πt/T)] (4.1.4: r = 0.1, T = 32) on
``axes``; ``desired.grasp_force_N`` is f_g of (3.21); ``checks`` are pass/fail thresholds
on the summary (the storage that must not increase, and maxima over the final window).

Transport scenario files (``kind: transport``, the node graph's files, e.g.
config/scenarios/transport_base.yaml, ``extends`` merged) are read too, so the graph and
the harness run the same scenario (:func:`transport_to_harness`): the graph-only sections
``channel``, ``tanks``, ``security``, ``faults``, ``hardware``, ``recording``, ``metrics`` are
ignored (listed in the summary's ``ignored_sections``); the desired object velocity is the
4.1.4 circle ṗ_o^d = speed [-sin(ωt), cos(ωt)] (``master.operator.speed``/``omega``,
default 0.1π/16 and π/16) × ``operator.velocity_scale``; the desired grasp force is
``master.operator.grasp_force_N`` × ``operator.grasp_scale`` (clipped to
``controller.max_grasp_force_N``), held from t = 0 (no delay, no master dynamics, no
``grasp_ramp_s``); the controller's regressor Y uses the NOMINAL geometry, as in the graph;
``plant.engine`` is recorded but the torque-mode plant is always RigidArmsPlant; gravity
defaults to (0, 0, -9.81) as in the graph.

Every summary has ``metrics`` with the names of the graph's summary
(``analysis.transport_metrics``), computed at every step: ``object_velocity_error_rms``
{first_5s, last_20s} (RMS of |ṗ_o - ṗ_o^d| on the task axes of the first arm),
``grasp_force_error_rms`` {first_5s, last_20s} (RMS of the worst arm's |f̃|, f̃ = measured
(noisy) force - f^d on the task axes, as the controller sees it), ``prediction_error_max``
{first_5s, last_20s} (max over arms of |ε|), ``min_contact_deformation_m`` (min over time
and arms of δ_i·d_i) and ``contact_released``.  Windows: t <= 5 s, t >= T - 20 s.

``run_harness(scenario, out_dir=None)`` returns the summary dict (and writes
``summary.json`` and ``timeseries.npz`` into ``out_dir`` when given).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
from pydantic import BaseModel

from coop_teleop_description import load_arm
from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_description.scenario_model import HarnessScenario, TransportScenario, validate_scenario

__all__ = ['run_harness', 'load_harness_scenario', 'transport_to_harness', 'desired_velocity', 'HarnessError']


class HarnessError(ValueError):
    """A harness scenario that cannot be used; the message says where and why."""


# the sections of the node graph's transport files that the harness does not model
_TRANSPORT_IGNORED = ('channel', 'tanks', 'security', 'faults', 'hardware', 'recording', 'metrics')


def transport_to_harness(sc: TransportScenario) -> tuple[HarnessScenario, dict]:
    """A typed ``kind: transport`` scenario as a harness scenario, and what was left out of it."""
    hand, op, ctl = sc.master.operator, sc.operator, sc.controller
    grasp = min(op.grasp_scale * hand.grasp_force_N, ctl.max_grasp_force_N)
    if hand.speed * op.velocity_scale > 0:
        velocity = {'type': 'circle', 'radius': op.velocity_scale * hand.speed / hand.omega,
                    'period': 2 * math.pi / hand.omega, 'axes': [0, 1]}
    else:
        velocity = {'type': 'zero'}
    sq = sc.object.initial_squeeze_N
    if isinstance(sq, tuple):
        if any(v != sq[0] for v in sq):
            raise HarnessError(f'object.initial_squeeze_N: the harness needs one squeeze for all arms, got {list(sq)}')
        sq = sq[0]
    obj = sc.object.model_dump(exclude={'half_extents'})     # collision geometry of the graph's plant
    harness = {
        'scenario': sc.scenario, 'kind': 'harness', 'description': sc.description,
        'duration_s': sc.duration_s, 'dt_s': sc.dt_s, 'seed': sc.seed, 'log_every': sc.log_every,
        'plant': {'gravity': sc.plant.gravity, 'force_noise_std': sc.plant.force_noise_std},
        'object': obj | {'initial_squeeze_N': sq},
        'arms': [a.model_dump() for a in sc.arms],
        'controller': {'mode': ctl.mode, 'gains': ctl.gains, 'nominal_error': ctl.nominal_error,
                       'regressor_geometry': 'nominal'},          # the graph never reads true parameters
        'desired': {'velocity': velocity, 'grasp_force_N': grasp},
    }
    given = sc.model_fields_set
    transport = {'plant_engine_requested': sc.plant.engine,
                 'ignored_sections': sorted(k for k in _TRANSPORT_IGNORED if k in given)}
    return HarnessScenario.model_validate(harness), transport


def _typed(scenario) -> tuple[HarnessScenario, dict | None, str]:
    """The typed harness scenario of a path, a name, a typed scenario or a mapping (a harness
    case written in code, or :func:`load_harness_scenario`'s result: validated here, once)."""
    try:
        if isinstance(scenario, BaseModel):
            sc, source = scenario, scenario.source or '<scenario>'
        elif isinstance(scenario, dict):
            sc = validate_scenario(scenario)
            source = str(scenario.get('_source', scenario.get('scenario', '<dict>')))
        else:
            sc = load_scenario(scenario)            # merges ``extends`` parents, validates every key
            source = sc.source
        if sc.kind == 'transport':
            h, transport = transport_to_harness(sc)
            return h, transport | {'source': source}, source
    except ScenarioError as e:
        raise HarnessError(str(e)) from None
    if sc.kind != 'harness':
        raise HarnessError(f'kind: expected harness or transport, got {sc.kind!r}')
    transport = scenario.get('_transport') if isinstance(scenario, dict) else None    # already converted
    return sc, transport, source


def load_harness_scenario(scenario) -> dict:
    """Read (path / name under config/scenarios / mapping / typed scenario), check every key
    (``scenario_model.HarnessScenario``), and return the mapping the harness runs, defaults filled."""
    sc, transport, _ = _typed(scenario)
    data = sc.model_dump(exclude={'arms', 'desired', 'checks', 'plant', 'object'})
    data['plant'] = {'gravity': np.array(sc.plant.gravity), 'force_noise_std': sc.plant.force_noise_std}
    data['object'] = sc.object.model_dump(exclude_none=True) | {'position': np.array(sc.object.position)}
    arms = []
    for i, a in enumerate(sc.arms):
        spec = a.model_dump(exclude_none=True)
        spec.setdefault('name', f'arm{i}')
        d = np.array(a.grasp_normal)
        spec.update(base_xyz=np.array(a.base_xyz), base_rpy=np.array(a.base_rpy), grasp_normal=d / np.linalg.norm(d))
        if a.contact_offset is not None:
            spec['contact_offset'] = np.array(a.contact_offset)
        arms.append(spec)
    names = [a['name'] for a in arms]
    if len(set(names)) != len(names):
        raise HarnessError(f'arm names must be distinct, got {names}')
    data['arms'] = arms
    ctl = data['controller']
    ctl['regressor_geometry'] = 'true' if ctl['regressor_geometry'] in (True, 'true') else 'nominal'
    vel = sc.desired.velocity
    velocity = {'type': vel.type}
    if vel.type == 'constant':
        velocity['value'] = np.array(vel.value)
    if vel.type == 'circle':
        velocity.update(radius=vel.radius, period=vel.period, axes=list(vel.axes))
    data['desired'] = {'velocity': velocity, 'grasp_force_N': sc.desired.grasp_force_N}
    data['checks'] = sc.checks.model_dump(exclude_none=True)
    if transport is not None:
        data['_transport'] = transport
    return data


def desired_velocity(spec: dict, t: float):
    """(ṗ_o^d, p̈_o^d) at time t for a desired.velocity mapping."""
    typ = spec['type']
    if typ == 'zero':
        return np.zeros(3), np.zeros(3)
    if typ == 'constant':
        return np.array(spec['value'], float), np.zeros(3)
    w = 2 * math.pi / spec['period']
    A = spec['radius'] * w
    v, a = np.zeros(3), np.zeros(3)
    i, j = spec['axes']
    v[i], v[j] = -A * math.sin(w * t), A * math.cos(w * t)
    a[i], a[j] = -A * w * math.cos(w * t), -A * w * math.sin(w * t)
    return v, a


# ---------------------------------------------------------------------------- set-up
def _ik(kin, p_target, q_guess, iters=100):
    q = np.array(q_guess, dtype=float)
    for _ in range(iters):
        err = p_target[list(kin.axes)] - kin.position(q)
        if np.linalg.norm(err) < 1e-13:
            break
        J = kin.jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(kin.m), err)
    if np.linalg.norm(p_target[list(kin.axes)] - kin.position(q)) > 1e-9:
        raise HarnessError(f'IK did not reach {p_target.tolist()} from {list(q_guess)}')
    return q


def _build(scn):
    from coop_teleop_sim.object_model import GraspObject
    from coop_teleop_slave.cooperative import CooperativeArmController
    from coop_teleop_slave.dynamics import ArmDynamics, dynamic_parameters
    from coop_teleop_slave.kinematics import ArmKinematics

    ctl = scn['controller']
    mode = ctl['mode']
    gravity = scn['plant']['gravity']
    ek, ed = 1.0 + ctl['nominal_error']['kinematic'], 1.0 + ctl['nominal_error']['dynamic']
    arms, kins, q0s, ctls, a_true, b_true, dyns = [], [], [], [], [], [], []
    for i, spec in enumerate(scn['arms']):
        w = f'arms[{i}]'
        try:
            arm = load_arm(spec['robot']).placed(spec['base_xyz'], spec['base_rpy'], name=spec['name'])
        except ValueError as e:
            raise HarnessError(f'{w}.robot: {e}') from None
        axes = spec.get('task_axes')
        kin = ArmKinematics(arm, axes)
        guess = spec.get('q0', spec.get('q_guess', np.zeros(arm.n)))
        if len(guess) != arm.n:
            raise HarnessError(f'{w}.{"q0" if "q0" in spec else "q_guess"}: expected {arm.n} numbers '
                               f'(the joints of {spec["robot"]}), got {len(guess)}')
        q0 = np.asarray(guess, dtype=float) if 'q0' in spec else _ik(kin, np.asarray(spec['p0'], float),
                                                                     np.asarray(guess, dtype=float))
        b = arm.kinematic_parameters()
        nominal = arm.scaled(ek, 1.0)
        kw = dict(b_hat0=ek * b)
        if mode == 'torque':
            a = dynamic_parameters(arm)
            kw['a_hat0'] = ed * a
            kw['regressor_arm'] = arm if ctl['regressor_geometry'] == 'true' else nominal
            dyns.append(ArmDynamics(arm, gravity=gravity))
            a_true.append(a)
        try:
            c = CooperativeArmController(nominal, ctl['gains'], mode=mode, dt=scn['dt_s'], task_axes=axes,
                                         gravity=gravity, **kw)
        except ValueError as e:
            raise HarnessError(f'controller for {w}: {e}') from None
        c.reset(q0)
        arms.append(arm)
        kins.append(ArmKinematics(arm))   # true 3-D kinematics (plant side of the velocity mode)
        q0s.append(q0)
        ctls.append(c)
        b_true.append(b)
    p_ee = np.array([k.position(q) for k, q in zip(kins, q0s)])
    normals = np.array([s['grasp_normal'] for s in scn['arms']])
    o = scn['object']
    kt = o.get('tangential_stiffness')
    if all('contact_offset' in s for s in scn['arms']):
        obj = GraspObject(o['mass'], o['stiffness'], [s['contact_offset'] for s in scn['arms']], normals,
                          o['position'], tangential_stiffness=kt)
    elif any('contact_offset' in s for s in scn['arms']):
        raise HarnessError('give contact_offset for every arm or for none')
    else:
        obj = GraspObject.grasping(p_ee, normals, o['mass'], o['stiffness'], squeeze=o['initial_squeeze_N'] / o['stiffness'],
                                   position=o['position'], tangential_stiffness=kt)
    return dict(arms=arms, kins=kins, q0=q0s, ctls=ctls, a_true=a_true, b_true=b_true, dyns=dyns, obj=obj,
                normals=normals)


# ---------------------------------------------------------------------------- run
def _storage_report(V):
    V = np.asarray(V)
    inc = np.diff(V)
    pos = inc[inc > 0]
    V0 = float(V[0]) if V[0] > 0 else 1.0
    return {'V0': float(V[0]), 'V_end': float(V[-1]), 'V_min': float(V.min()),
            'max_step_increase': float(inc.max()) if inc.size else 0.0,
            'max_step_increase_rel': float(inc.max() / V0) if inc.size else 0.0,
            'sum_increases_rel': float(pos.sum() / V0) if pos.size else 0.0,
            'n_increasing_steps': int(pos.size)}


def _metrics(t, verr, ferr, eps, deform, released, first_s=5.0, last_s=20.0) -> dict:
    """The graph's transport metrics (names of ``analysis.transport_metrics``) from per-step series."""
    first, last = t <= t[0] + first_s, t >= t[-1] - last_s     # clipped to the run when it is shorter

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))

    min_def = float(deform.min())
    return {
        'object_velocity_error_rms': {'first_5s': rms(verr[first]), 'last_20s': rms(verr[last])},
        'grasp_force_error_rms': {'first_5s': rms(ferr[first]), 'last_20s': rms(ferr[last])},
        'prediction_error_max': {'first_5s': float(eps[first].max()), 'last_20s': float(eps[last].max())},
        'min_contact_deformation_m': min_def,
        'contact_released': bool(released) or min_def <= 0.0,
    }


def _sense(plant, q, kins, obj, rng, noise):
    """One sample of the plant: (q, q̇, p_ee, f_true, f_meas, p_o, v_o, released) at the step's start."""
    if plant is not None:
        st = plant.state
        return (st.q, st.dq, np.array(st.p_ee), np.array(st.f_true), [np.asarray(x) for x in st.f_meas],
                st.p_o, st.v_o, any(st.released))
    p_ee = np.array([kn.position(qi) for kn, qi in zip(kins, q)])
    f_true = obj.contact_forces(p_ee)
    f_meas = [fi + rng.normal(0.0, noise, 3) if noise > 0 else fi.copy() for fi in f_true]
    return q, [None] * len(q), p_ee, f_true, f_meas, obj.position, obj.velocity, bool(obj.released.any())


_LOG_KEYS = ('t', 'f_tilde', 'f_tilde_f', 'delta_tilde', 'eps', 'sigma', 'vel_err', 'p_o', 'b_err', 'a_err', 'f_meas',
             'jacobian_sigma_min')


class _Trace:
    """What a harness run keeps: the storage functions and metric series at every step, the rest
    every ``log_every``-th step."""

    def __init__(self, B, ctls, steps: int, torque: bool) -> None:
        self.B, self.ctls, self.torque = B, ctls, torque
        self.K_inv = np.linalg.inv(B['obj'].K)           # (n, 3, 3) contact compliances
        self.m_axes = list(ctls[0].task_axes)            # the graph's metrics use the first arm's task axes
        self.log = {k: [] for k in _LOG_KEYS}
        self.Vk, self.Vd, self.V1 = [], [], []
        self.m_verr, self.m_ferr, self.m_eps = np.empty(steps + 1), np.empty(steps + 1), np.empty(steps + 1)
        self.m_def = np.empty((steps + 1, len(ctls)))

    def storage(self, k, qs, p_ee, v_o, vd, fd, outs, pst):
        """V_k (3.27), V_1 (V_k without the kinematic estimates) and, in torque mode, V_d (3.44) at t_k."""
        B, obj = self.B, self.B['obj']
        delta = p_ee - obj.contact_points()
        delta_d = np.einsum('nij,nj->ni', self.K_inv, fd)
        P = obj.potentials(p_ee)
        P_d = 0.5 * np.einsum('ni,ni->n', delta_d, fd)
        Delta = P - P_d - np.einsum('ni,ni->n', fd, delta - delta_d)
        ve = v_o - vd
        self.m_verr[k] = np.linalg.norm(ve[self.m_axes])
        self.m_ferr[k] = max(float(np.linalg.norm(o.f_tilde)) for o in outs)      # f̃ from the measured force
        self.m_eps[k] = max(float(np.linalg.norm(o.eps)) for o in outs)
        self.m_def[k] = np.einsum('ni,ni->n', delta, B['normals'])                 # δ_i · d_i
        filt = sum(o.filter_storage for o in outs)
        kin_par = sum(s['kinematic'] for s in pst)
        self.Vk.append(0.5 * obj.mass * ve @ ve + Delta.sum() + filt + kin_par)
        self.V1.append(0.5 * obj.mass * ve @ ve + Delta.sum() + filt)
        if self.torque:
            kinetic = sum(0.5 * o.sigma @ B['dyns'][i].mass_matrix(qs[i]) @ o.sigma for i, o in enumerate(outs))
            self.Vd.append(kinetic + sum(s['dynamic'] for s in pst) + kin_par)
        return delta, delta_d, ve

    def sample(self, t, qs, f_true, f_meas, fd, outs, delta, delta_d, ve, p_o):
        B, ctls, log = self.B, self.ctls, self.log
        log['t'].append(t)
        # Theorems 2 and 4 assume Ĵ(q; b̂) keeps full rank, so that Ĵ† of (3.16)/(3.47) exists
        log['jacobian_sigma_min'].append([float(np.linalg.svd(c.kin.terms(q).jacobian(o.b_hat), compute_uv=False)[-1])
                                          for c, q, o in zip(ctls, qs, outs)])
        log['f_tilde'].append([(f_true[i] - fd[i])[list(c.task_axes)].tolist() + [0.0] * (3 - c.m)
                               for i, c in enumerate(ctls)])
        log['f_meas'].append([np.asarray(f).tolist() for f in f_meas])
        log['f_tilde_f'].append([o.f_tilde_f.tolist() + [0.0] * (3 - len(o.f_tilde_f)) for o in outs])
        log['delta_tilde'].append((delta - delta_d).tolist())
        log['eps'].append([np.linalg.norm(o.eps) for o in outs])
        log['sigma'].append([np.linalg.norm(o.sigma) if o.sigma is not None else 0.0 for o in outs])
        log['vel_err'].append(ve.tolist())
        log['p_o'].append(np.asarray(p_o).tolist())
        log['b_err'].append([float(np.linalg.norm(o.b_hat - b) / max(np.linalg.norm(b), 1e-12))
                             for o, b in zip(outs, B['b_true'])])
        log['a_err'].append([float(np.linalg.norm(o.a_hat - a) / np.linalg.norm(a)) if o.a_hat is not None else 0.0
                             for o, a in zip(outs, B['a_true'] or [None] * len(ctls))])

    def arrays(self) -> dict:
        return {k: np.asarray(v, dtype=float) for k, v in self.log.items()}


def _simulate(scn, B) -> tuple[_Trace, bool]:
    """The closed loop of the module docstring, step by step; returns the trace and whether a contact released."""
    from coop_teleop_slave.cooperative import desired_contact_forces

    arms, kins, ctls, obj = B['arms'], B['kins'], B['ctls'], B['obj']
    dt, steps = scn['dt_s'], int(round(scn['duration_s'] / scn['dt_s']))
    gravity, noise = scn['plant']['gravity'], scn['plant']['force_noise_std']
    torque = scn['controller']['mode'] == 'torque'
    vel_spec, f_grasp = scn['desired']['velocity'], scn['desired']['grasp_force_N']
    rng = np.random.default_rng(scn['seed'])
    plant = None
    if torque:
        from coop_teleop_sim.rigid_plant import RigidArmsPlant
        plant = RigidArmsPlant(arms, obj, dt, gravity=gravity, force_noise_std=noise, seed=scn['seed'])
        plant.reset(B['q0'])
    q = [x.copy() for x in B['q0']]
    trace = _Trace(B, ctls, steps, torque)
    released_any = False
    fd = None
    for k in range(steps + 1):
        t = k * dt
        vd, ad = desired_velocity(vel_spec, t)
        if fd is None or vel_spec['type'] == 'circle':     # f^d is constant unless p̈_o^d varies
            fd = desired_contact_forces(B['normals'], f_grasp, obj.mass, ad, gravity)
        qs, dqs, p_ee, f_true, f_meas, p_o, v_o, released = _sense(plant, q, kins, obj, rng, noise)
        released_any |= released
        pst = [c.parameter_storage(b_true=b, a_true=(B['a_true'][i] if torque else None))
               for i, (c, b) in enumerate(zip(ctls, B['b_true']))]
        outs = []
        for i, c in enumerate(ctls):
            try:
                outs.append(c.step(qs[i], dqs[i], p_ee[i], f_meas[i], vd, fd[i], pddot_o_d=ad))
            except ValueError as e:
                raise HarnessError(f't = {t:.4f} s, arm {arms[i].name}: controller step failed: {e}') from None
        delta, delta_d, ve = trace.storage(k, qs, p_ee, v_o, vd, fd, outs, pst)
        if k % scn['log_every'] == 0 or k == steps:
            trace.sample(t, qs, f_true, f_meas, fd, outs, delta, delta_d, ve, p_o)
        if k == steps:
            break
        if plant is not None:
            plant.step([o.tau for o in outs])
        else:
            obj.step(dt, f_true, gravity)
            q = [qi + dt * o.qdot_ref for qi, o in zip(q, outs)]
    return trace, released_any


def _final_and_half(scn, arr) -> tuple[dict, dict]:
    """Maxima over the final window and RMS over the second half of the logged series."""
    t_arr = arr['t']
    win = t_arr >= t_arr[-1] - scn['checks']['final_window_s']
    half = t_arr >= t_arr[-1] / 2

    def norms(name):
        x = arr[name]
        return np.linalg.norm(x, axis=-1) if x.ndim == 3 or name == 'vel_err' else x

    def final_max(name):
        return float(np.abs(norms(name)[win]).max())

    def rms_half(name):
        return float(np.sqrt(np.mean(norms(name)[half] ** 2)))

    final = {'window_s': scn['checks']['final_window_s'],
             'f_tilde_max': final_max('f_tilde'), 'delta_tilde_max': final_max('delta_tilde'),
             'eps_max': float(arr['eps'][win].max()), 'sigma_max': float(arr['sigma'][win].max()),
             'velocity_error_max': final_max('vel_err'),
             'b_rel_error': arr['b_err'][-1].tolist(), 'a_rel_error': arr['a_err'][-1].tolist()}
    second_half = {'f_tilde': rms_half('f_tilde'), 'delta_tilde': rms_half('delta_tilde'),
                   'velocity_error': rms_half('vel_err'), 'eps': rms_half('eps'), 'sigma': rms_half('sigma')}
    return final, second_half


def _checks(ch: dict, summary: dict) -> dict:
    """The scenario's pass/fail checks on the summary."""
    results = {}
    if ch['storage'] != 'none':
        rep = summary['storage'][ch['storage']]
        results['storage_non_increasing'] = {'value': rep['sum_increases_rel'], 'limit': ch['storage_rel_tol'],
                                             'pass': rep['sum_increases_rel'] <= ch['storage_rel_tol']}
    for key in ('f_tilde_max', 'delta_tilde_max', 'eps_max', 'velocity_error_max', 'sigma_max'):
        if key in ch:
            val = summary['final'][key]
            results[key] = {'value': val, 'limit': ch[key], 'pass': val <= ch[key]}
    results['contact_kept'] = {'value': summary['contact_released'], 'pass': not summary['contact_released']}
    return results


def _plain(d: dict) -> dict:
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def run_harness(scenario, out_dir=None) -> dict:
    """Run one harness scenario (path, name under config/scenarios, or dict); return the summary dict.

    With ``out_dir`` also writes ``summary.json`` and ``timeseries.npz`` (every ``log_every``-th
    sample: t, f_tilde, delta_tilde, eps, sigma, velocity error, V_k, V_d, b_hat, a_hat errors, and the
    smallest singular value of the estimated Jacobian Ĵ(q; b̂) of each arm).
    """
    scn = load_harness_scenario(scenario)
    wall0 = time.perf_counter()
    B = _build(scn)
    trace, released_any = _simulate(scn, B)
    wall = time.perf_counter() - wall0
    arms, ctls = B['arms'], B['ctls']
    mode, dt = scn['controller']['mode'], scn['dt_s']
    steps = int(round(scn['duration_s'] / dt))
    arr = trace.arrays()
    final, second_half = _final_and_half(scn, arr)
    summary = {
        'scenario': scn['scenario'], 'mode': mode, 'n_arms': len(arms),
        'arms': [a.name for a in arms], 'robots': [s['robot'] for s in scn['arms']],
        'duration_s': scn['duration_s'], 'dt_s': dt, 'steps': steps,
        'integration': ('joints: q+ = q + dt u (exact for held u); object: semi-implicit Euler'
                        if mode == 'velocity' else 'RigidArmsPlant: Pinocchio ABA, semi-implicit Euler (arms and object)'),
        'force_noise_std': scn['plant']['force_noise_std'], 'nominal_error': scn['controller']['nominal_error'],
        'regressor_geometry': scn['controller']['regressor_geometry'] if mode == 'torque' else None,
        'gains': _plain(vars(ctls[0].gains)),
        'desired_velocity': _plain(scn['desired']['velocity']),
        'grasp_force_N': scn['desired']['grasp_force_N'],
        'initial': {'f_tilde_norm': np.linalg.norm(arr['f_tilde'][0], axis=-1).tolist(),
                    'b_rel_error': arr['b_err'][0].tolist(), 'a_rel_error': arr['a_err'][0].tolist()},
        'final': final,                     # max over the final window
        'second_half_rms': second_half,
        'storage': {'V_k': _storage_report(trace.Vk), 'V_1': _storage_report(trace.V1)},
        'contact_released': bool(released_any),
        'jacobian_sigma_min': arr['jacobian_sigma_min'].min(axis=0).tolist(),      # over the logged samples
        'metrics': _metrics(dt * np.arange(steps + 1), trace.m_verr, trace.m_ferr, trace.m_eps, trace.m_def,
                            released_any),
        'wall_time_s': wall, 'us_per_step': wall / max(steps, 1) * 1e6,
    }
    if '_transport' in scn:
        tr = scn['_transport']
        summary.update({'source_kind': 'transport', 'source': tr['source'],
                        'plant_engine': 'rigid (RigidArmsPlant)' if mode == 'torque' else 'kinematic (q+ = q + dt u)',
                        'plant_engine_requested': tr['plant_engine_requested'],
                        'ignored_sections': tr['ignored_sections']})
    if mode == 'torque':
        summary['storage']['V_d'] = _storage_report(trace.Vd)
    summary['checks'] = _checks(scn['checks'], summary)
    summary['passed'] = all(r['pass'] for r in summary['checks'].values())
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'summary.json').write_text(json.dumps(summary, indent=2))
        np.savez_compressed(out / 'timeseries.npz', V_k=np.asarray(trace.Vk), V_d=np.asarray(trace.Vd),
                            V_1=np.asarray(trace.V1), dt=dt, log_every=scn['log_every'], **arr)
    return summary
