r"""Two-link planar robot arm of Lewis, Jagannathan & Yesildirek (seed-spec S1-01).

Rigid-link dynamics (the arm moves in a vertical plane, q measured from the horizontal)

    M(q) qdd + V_m(q, qd) qd + G(q) + F(qd) = tau,

with point masses m1, m2 at the ends of links of lengths a1, a2 (Selmic-Lewis ``dynamics.m``,
1997, which the spec quotes; VERIFIED there):

    m11 = (m1 + m2) a1^2 + m2 a2^2 + 2 m2 a1 a2 cos q2,
    m12 = m21 = m2 a2^2 + m2 a1 a2 cos q2,     m22 = m2 a2^2,
    V_m qd = [-m2 a1 a2 (2 qd1 qd2 + qd2^2) sin q2,  m2 a1 a2 qd1^2 sin q2],
    G = [(m1 + m2) g a1 cos q1 + m2 g a2 cos(q1 + q2),  m2 g a2 cos(q1 + q2)].

The Coriolis/centripetal matrix is the Christoffel one,
V_m = m2 a1 a2 sin q2 [[-qd2, -(qd1 + qd2)], [qd1, 0]], for which Mdot - 2 V_m is
skew-symmetric (the passivity property used in the NN controller's Lyapunov proof).

Friction F(qd) = F_v qd + F_c tanh(qd / eps_c) is optional (default zero: the Selmic file has
no friction; the smooth tanh stands for the Coulomb sign(qd) so that f_jacobian exists).

State form x = [q1, q2, qd1, qd2] (..., 4), input tau (..., 2):
    xdot = f(x) + g(x) tau,  f = [qd, -M^{-1}(V_m qd + G + F)],  g = [0; M^{-1}].

Reference: F. L. Lewis, S. Jagannathan, A. Yesildirek, *Neural Network Control of Robot
Manipulators and Nonlinear Systems*, Taylor & Francis 1999, ch. 3-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import check_last_axis, check_positive
from adpkit.systems.base import ContinuousTimeSystem


@dataclass(frozen=True)
class TwoLinkArm(ContinuousTimeSystem):
    """Two-link arm, state x = [q, qd] (rad, rad/s), input tau (N m).

    Parameters
    ----------
    m1, m2 : link (point) masses in kg (0.8, 2.3)
    a1, a2 : link lengths in m (1, 1)
    gravity : g in m/s^2 (9.8)
    F_v : viscous friction coefficient (N m s/rad), default 0 (not in the source)
    F_c : Coulomb friction level (N m), default 0 (not in the source)
    eps_c : velocity scale of the smooth Coulomb term tanh(qd / eps_c) (rad/s)

    Equilibria: qd = 0 with G(q) = 0 (q1 = -pi/2, q2 = 0, hanging down) for tau = 0.
    Known optimal solution: none (a tracking benchmark).
    """

    m1: float = 0.8
    m2: float = 2.3
    a1: float = 1.0
    a2: float = 1.0
    gravity: float = 9.8
    F_v: float = 0.0
    F_c: float = 0.0
    eps_c: float = 0.05
    n_states: int = 4
    n_inputs: int = 2

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "a1", "a2", "eps_c"):
            check_positive(name, getattr(self, name))
        for name in ("gravity", "F_v", "F_c"):
            check_positive(name, getattr(self, name), allow_zero=True)

    # -- the Lagrangian terms, batched over leading axes of q (..., 2), qd (..., 2) ---------
    def inertia(self, q: ArrayLike) -> FloatArray:
        """M(q), shape (..., 2, 2), symmetric positive definite."""
        q = np.asarray(q, dtype=float)
        check_last_axis("q", q, 2)
        c2 = np.cos(q[..., 1])
        p = self.m2 * self.a1 * self.a2
        m22 = self.m2 * self.a2**2
        m11 = (self.m1 + self.m2) * self.a1**2 + m22 + 2 * p * c2
        m12 = m22 + p * c2
        return np.stack([np.stack([m11, m12], -1), np.stack([m12, np.full_like(c2, m22)], -1)],
                        -2)

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """V_m(q, qd) (Christoffel form), shape (..., 2, 2): V_m qd is the Coriolis vector."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        check_last_axis("q", q, 2)
        check_last_axis("qd", qd, 2)
        ps = self.m2 * self.a1 * self.a2 * np.sin(q[..., 1])
        qd1, qd2 = qd[..., 0], qd[..., 1]
        row1 = np.stack([-ps * qd2, -ps * (qd1 + qd2)], -1)
        row2 = np.stack([ps * qd1, np.zeros_like(ps)], -1)
        return np.stack([row1, row2], -2)

    def gravity_vector(self, q: ArrayLike) -> FloatArray:
        """G(q), shape (..., 2)."""
        q = np.asarray(q, dtype=float)
        check_last_axis("q", q, 2)
        c12 = np.cos(q[..., 0] + q[..., 1])
        g2 = self.m2 * self.gravity * self.a2 * c12
        g1 = (self.m1 + self.m2) * self.gravity * self.a1 * np.cos(q[..., 0]) + g2
        return np.stack([g1, g2], -1)

    def friction(self, qd: ArrayLike) -> FloatArray:
        """F(qd) = F_v qd + F_c tanh(qd / eps_c), shape (..., 2)."""
        qd = np.asarray(qd, dtype=float)
        return self.F_v * qd + self.F_c * np.tanh(qd / self.eps_c)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """tau = M qdd + V_m qd + G + F, batched."""
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        return (np.einsum("...ij,...j->...i", self.inertia(q), qdd) + self._h(q, qd))

    def _h(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """V_m qd + G + F, shape (..., 2)."""
        return (np.einsum("...ij,...j->...i", self.coriolis(q, qd), qd)
                + self.gravity_vector(q) + self.friction(qd))

    # -- state form --------------------------------------------------------------------------
    def f(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        q, qd = x[..., :2], x[..., 2:]
        qdd = -np.linalg.solve(self.inertia(q), self._h(q, qd)[..., None])[..., 0]
        return np.concatenate([qd, qdd], axis=-1)

    def g(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        Minv = np.linalg.inv(self.inertia(x[..., :2]))  # 2 x 2, well conditioned (det >= m1 m2)
        return np.concatenate([np.zeros(x.shape[:-1] + (2, 2)), Minv], axis=-2)

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        """Analytic df/dx, shape (..., 4, 4).

        With a = -M^{-1} h(q, qd): da/dq_i = -M^{-1}(dh/dq_i + (dM/dq_i) a), and
        da/dqd = -M^{-1} dh/dqd; only q2 enters M and only q1, q2 enter G.
        """
        x = np.asarray(x, dtype=float)
        q1, q2, qd1, qd2 = (x[..., i] for i in range(4))
        q, qd = x[..., :2], x[..., 2:]
        M = self.inertia(q)
        a = -np.linalg.solve(M, self._h(q, qd)[..., None])[..., 0]
        p = self.m2 * self.a1 * self.a2
        s2, c2 = np.sin(q2), np.cos(q2)
        z = np.zeros_like(q1)
        dM2 = np.stack([np.stack([-2 * p * s2, -p * s2], -1), np.stack([-p * s2, z], -1)], -2)
        s12 = np.sin(q1 + q2)
        gm2 = self.m2 * self.gravity * self.a2
        dG1 = np.stack([-(self.m1 + self.m2) * self.gravity * self.a1 * np.sin(q1) - gm2 * s12,
                        -gm2 * s12], -1)
        dG2 = np.stack([-gm2 * s12, -gm2 * s12], -1)
        dN2 = np.stack([-p * (2 * qd1 * qd2 + qd2**2) * c2, p * qd1**2 * c2], -1)
        dh_dq1 = dG1
        dh_dq2 = dG2 + dN2 + np.einsum("...ij,...j->...i", dM2, a)
        dF = self.F_v + self.F_c / self.eps_c / np.cosh(qd / self.eps_c) ** 2  # (..., 2)
        dh_dqd1 = np.stack([-2 * p * qd2 * s2, 2 * p * qd1 * s2], -1) + np.stack([dF[..., 0], z],
                                                                                  -1)
        dh_dqd2 = np.stack([-2 * p * (qd1 + qd2) * s2, z], -1) + np.stack([z, dF[..., 1]], -1)
        rhs = np.stack([dh_dq1, dh_dq2, dh_dqd1, dh_dqd2], -1)  # (..., 2, 4)
        lower = -np.linalg.solve(M, rhs)
        upper = np.concatenate([np.zeros(x.shape[:-1] + (2, 2)),
                                np.broadcast_to(np.eye(2), x.shape[:-1] + (2, 2))], -1)
        return np.concatenate([upper, lower], axis=-2)
