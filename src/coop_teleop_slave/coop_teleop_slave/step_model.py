"""What the shared slave tank expects the arms to do over the next sample (ROS-free).

The budget guard of :meth:`coop_teleop_channel.tank.EnergyTank.saturate` keeps the
predicted work of the approved torques over one sample below a fraction of the tank
level. With only the velocity it predicts tau* . qdot dt, which misses the work of
accelerating a light link from rest (an arm at rest squeezing, or an absurd command):
the plant's integrator (semi-implicit Euler, as PyBullet steps) moves the arm by

    Delta q = dt (qdot + dt qddot),   qddot = M^-1 (tau* + g_c - C qdot - g - J^T f)   (3.32)

(g_c the gravity compensation added after the saturation, Remark 4; f the force the
end-effector exerts on the object, so the arm feels -f). This model gives the tank
the two extra terms, from each arm's *nominal* model (the one its controller uses:
the robot file with ``controller.nominal_error``; the true parameters stay unknown):

    mobility  kappa M^-1(q)                                     (block diagonal over the arms)
    drift     M^-1 (g_c - C qdot - g - J^T f)                    (the acceleration without tau*)

``kappa`` (``tanks.slave.mobility_margin``, TankConfig, default 1.5) covers the model error: the
nominal inertias are 10 % high in 4.1.4, so the true M^-1 is ~1.1 times the nominal.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin

from coop_teleop_description.scenario import ScenarioError
from coop_teleop_description.scenario_model import Scenario, TransportScenario

from .dynamics import ArmDynamics
from .transport_control import nominal_arm_model


@cache
def _upper(n: int) -> np.ndarray:
    """The mask of the upper triangle (with the diagonal) of an n x n matrix."""
    return np.triu(np.ones((n, n), dtype=bool))


class NextStepModel:
    def __init__(self, sc: TransportScenario, margin: float = 1.5) -> None:
        if not (np.isfinite(margin) and margin >= 1.0):
            raise ScenarioError(f'mobility margin must be a number >= 1, got {margin!r}')
        self.margin = float(margin)
        self.hold_damping = sc.controller.hold_damping
        self.brake_stiffness = sc.controller.brake_stiffness
        self.arms = []
        for spec in sc.arms:
            arm = nominal_arm_model(sc, spec.name)
            dyn = ArmDynamics(arm, gravity=sc.plant.gravity)
            ee = dyn.model.getFrameId(arm.ee_link_name)
            self.arms.append((spec.name, arm, dyn, ee))

    @classmethod
    def from_scenario(cls, sc: Scenario, margin: float = 1.5) -> 'NextStepModel | None':
        """The model for a torque-controlled transport; None for the 1-DOF testbed and position mode."""
        if sc.kind != 'transport' or sc.controller.position_mode:
            return None
        return cls(sc, margin)

    def _arm(self, arm: str):
        for entry in self.arms:
            if entry[0] == arm:
                return entry
        raise KeyError(arm)

    def brake_preload(self, arm: str, q, applied=None, force=None) -> np.ndarray:
        """tau_0 of a brake latched at q: the torque ``applied`` to the arm over the last sample
        (the joint state's effort) less the nominal gravity torque, so the brake takes over the
        torque the arm had, without a step; without it J(q)^T f, the torque that balances the
        measured contact force f (the arm feels -f, (3.32)); else zero."""
        _, _, dyn, ee = self._arm(arm)
        q = np.asarray(q, float)
        if applied is not None:
            tau = np.asarray(applied, float)
            if tau.shape == q.shape and np.isfinite(tau).all():
                return tau - np.array(pin.computeGeneralizedGravity(dyn.model, dyn.data, q))
        if force is not None:
            f = np.asarray(force, float)
            if f.shape == (3,) and np.isfinite(f).all():
                J = pin.computeFrameJacobian(dyn.model, dyn.data, q, ee, pin.LOCAL_WORLD_ALIGNED)[:3]
                return J.T @ f
        return np.zeros(len(q))

    def brake(self, arm: str, q, dq, q0, tau0) -> np.ndarray:
        """The brake hold around the set point q0 (nominal model):

            tau = g(q) + tau_0 + K_b (q0 - q) - D qdot

        Remark 4's gravity torque plus a joint spring and damper with a FIXED set point and a
        constant preload tau_0: passive on its own (storage: kinetic + ½ (q - q0)^T K_b (q - q0)
        - tau_0^T q + the gravity-model error's potential), so it needs no tank and works with
        an empty one. ``controller.brake_stiffness`` K_b, ``controller.hold_damping`` D."""
        _, _, dyn, _ = self._arm(arm)
        q = np.asarray(q, float)
        return (np.array(pin.computeGeneralizedGravity(dyn.model, dyn.data, q)) + np.asarray(tau0, float)
                + self.brake_stiffness * (np.asarray(q0, float) - q) - self.hold_damping * np.asarray(dq, float))

    def terms(self, q: dict, dq: dict, gravity_comp: dict, forces: dict) -> tuple[np.ndarray, np.ndarray]:
        """(mobility, drift) of all arms stacked in scenario order, for EnergyTank.saturate."""
        blocks, drift = [], []
        for name, _, dyn, ee in self.arms:
            model, data = dyn.model, dyn.data
            qi, dqi = np.asarray(q[name], float), np.asarray(dq[name], float)
            Minv = pin.computeMinverse(model, data, qi)                     # upper triangle filled
            Minv = np.where(_upper(Minv.shape[0]), Minv, Minv.T)           # mirrored to the lower one
            blocks.append(self.margin * Minv)
            J = pin.computeFrameJacobian(model, data, qi, ee, pin.LOCAL_WORLD_ALIGNED)[:3]
            tau_rest = np.asarray(gravity_comp[name], float) - J.T @ np.asarray(forces[name], float)
            drift.append(np.array(pin.aba(model, data, qi, dqi, tau_rest)))  # M^-1 (tau_rest - C qdot - g)
        n = sum(b.shape[0] for b in blocks)
        mobility = np.zeros((n, n))
        i = 0
        for b in blocks:
            k = b.shape[0]
            mobility[i:i + k, i:i + k] = b
            i += k
        return mobility, np.concatenate(drift)
