"""Two-link arm (S1-01): M(q) from the point-mass kinematics, G from the potential energy,
V_m from the Christoffel symbols of M, Mdot - 2 V_m skew, f_jacobian vs central differences."""

import numpy as np
import pytest

from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.systems.base import check_system, numerical_jacobian

ARM = TwoLinkArm()


def _positions(q, a1=1.0, a2=1.0):
    q1, q2 = q[..., 0], q[..., 1]
    p1 = np.stack([a1 * np.cos(q1), a1 * np.sin(q1)], -1)
    p2 = p1 + np.stack([a2 * np.cos(q1 + q2), a2 * np.sin(q1 + q2)], -1)
    return p1, p2


def test_inertia_from_point_mass_kinetic_energy(rng):
    q = rng.uniform(-3, 3, size=(20, 2))
    J1 = numerical_jacobian(lambda z: _positions(z)[0], q)  # (20, 2, 2)
    J2 = numerical_jacobian(lambda z: _positions(z)[1], q)
    M_ref = ARM.m1 * np.swapaxes(J1, -1, -2) @ J1 + ARM.m2 * np.swapaxes(J2, -1, -2) @ J2
    M = ARM.inertia(q)
    np.testing.assert_allclose(M, M_ref, atol=1e-8)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_gravity_is_gradient_of_potential(rng):
    q = rng.uniform(-3, 3, size=(20, 2))

    def U(z):
        p1, p2 = _positions(z)
        return ARM.gravity * (ARM.m1 * p1[..., 1] + ARM.m2 * p2[..., 1])[..., None]

    np.testing.assert_allclose(ARM.gravity_vector(q), numerical_jacobian(U, q)[..., 0, :],
                               atol=1e-7)


def test_coriolis_christoffel_and_skew_symmetry(rng):
    q = rng.uniform(-3, 3, size=(15, 2))
    qd = rng.uniform(-2, 2, size=(15, 2))
    dM = numerical_jacobian(lambda z: ARM.inertia(z).reshape(z.shape[:-1] + (4,)), q)
    dM = dM.reshape(15, 2, 2, 2)  # dM[b, i, j, k] = d M_ij / d q_k
    c = 0.5 * (dM + np.swapaxes(dM, -1, -2) - np.transpose(dM, (0, 3, 2, 1)))  # c_ijk
    V_ref = np.einsum("bijk,bk->bij", c, qd)
    V = ARM.coriolis(q, qd)
    np.testing.assert_allclose(V, V_ref, atol=1e-7)
    Mdot = np.einsum("bijk,bk->bij", dM, qd)
    S = Mdot - 2 * V
    np.testing.assert_allclose(S, -np.swapaxes(S, -1, -2), atol=1e-7)
    # the slide's V_m qd vector
    p = ARM.m2 * ARM.a1 * ARM.a2 * np.sin(q[:, 1])
    Vq = np.stack([-p * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2), p * qd[:, 0] ** 2], -1)
    np.testing.assert_allclose(np.einsum("bij,bj->bi", V, qd), Vq, atol=1e-12)


@pytest.mark.parametrize("arm", [TwoLinkArm(), TwoLinkArm(F_v=0.7, F_c=0.4, eps_c=0.3)])
def test_f_jacobian_and_state_form(arm, rng):
    x = rng.uniform(-2, 2, size=(11, 4))
    assert check_system(arm, x, atol=1e-6).shapes_ok
    qdd = rng.normal(size=(11, 2))
    tau = arm.inverse_dynamics(x[:, :2], x[:, 2:], qdd)
    np.testing.assert_allclose(arm.xdot(x, tau), np.concatenate([x[:, 2:], qdd], -1), atol=1e-10)


def test_bad_input():
    with pytest.raises(InvalidParameterError, match="m2"):
        TwoLinkArm(m2=-1.0)
    with pytest.raises(ShapeError, match="q"):
        ARM.inertia(np.zeros(3))
    with pytest.raises(ShapeError):
        ARM.xdot(np.zeros(4), np.zeros(3))
