"""The §7.3 world step shares one FK / mass-matrix pass between the observation, the CLIK and the
closed-chain DAE: each shared piece equals the separate computation it replaced (float64)."""

import dataclasses
from contextlib import nullcontext as _x64  # tests/conftest.py enables x64

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax import control as ctl
from hippojax.control._clik import _null_space_gradient
from hippojax.dynamics import arm as _arm
from hippojax.dynamics.multibody import _closed as closed
from hippojax.dynamics.multibody import _dynamics as d
from hippojax.swarm import scenarios as sc


@pytest.fixture(scope="module")
def setup():
    with _x64():
        spec = sc.transport_7_3(dtype=jnp.float64)
        k = jax.random.split(jax.random.key(1), 4)
        qs = spec.qs0 + 0.1 * jax.random.normal(k[0], spec.qs0.shape, jnp.float64)
        qs = qs.at[:, 3:7].set(qs[:, 3:7] / jnp.linalg.norm(qs[:, 3:7], axis=1, keepdims=True))
        vs = jax.random.normal(k[1], (4, spec.world.chain.robot.nv), jnp.float64)
        yield spec, qs, vs, k


def _old_accelerations(cc, qs, vs, q_obj, v_obj, taus, tau_obj, current):
    """The DAE solve as written before the sharing: jacfwd Jacobians, jvp velocity terms."""
    K = qs.shape[0]
    r = cc.robot
    H = jax.vmap(lambda q: d.mass_matrix(r, q))(qs)
    rhs = taus - jax.vmap(lambda q, v: d.bias_forces(r, q, v, current))(qs, vs)
    H_o = d.mass_matrix(cc.obj, q_obj)
    rhs_o = tau_obj - d.bias_forces(cc.obj, q_obj, v_obj, current)
    J_r = jax.vmap(lambda q: d.end_effector_jacobian(r, q))(qs)
    J_o = -jax.vmap(lambda p: closed._object_jacobian(q_obj, p))(cc.p_g)
    qd_r = jax.vmap(lambda q, v: d.qdot(r, q, v))(qs, vs)
    _, Jdot_v = jax.jvp(lambda a, b: closed.constraint_velocity(cc, a, vs, b, v_obj), (qs, q_obj),
                        (qd_r, d.qdot(cc.obj, q_obj, v_obj)))
    gamma = (-Jdot_v - 2 * cc.alpha * closed.constraint_velocity(cc, qs, vs, q_obj, v_obj)
             - cc.beta**2 * closed.constraint_violation(cc, qs, q_obj))
    Jo = J_o.reshape(K * 6, 6)
    Hi = jnp.linalg.inv(H)
    A = Jo @ jnp.linalg.solve(H_o, Jo.T) + jax.scipy.linalg.block_diag(*[J_r[k] @ Hi[k] @ J_r[k].T for k in range(K)])
    a_r, a_o = jnp.einsum("kij,kj->ki", Hi, rhs), jnp.linalg.solve(H_o, rhs_o)
    lam = jnp.linalg.solve(A, gamma.reshape(-1) - (jnp.einsum("kij,kj->ki", J_r, a_r).reshape(-1) + Jo @ a_o))
    lk = lam.reshape(K, 6)
    return a_r + jnp.einsum("kij,klj,kl->ki", Hi, J_r, lk), a_o + jnp.linalg.solve(H_o, Jo.T @ lam), lk


def test_ee_kinematics_matches_autodiff(setup):
    spec, qs, vs, _ = setup
    with _x64():
        r = spec.world.chain.robot
        for q, v in zip(qs, vs):
            kin = d.ee_kinematics(r, q, v)
            np.testing.assert_allclose(kin["T"], d.end_effector_pose(r, q), atol=1e-13)
            np.testing.assert_allclose(kin["J"], d.end_effector_jacobian(r, q), atol=1e-13)
            np.testing.assert_allclose(kin["twist"], d.end_effector_twist(r, q, v), atol=1e-12)
            _, jd = jax.jvp(lambda x, v=v: d.end_effector_twist(r, x, v), (q,), (d.qdot(r, q, v),))
            np.testing.assert_allclose(kin["Jdot_v"], jd, atol=1e-12)


def test_accelerations_match_unshared(setup):
    spec, qs, vs, k = setup
    with _x64():
        cc = spec.world.chain
        qo = jnp.array([0.9, 0.1, -0.2, 0.3]) / jnp.linalg.norm(jnp.array([0.9, 0.1, -0.2, 0.3]))
        q_o = jnp.concatenate([jnp.array([0.1, 0.2, 5.0]), qo])
        v_o = jax.random.normal(k[2], (6,), jnp.float64)
        taus = jax.random.normal(k[3], qs.shape[:1] + (cc.robot.nv,), jnp.float64)
        cur = jnp.array([0.1, -0.2, 0.05])
        new = closed.accelerations(cc, qs, vs, q_o, v_o, taus, jnp.zeros(6), cur)
        old = _old_accelerations(cc, qs, vs, q_o, v_o, taus, jnp.zeros(6), cur)
        for a, b in zip(new, old):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * float(jnp.max(jnp.abs(b))))


def test_clik_with_shared_kinematics_matches(setup):
    spec, qs, vs, _ = setup
    with _x64():
        p = dataclasses.replace(spec.world.clik, k0=jnp.asarray(300.0))  # a null-space term that shows
        kin = closed.robot_kinematics(spec.world.chain, qs, vs)
        for i in range(qs.shape[0]):
            obs = ctl.ClikObs(q=qs[i], v=vs[i], p_d=kin["T"][i, :3, 3] + 0.01, quat_d=jnp.array([1.0, 0, 0, 0]),
                              v_d=jnp.full(6, 0.01))
            st = ctl.ClikState(q_ref=qs[i, 7:] + 0.01)
            t0, s0 = ctl.clik(p, obs, st)
            t1, s1 = ctl.clik(p, obs, st, (kin["T"][i], kin["J"][i], kin["L"][i]))
            np.testing.assert_allclose(t1, t0, atol=1e-10)
            np.testing.assert_allclose(s1.q_ref, s0.q_ref, atol=1e-12)


def test_closed_form_manipulability_gradient(setup):
    spec, qs, _, _ = setup
    with _x64():
        r, arm = spec.world.clik.robot, spec.world.clik.arm
        for i in range(6):
            q = qs[i % 4] + 0.3 * jax.random.normal(jax.random.key(10 + i), qs[0].shape, jnp.float64)
            q = q.at[3:7].set(q[3:7] / jnp.linalg.norm(q[3:7]))  # J in n is J in <0> rotated only for a unit q
            J = d.ee_kinematics(r, q)["J"][:, 6:]
            N, g = _null_space_gradient(J)
            np.testing.assert_allclose(g, _arm.manipulability_gradient(arm, q[7:]), atol=1e-14)
            np.testing.assert_allclose(N, _arm.null_space_projector(J), atol=1e-14)
