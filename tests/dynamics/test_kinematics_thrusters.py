"""Kinematics identities and thruster allocation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax as hj
from hippojax.dynamics import thrusters

_TOLERANCE = 1e-12  # float64 round-off of a few trigonometric products


@pytest.fixture(scope="module")
def angles():
    return jax.random.uniform(jax.random.PRNGKey(0), (50, 3), minval=-1.4, maxval=1.4)


def test_rotation_is_zyx_and_orthonormal(angles):
    for rpy in angles[:10]:
        R = hj.dynamics.rotation_matrix(rpy)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=_TOLERANCE)
        np.testing.assert_allclose(jnp.linalg.det(R), 1.0, atol=_TOLERANCE)
        c, s = jnp.cos(rpy), jnp.sin(rpy)
        Rx = jnp.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]])
        Ry = jnp.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]])
        Rz = jnp.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=_TOLERANCE)  # erratum (1.3): R[1,0] = s_psi c_theta


def test_quaternion_round_trip(angles):
    q = jax.vmap(hj.dynamics.quat_from_euler)(angles)
    np.testing.assert_allclose(jax.vmap(hj.dynamics.euler_from_quat)(q), angles, atol=1e-10)
    np.testing.assert_allclose(jax.vmap(hj.dynamics.rotation_matrix_from_quat)(q),
                               jax.vmap(hj.dynamics.rotation_matrix)(angles), atol=_TOLERANCE)


def test_euler_rates_match_quaternion_rates(angles):
    omega = jnp.array([0.3, -0.2, 0.5])
    for rpy in angles[:10]:
        rpy_dot = hj.dynamics.euler_rate_matrix(rpy) @ omega
        q = hj.dynamics.quat_from_euler(rpy)
        q_dot = hj.dynamics.quat_derivative(q, omega)
        # d/dt quat_from_euler(rpy(t)) = q_dot
        np.testing.assert_allclose(jax.jvp(hj.dynamics.quat_from_euler, (rpy,), (rpy_dot,))[1], q_dot, atol=1e-10)


@pytest.fixture(scope="module")
def tp():
    return hj.vehicles.feelhippo().thrusters


def test_allocation_matrix_columns(tp):
    B = np.asarray(tp.B)
    p, d = np.asarray(tp.positions), np.asarray(tp.directions)
    for i in range(tp.count):
        np.testing.assert_allclose(B[:3, i], d[i])
        np.testing.assert_allclose(B[3:, i], np.cross(p[i], d[i]), atol=_TOLERANCE)


def test_allocate_feasible_wrench_exactly(tp):
    alloc = jax.jit(thrusters.allocate)
    tau = jnp.array([3.0, 1.0, -2.0, 0.0, 0.0, 0.4])  # x y z yaw: FeelHippo's 4 DOFs
    u = alloc(tp, tau)
    np.testing.assert_allclose(thrusters.wrench(tp, u), tau, atol=1e-6)
    # roll/pitch requests cannot be met: least squares leaves them out, the rest is met
    u2 = alloc(tp, tau.at[3].set(5.0))
    dofs = jnp.array([0, 1, 2, 5])
    np.testing.assert_allclose(thrusters.wrench(tp, u2)[dofs], tau[dofs], atol=1e-6)


def test_allocate_respects_saturation_and_redistributes(tp):
    tau = jnp.array([11.0, 0.0, 0.0, 0.0, 0.0, 0.3])  # surge needs 2 x 5.5 N, yaw pushes one over 6 N
    u = thrusters.allocate(tp, tau)
    assert bool(jnp.all(u <= tp.thrust_max + 1e-12)) and bool(jnp.all(u >= tp.thrust_min - 1e-12))
    naive = thrusters.saturate(tp, jnp.linalg.pinv(tp.B) @ tau)
    err = lambda v: float(jnp.linalg.norm(thrusters.wrench(tp, v) - tau))  # noqa: E731
    assert err(u) < err(naive) - 1e-3  # redistribution beats clipping the pseudo-inverse


def test_lag_converges_to_saturated_command(tp):
    u = jnp.zeros(4)
    cmd = jnp.array([2.0, -9.0, 1.0, 7.0])
    for _ in range(200):
        u = thrusters.lag_step(tp, u, cmd, 0.01)
    np.testing.assert_allclose(u, [2.0, -6.0, 1.0, 6.0], atol=1e-6)
    # one step of the exact discretisation equals the ODE's solution
    one = thrusters.lag_step(tp, jnp.zeros(4), cmd, 0.05)
    np.testing.assert_allclose(one, thrusters.saturate(tp, cmd) * (1 - np.exp(-0.05 / 0.1)), atol=1e-12)


def test_table_allocation_equals_iterative(tp):
    weights = jnp.array([1.0, 1.0, 1.0, 0.0, 0.0, 1.0])
    table = thrusters.allocation_table(tp, weights)
    assert table.shape == (16, 4, 6)
    taus = jax.random.normal(jax.random.PRNGKey(5), (64, 6)) * 8.0  # many saturate
    a = jax.vmap(lambda t: thrusters.allocate(tp, t, weights))(taus)
    b = jax.vmap(lambda t: thrusters.allocate_with_table(tp, table, t))(taus)
    np.testing.assert_allclose(b, a, atol=1e-9)
    assert float(jnp.mean(jnp.any(jnp.abs(a) >= 6.0 - 1e-9, axis=1))) > 0.3  # the saturated branch is exercised
