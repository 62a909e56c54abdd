"""Rigid-body dynamics and the Slotine–Li regressor (thesis 3.32, 3.33, 3.39), via Pinocchio.

The model is built from ``arm.urdf()`` (the same file the PyBullet plant loads), so
the dynamics here and there describe the same bodies.

Dynamic parameters ``a`` (length 10 n) follow Pinocchio's convention, per moving
body j = 1..n (the URDF child link of joint j, with fixed children such as the
end-effector link merged in), expressed in that body's joint frame:

    a_j = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

where c is the centre of mass and I the inertia about the joint-frame origin.

Slotine–Li regressor by polarization.  The velocity product h(q, v) = C(q, v) v of
the Christoffel C is a quadratic form in v, and C(q, u) w is its symmetric bilinear
form, so C(q, u) w = [h(q, u + w) - h(q, u - w)] / 4.  With R(q, v, a) Pinocchio's
joint-torque regressor (R a = M(q) a + C(q, v) v + g(q)):

    Y(q, q̇, q̇_r, q̈_r) = ¼ [R(q, q̇ + q̇_r, 0) - R(q, q̇ - q̇_r, 0)] + R(q, 0, q̈_r)

(gravity cancels in the difference and appears once in the last term), hence
Y a = M(q) q̈_r + C(q, q̇) q̇_r + g(q) with the Christoffel C   (3.39).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_teleop_description.scenario_model import DEFAULT_GRAVITY

__all__ = ['ArmDynamics', 'dynamic_parameters', 'PARAMS_PER_BODY']

PARAMS_PER_BODY = 10


def dynamic_parameters(arm) -> np.ndarray:
    """The true a (length 10 n, Pinocchio convention) of an ArmDescription."""
    model = pin.buildModelFromXML(arm.urdf())
    return np.concatenate([np.asarray(model.inertias[j].toDynamicParameters()).ravel()
                           for j in range(1, model.njoints)])


class ArmDynamics:
    """M, C, g and the regressors of one arm.

    Parameters
    ----------
    arm : ArmDescription (its geometry defines the model; its inertias the default a)
    gravity : world gravity vector [m/s²], default DEFAULT_GRAVITY; (0, 0, 0) switches it off.
        (A planar arm with vertical joint axes has g(q) = 0 anyway.)
    """

    def __init__(self, arm, gravity=DEFAULT_GRAVITY):
        self.arm = arm
        self.model = pin.buildModelFromXML(arm.urdf())
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f'gravity must be a finite 3-vector, got {gravity!r}')
        self.model.gravity.linear = g
        self.gravity = g.copy()
        self.data = self.model.createData()
        self.n = self.model.nv
        if self.n != arm.n or self.model.nq != arm.n:
            raise ValueError(f'{arm.name}: Pinocchio model has nq={self.model.nq}, nv={self.n}, expected {arm.n}')
        self.n_params = PARAMS_PER_BODY * self.n
        self._zero = np.zeros(self.n)

    # ------------------------------------------------------------------ checks
    def _vec(self, name, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f'{self.arm.name}: {name} must have shape ({self.n},), got {x.shape}')
        return x

    def _params(self, a) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if a.shape != (self.n_params,):
            raise ValueError(f'{self.arm.name}: a must have shape ({self.n_params},), got {a.shape}')
        return a

    # ------------------------------------------------------------------ parameters
    def parameters(self) -> np.ndarray:
        """a of the model's own inertias (the arm's true a when built from the true arm)."""
        return np.concatenate([np.asarray(self.model.inertias[j].toDynamicParameters()).ravel()
                               for j in range(1, self.model.njoints)])

    def set_parameters(self, a) -> None:
        """Replace the model's inertias by a (used by the column-by-column baseline)."""
        a = self._params(a)
        for j in range(1, self.model.njoints):
            self.model.inertias[j] = pin.Inertia.FromDynamicParameters(a[10 * (j - 1):10 * j])

    # ------------------------------------------------------------------ terms of (3.32)
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (crba), symmetric n x n."""
        M = np.array(pin.crba(self.model, self.data, self._vec('q', q))).reshape(self.n, self.n)
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q, qdot) -> np.ndarray:
        """Christoffel-symbol C(q, q̇) (Ṁ - 2C skew), n x n."""
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, self._vec('q', q),
                                                  self._vec('qdot', qdot))).reshape(self.n, self.n)

    def gravity_torque(self, q) -> np.ndarray:
        """g(q)."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self._vec('q', q)))

    def mass_matrix_derivative(self, q, qdot) -> np.ndarray:
        """Ṁ(q, q̇) = C + Cᵀ (property P3 with the Christoffel C)."""
        C = self.coriolis_matrix(q, qdot)
        return C + C.T

    def inverse_dynamics(self, q, qdot, qddot) -> np.ndarray:
        """M q̈ + C q̇ + g (rnea)."""
        return np.array(pin.rnea(self.model, self.data, self._vec('q', q), self._vec('qdot', qdot),
                                 self._vec('qddot', qddot)))

    def forward_dynamics(self, q, qdot, tau) -> np.ndarray:
        """q̈ = M⁻¹ (τ - C q̇ - g) (aba)."""
        return np.array(pin.aba(self.model, self.data, self._vec('q', q), self._vec('qdot', qdot),
                                self._vec('tau', tau)))

    # ------------------------------------------------------------------ regressors
    def torque_regressor(self, q, qdot, qddot) -> np.ndarray:
        """R(q, q̇, q̈) with R a = M q̈ + C q̇ + g  (3.33); n x 10n."""
        return np.array(pin.computeJointTorqueRegressor(self.model, self.data, self._vec('q', q),
                                                        self._vec('qdot', qdot), self._vec('qddot', qddot))
                        ).reshape(self.n, self.n_params)

    def slotine_li_regressor(self, q, qdot, qdot_r, qddot_r) -> np.ndarray:
        """Y(q, q̇, q̇_r, q̈_r) with Y a = M q̈_r + C(q, q̇) q̇_r + g  (3.39), by polarization; n x 10n."""
        q = self._vec('q', q)
        qd = self._vec('qdot', qdot)
        qr = self._vec('qdot_r', qdot_r)
        ar = self._vec('qddot_r', qddot_r)
        m, d = self.model, self.data
        z = self._zero
        shape = (self.n, self.n_params)        # (Pinocchio hands a 1 x k matrix back as a vector)
        Yp = np.array(pin.computeJointTorqueRegressor(m, d, q, qd + qr, z)).reshape(shape)
        Yp -= np.reshape(pin.computeJointTorqueRegressor(m, d, q, qd - qr, z), shape)
        Yp *= 0.25
        Yp += np.reshape(pin.computeJointTorqueRegressor(m, d, q, z, ar), shape)
        return Yp

    def slotine_li_regressor_columnwise(self, q, qdot, qdot_r, qddot_r) -> np.ndarray:
        """Baseline (slow, independent of the regressor routine): Y built column by column.

        By linearity in a, column k is τ(a₀ + e_k) - τ(a₀) with τ(a) = M_a q̈_r + C_a(q, q̇) q̇_r + g_a
        evaluated with crba, computeCoriolisMatrix and computeGeneralizedGravity of a model whose
        inertias are a (a₀ = the model's own parameters with 1 kg added to every mass, so that
        a₀ + e_k is a valid Pinocchio inertia)."""
        q = self._vec('q', q)
        qd = self._vec('qdot', qdot)
        qr = self._vec('qdot_r', qdot_r)
        ar = self._vec('qddot_r', qddot_r)
        saved = [pin.Inertia(self.model.inertias[j]) for j in range(1, self.model.njoints)]
        a0 = self.parameters()
        a0[0::PARAMS_PER_BODY] += 1.0

        def tau(a):
            self.set_parameters(a)
            return self.mass_matrix(q) @ ar + self.coriolis_matrix(q, qd) @ qr + self.gravity_torque(q)

        Y = np.empty((self.n, self.n_params))
        try:
            t0 = tau(a0)
            for k in range(self.n_params):
                e = a0.copy()
                e[k] += 1.0
                Y[:, k] = tau(e) - t0
        finally:
            for j, I in enumerate(saved, start=1):
                self.model.inertias[j] = I
        return Y
