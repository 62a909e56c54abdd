"""The slave tank's model of the next sample (coop_teleop_slave.step_model) against Pinocchio."""

import numpy as np
import pytest

from coop_teleop_description import load_arm
from coop_teleop_description.scenario import load_scenario
from coop_teleop_slave.dynamics import ArmDynamics
from coop_teleop_slave.step_model import NextStepModel


@pytest.fixture(scope='module')
def setup():
    sc = load_scenario('transport_base', ['plant.gravity=[0.0, 0.0, -9.81]'])
    return sc, NextStepModel.from_scenario(sc, margin=1.5)


def test_drift_plus_mobility_times_tau_is_the_nominal_forward_dynamics(setup):
    sc, model = setup
    rng = np.random.default_rng(3)
    names = [a.name for a in sc.arms]
    q = {a.name: np.array(a.q0) + 0.1 * rng.standard_normal(3) for a in sc.arms}
    dq = {a: rng.standard_normal(3) for a in names}
    g_c = {a: rng.standard_normal(3) for a in names}
    f = {a: 5 * rng.standard_normal(3) for a in names}
    mobility, drift = model.terms(q, dq, g_c, f)
    tau = rng.standard_normal(6)
    for i, (name, arm, dyn, _) in enumerate(model.arms):
        s = slice(3 * i, 3 * i + 3)
        J = arm.position_jacobian(q[name])
        qdd = dyn.forward_dynamics(q[name], dq[name], tau[s] + g_c[name] - J.T @ f[name])   # (3.32)
        np.testing.assert_allclose(drift[s] + mobility[s, s] @ tau[s] / 1.5, qdd, rtol=1e-9, atol=1e-9)
    assert np.all(mobility[:3, 3:] == 0.0)                 # the arms are coupled only through the object


def test_margin_covers_the_true_inertia_of_the_ten_percent_high_nominal_model(setup):
    """tau^T kappa M_nominal^-1 tau >= tau^T M_true^-1 tau: the guard's work bound holds for the real arm."""
    sc, model = setup
    rng = np.random.default_rng(4)
    for spec, (name, arm, dyn, _) in zip(sc.arms, model.arms):
        true = ArmDynamics(load_arm(spec.robot).placed(spec.base_xyz, name=name))
        for _ in range(50):
            q = np.array(spec.q0) + 0.5 * rng.standard_normal(3)
            tau = rng.standard_normal(3)
            bound = model.margin * tau @ np.linalg.solve(dyn.mass_matrix(q), tau)
            assert bound >= tau @ np.linalg.solve(true.mass_matrix(q), tau)


def test_no_model_for_the_onedof_testbed():
    assert NextStepModel.from_scenario(load_scenario('onedof_case2')) is None
