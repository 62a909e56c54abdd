"""Modes as types: the torque law (Table 3.2 + cascade) and the position law (Table 3.1) as their
own classes over one model and one state, their shared adaptation-law selector, the typed requests
between the arm controllers and the slave tank (the other mode's request is refused), the
controller and world protocols, and the run-time parameter interface of the arm controller."""

import copy

import numpy as np
import pytest

from coop_teleop_description import load_arm
from coop_teleop_description.scenario import load_scenario
from coop_teleop_slave.arm_control import ArmController, MasterCommand, OneDofArmController, build_arm_controller
from coop_teleop_slave.arm_request import PositionRequest, TorqueRequest
from coop_teleop_slave.cooperative import (CooperativeArmController, PositionLaw, TorqueLaw,
                                           kinematic_adaptation)
from coop_teleop_slave.slave_side import SlaveTankSide

Q = np.array([0.2, 1.4, 0.9])
ARMS = ('right', 'left')


def planar(mode, law='composite'):
    arm = load_arm('planar3')
    g = dict(K_v=0.01, lambda_k=2.0, Gamma_k=50.0, Gamma_eps=3.0, K_d=20.0, Gamma_d=100.0, kinematic_law=law)
    return arm, CooperativeArmController(arm.scaled(1.1, 1.1), g, mode=mode, dt=1e-3, task_axes=[0, 1],
                                         gravity=(0, 0, 0), regressor_arm=arm if mode == 'torque' else None)


def tick_inputs(arm, mode):
    qdot = np.array([0.1, -0.2, 0.05])
    return (Q, qdot if mode == 'torque' else None, arm.ee_position(Q) + 0.01, np.array([3.0, -1.0, 0.0]),
            [0.01, -0.02], np.array([1.0, 0.5, 0.0]))


# ---------------------------------------------------------------------------- the two laws
@pytest.mark.parametrize('mode, law_type', [('torque', TorqueLaw), ('velocity', PositionLaw)])
def test_each_mode_runs_its_own_law_on_the_shared_model_and_state(mode, law_type):
    """The controller is its law stepping its state: the law called directly, on a copy of the
    state, gives the controller's output and next state bit for bit; the law keeps no state."""
    arm, c = planar(mode)
    assert type(c.law) is law_type and c.law.model is c.model
    x = tick_inputs(arm, mode)
    for _ in range(3):
        before = copy.deepcopy(c.state)
        direct, after = c.law.step(before, c.law.inputs(*x))
        out = c.step(*x)
        for name in ('qdot_ref', 'eps', 'b_hat_dot', 'f_tilde_f'):
            np.testing.assert_array_equal(getattr(direct, name), getattr(out, name))
        np.testing.assert_array_equal(after.b_hat, c.state.b_hat)
        assert (out.tau is None) == (mode == 'velocity') and (out.q_ref is None) == (mode == 'torque')


def test_the_position_law_has_no_dynamic_model_and_refuses_the_torque_only_law():
    _, c = planar('velocity')
    assert c.dyn is None and c.K_d is None and c.a_hat is None
    assert c.runtime_gains == ('K_v', 'lambda_k')
    assert planar('torque')[1].runtime_gains == ('K_v', 'lambda_k', 'K_d')
    with pytest.raises(ValueError, match='combined'):
        planar('velocity', law='combined')


@pytest.mark.parametrize('mode, law', [('velocity', 'composite'), ('velocity', 'gradient'), ('velocity', 'none'),
                                       ('torque', 'composite'), ('torque', 'gradient'), ('torque', 'combined'),
                                       ('torque', 'none')])
def test_one_selector_gives_each_adaptation_law(mode, law):
    """b̂̇ of the selector against the law written out: (3.13), (3.15) with W(q, u) in position mode;
    (3.42), the gradient -Γ_k Fᵀσ and the combined law after (3.51) in torque mode (module doc signs)."""
    arm, c = planar(mode, law)
    x = c.law.inputs(*tick_inputs(arm, mode))
    out = c.step(*tick_inputs(arm, mode))
    terms = c.law.kinematic_terms(c.law.initial_state(), x)
    kt, G, gam = terms.kt, c.model.Gamma_k, c.model.gamma_eps
    prediction = gam * (kt.Z.T @ terms.eps)
    if mode == 'velocity':
        force = kt.W(out.qdot_ref).T @ terms.f_tilde
    else:
        force = -(kt.F(x.f_raw).T @ out.sigma)
    if law == 'none':
        expected = np.zeros(c.l)
    elif law == 'gradient':
        expected = G @ force
    elif law == 'composite':
        expected = G @ (prediction + force)
    else:
        expected = G @ (prediction + force + kt.W().T @ terms.f_tilde)
    assert np.any(expected) == (law != 'none')
    np.testing.assert_allclose(out.b_hat_dot, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(kinematic_adaptation(c.model, terms, force), out.b_hat_dot)


# ---------------------------------------------------------------------------- requests
def test_requests_are_checked_joint_vectors():
    r = TorqueRequest([1.0, 2.0], [0.0, 0.5])
    assert r.n == 2 and not r.metered.flags.writeable
    with pytest.raises(ValueError, match='gravity is not finite'):
        TorqueRequest([1.0, 2.0], [0.0, np.nan])
    with pytest.raises(ValueError, match='q_ref has 3 joints, qdot_ref 2'):
        PositionRequest([0.0, 0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match='joint vector'):
        TorqueRequest(np.zeros((2, 2)), np.zeros(2))


@pytest.fixture(scope='module')
def torque_side_scenario():
    return load_scenario('transport_base', ['duration_s=0.1'])


def _serve_inputs(n=3):
    q = {'right': np.array([1.15, 1.54, 0.45]), 'left': np.array([1.99, -1.54, -0.45])}
    return q, {a: np.zeros(n) for a in ARMS}, {a: np.zeros(3) for a in ARMS}


def test_the_torque_tank_refuses_a_position_request_by_name_and_changes_nothing(torque_side_scenario):
    side = SlaveTankSide(torque_side_scenario)
    q, dq, forces = _serve_inputs()
    good = {a: TorqueRequest(np.full(3, 0.1), np.zeros(3)) for a in ARMS}
    side.serve(0, q, dq, good, forces)
    level, metered = side.port.tank.level, side.port.tank.ledger.metered
    for bad, words in ((PositionRequest(q['left'], np.zeros(3)), 'TorqueRequests of 3 joints, got PositionRequest'),
                       (TorqueRequest(np.zeros(2), np.zeros(2)), 'TorqueRequests of 3 joints, got TorqueRequest of 2'),
                       ((np.zeros(3), np.zeros(3)), 'TorqueRequests of 3 joints, got tuple')):
        with pytest.raises(TypeError, match='arm left: this slave tank serves ' + words):
            side.serve(10_000_000, {a: v + 0.01 for a, v in q.items()}, dq, {**good, 'left': bad}, forces)
        assert side.port.tank.level == level and side.port.tank.ledger.metered == metered
    # the served request is the one given: metered torque through the tank, gravity around it
    out = side.serve(10_000_000, q, dq, {a: TorqueRequest(np.zeros(3), np.full(3, 2.0)) for a in ARMS}, forces)
    for a in ARMS:
        np.testing.assert_array_equal(out.commands[a], np.full(3, 2.0))


def test_the_position_tank_refuses_a_torque_request():
    side = SlaveTankSide(load_scenario('transport_rr_planar'))
    q, dq, forces = _serve_inputs()
    requests = {a: PositionRequest(q[a], np.zeros(3)) for a in ARMS}
    out = side.serve_position(0, q, dq, requests, forces)
    for a in ARMS:
        np.testing.assert_array_equal(out.commands[a], q[a])
    with pytest.raises(TypeError, match='arm right: this slave tank serves PositionRequests of 3 joints, '
                                        'got TorqueRequest'):
        side.serve_position(0, q, dq, {**requests, 'right': TorqueRequest(np.zeros(3), np.zeros(3))}, forces)
    with pytest.raises(TypeError, match='got ndarray'):
        side.serve_position(0, q, dq, {**requests, 'right': q['right']}, forces)
    assert isinstance(side.hold_request('right', q['right'], dq['right']), PositionRequest)


def test_a_request_goes_over_the_wire_and_back_unchanged():
    from coop_teleop_msgs.convert import BadMessage
    from coop_teleop_slave.request_wire import TOPIC, request_from_msg, request_msg
    assert TOPIC == {TorqueRequest: 'effort_request', PositionRequest: 'position_request'}
    for r, stamp in ((TorqueRequest([0.5, -1.25], [3.0, 4.0]), 2_000_000),
                     (PositionRequest([0.1, 0.2], [0.0, -0.3]), 1_766_000_000_123_456_789)):
        t, back = request_from_msg(request_msg(stamp, r), 2, type(r))
        assert t == stamp and type(back) is type(r)
        for a, b in zip(r.arrays(), back.arrays()):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(BadMessage):      # a position request read as a torque request of the same size
        request_from_msg(request_msg(5, PositionRequest([0.1, 0.2], [0.0, 0.0])), 3, TorqueRequest)
    with pytest.raises(TypeError, match='not an arm request'):
        request_msg(0, np.zeros((2, 2)))


# ---------------------------------------------------------------------------- protocols
def test_both_arm_controllers_are_arm_controllers_with_their_request_type():
    torque = build_arm_controller(load_scenario('transport_base'), 'right')
    position = build_arm_controller(load_scenario('transport_rr_planar'), 'right')
    onedof = build_arm_controller(load_scenario('onedof_case2'), 'slave')
    assert isinstance(onedof, OneDofArmController)
    for c, kind in ((torque, TorqueRequest), (position, PositionRequest), (onedof, TorqueRequest)):
        assert isinstance(c, ArmController) and c.request_type is kind
        q = np.zeros(c.n)
        assert type(c.hold_request(q, q)) is kind
    assert onedof.state is None and torque.state is not None
    assert onedof.join_running() is False and torque.join_running() is True
    req, diag = onedof.request(0, [0.1], [0.0], None, None, MasterCommand())
    np.testing.assert_array_equal(req.metered, [0.0])       # no command yet: p_m = p_s, at rest
    assert diag is not None


def test_both_worlds_are_worlds_and_say_what_they_lack():
    from coop_teleop_sim.world import World, build_world
    onedof = build_world(load_scenario('onedof_case2'))
    try:
        assert isinstance(onedof, World)
        assert onedof.object_state() is None and onedof.capture() is None
    finally:
        onedof.close()
    transport = build_world(load_scenario('transport_base'))
    try:
        assert isinstance(transport, World)
        p, v = transport.object_state()
        assert p.shape == (3,) and v.shape == (3,) and transport.capture() is not None
    finally:
        transport.close()


# ---------------------------------------------------------------------------- run-time parameters
def test_parameters_are_checked_and_applied_all_or_none():
    c = build_arm_controller(load_scenario('transport_base'), 'right')
    before = c.runtime_parameters()
    assert list(before) == list(c.RUNTIME)
    c.check_parameters({'gains.K_v': 0.02, 'max_velocity': 0.0})
    assert c.runtime_parameters() == before                          # checking changes nothing
    for changes, words in (({'gains.K_v': 0.02, 'velocity_scale': -1.0}, 'velocity_scale: must be > 0'),
                           ({'gains.Gamma_k': 1.0}, 'gains.Gamma_k: not a run-time parameter'),
                           ({'grasp_scale': float('nan')}, 'grasp_scale: must be finite'),
                           ({'max_grasp_force_N': 'ten'}, 'max_grasp_force_N: expected a number')):
        with pytest.raises(ValueError, match=words):
            c.apply_parameters(changes)
        assert c.runtime_parameters() == before                      # none applied
    c.apply_parameters({'gains.lambda_k': 7.0, 'max_grasp_force_N': 30.0, 'gains.K_d': 4.0})
    after = c.runtime_parameters()
    assert (after['gains.lambda_k'], after['max_grasp_force_N'], after['gains.K_d']) == (7.0, 30.0, 4.0)
    assert c.max_grasp == 30.0 and c.ctrl.model.filter_decay == np.exp(-7.0 * c.ctrl.dt)
    position = build_arm_controller(load_scenario('transport_rr_planar'), 'right')
    assert 'gains.K_d' not in position.runtime_parameters()
    with pytest.raises(ValueError, match='gains.K_d: not a run-time parameter'):
        position.check_parameters({'gains.K_d': 1.0})
    onedof = build_arm_controller(load_scenario('onedof_case2'), 'slave')
    assert onedof.runtime_parameters() == {}
    with pytest.raises(ValueError, match='k_p: not a run-time parameter'):
        onedof.apply_parameters({'k_p': 1.0})
