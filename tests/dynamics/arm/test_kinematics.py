"""Arm kinematics (5.1)-(5.11) against jax.jacfwd and MuJoCo's own kinematics."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hippojax.dynamics import arm as hj_arm
from hippojax.dynamics._mjcf import arm_mjcf

# float64 round-off of a 7-factor product of 4x4 transforms is ~1e-15; MuJoCo parses the
# MJCF numbers printed with repr (exact) but rebuilds frames from quaternions: ~1e-15.
_MUJOCO_TOLERANCE = 1e-10
# jacfwd of the same float64 FK: agreement to round-off.
_JACFWD_TOLERANCE = 1e-12
# pseudo-inverse identities in float64 away from singularities (cond(J) < 1e3).
_IDENTITY_TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def arm():
    return hj_arm.ArmParams.thesis()


@pytest.fixture(scope="module")
def fns(arm):
    fk = jax.jit(hj_arm.forward_kinematics)
    jac = jax.jit(hj_arm.jacobian)
    return fk, jac


@pytest.fixture(scope="module")
def configs(arm):
    rng = np.random.default_rng(0)
    return rng.uniform(np.asarray(arm.q_min), np.asarray(arm.q_max), size=(100, 7))


def test_fk_and_jacobian_match_mujoco(arm, fns, configs):
    fk, jac = fns
    model = mujoco.MjModel.from_xml_string(arm_mjcf(arm))
    data = mujoco.MjData(model)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    err_T, err_J = 0.0, 0.0
    for q in configs:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jp, jr, sid)
        T = np.asarray(fk(arm, jnp.asarray(q)))
        J = np.asarray(jac(arm, jnp.asarray(q)))
        err_T = max(err_T, np.max(np.abs(T[:3, 3] - data.site_xpos[sid])),
                    np.max(np.abs(T[:3, :3] - data.site_xmat[sid].reshape(3, 3))))
        err_J = max(err_J, np.max(np.abs(J - np.vstack([jp, jr]))))
    assert err_T < _MUJOCO_TOLERANCE, err_T
    assert err_J < _MUJOCO_TOLERANCE, err_J


def test_jacobian_matches_jacfwd_of_fk(arm, fns, configs):
    _, jac = fns

    def twist_jac(q):
        # d p / dq, and omega from R_dot R^T = S(omega): column k = vee(dR/dq_k R^T)
        T = hj_arm.forward_kinematics(arm, q)
        dT = jax.jacfwd(hj_arm.forward_kinematics, argnums=1)(arm, q)  # (4, 4, n)
        Jp = dT[:3, 3, :]
        W = jnp.einsum("ijk,lj->kil", dT[:3, :3, :], T[:3, :3])  # (n, 3, 3) skew
        Jo = jnp.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]])
        return jnp.concatenate([Jp, Jo], axis=0)

    tj = jax.jit(twist_jac)
    for q in configs[:20]:
        q = jnp.asarray(q)
        np.testing.assert_allclose(jac(arm, q), tj(q), rtol=0, atol=_JACFWD_TOLERANCE)


@jax.jit
def _pinv_quantities(arm, q, v):
    # every quantity of the identities below in one compiled call (eagerly, the
    # hundreds of small ops each compile on their own)
    J = hj_arm.jacobian(arm, q)
    Jp = hj_arm.pinv_right(J)
    qd0 = hj_arm.null_space_rates(arm, q, jnp.zeros(6, q.dtype), jnp.asarray(1.0, q.dtype))
    return dict(
        J=J, Jp=Jp, N=hj_arm.null_space_projector(J, Jp),
        dls_tiny=hj_arm.dls_inverse(J, jnp.asarray(1e-9, q.dtype)),
        dls_big=hj_arm.dls_inverse(J, jnp.asarray(0.5, q.dtype)),
        qd=hj_arm.null_space_rates(arm, q, v, jnp.asarray(1.0, q.dtype)), qd0=qd0,
        w0=hj_arm.manipulability(arm, q), w1=hj_arm.manipulability(arm, q + 1e-3 * qd0),
    )


def test_pinv_dls_and_null_space(arm, configs):
    q = jnp.asarray(configs[3])
    v = jnp.asarray([0.1, -0.05, 0.02, 0.3, 0.0, -0.1])
    r = _pinv_quantities(arm, q, v)
    J, Jp, N = r["J"], r["Jp"], r["N"]
    np.testing.assert_allclose(J @ Jp, np.eye(6), atol=_IDENTITY_TOLERANCE)
    np.testing.assert_allclose(J @ N, np.zeros((6, 7)), atol=_IDENTITY_TOLERANCE)
    np.testing.assert_allclose(N @ N, N, atol=_IDENTITY_TOLERANCE)
    # DLS tends to the pseudo-inverse as k -> 0 and shrinks the rates as k grows
    np.testing.assert_allclose(r["dls_tiny"], Jp, atol=1e-6)
    assert float(jnp.linalg.norm(r["dls_big"] @ v)) < float(jnp.linalg.norm(Jp @ v))
    # null-space rates realise v_e exactly and the homogeneous part climbs w (5.9)
    np.testing.assert_allclose(J @ r["qd"], v, atol=_IDENTITY_TOLERANCE)
    assert float(r["w1"]) > float(r["w0"])
    np.testing.assert_allclose(J @ r["qd0"], np.zeros(6), atol=_IDENTITY_TOLERANCE)


def test_manipulability_and_gradient(arm, fns):
    _, jac = fns
    w_of = jax.jit(hj_arm.manipulability)
    q = jnp.asarray([0.3, 0.4, -0.2, 0.9, 0.1, -0.7, 0.2])
    J = jac(arm, q)
    w = w_of(arm, q)
    np.testing.assert_allclose(w, np.sqrt(np.linalg.det(np.asarray(J @ J.T))), rtol=1e-10)
    g = jax.jit(hj_arm.manipulability_gradient)(arm, q)
    e = 1e-6
    fd = np.array([(w_of(arm, q.at[k].add(e)) - w_of(arm, q.at[k].add(-e))) / (2 * e) for k in range(7)])
    # central differences: O(e^2) truncation ~1e-12 plus round-off eps/e ~1e-10
    np.testing.assert_allclose(g, fd, atol=1e-8)


def test_joint_limits_and_validation(arm):
    q = jnp.asarray([4.0, -4.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    qc = hj_arm.clamp_to_limits(arm, q)
    assert float(qc[0]) == pytest.approx(float(arm.q_max[0]))
    assert float(qc[1]) == pytest.approx(float(arm.q_min[1]))
    r = hj_arm.limit_rates(arm, qc, jnp.asarray([1.0, -1.0, 1.0, 0, 0, 0, 0]))
    np.testing.assert_array_equal(np.asarray(r), [0, 0, 1, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="q_max"):
        hj_arm.ArmParams.thesis(q_limit=-1.0)
    with pytest.raises(ValueError, match="d3"):
        hj_arm.ArmParams.thesis(d3=-0.1)


@jax.jit
def _projectors(arm, q, damping):
    J = hj_arm.jacobian(arm, q)
    N = hj_arm.null_space_projector(J)
    N_dls = hj_arm.null_space_projector(J, hj_arm.dls_inverse(J, damping))
    qd0 = hj_arm.null_space_rates(arm, q, jnp.zeros(6, q.dtype), jnp.asarray(300.0, q.dtype), damping)
    return J, N, N_dls, qd0, hj_arm.manipulability_gradient(arm, q)


# N from an orthonormal Q: round-off of a 7x6 QR, independent of cond(J)
_PROJECTOR_TOLERANCE = 1e-12


@pytest.mark.parametrize("q", [
    (0.2, 0.4, -0.2, 0.9, 0.1, 0.5, 0.0),  # ordinary posture
    (0.2, 0.4, -0.2, 0.9, 1.2, 0.02, 0.0),  # near-singular (the CLIK test's start)
    (0.0, np.pi / 2, 0.0, 0.9, 0.0, 0.0, 0.0),  # singular: axes 1 = 3 and 5 = 7 aligned
])
def test_null_space_projector_is_a_projector(arm, q):
    q = jnp.asarray(q)
    J, N, N_dls, qd0, g = (np.asarray(a) for a in _projectors(arm, q, jnp.asarray(0.02)))
    np.testing.assert_allclose(N @ N, N, atol=_PROJECTOR_TOLERANCE)
    np.testing.assert_allclose(N, N.T, atol=_PROJECTOR_TOLERANCE)
    np.testing.assert_allclose(J @ N, 0.0, atol=_PROJECTOR_TOLERANCE)
    assert np.trace(N) > 0.999  # at least the one redundant direction is kept
    s = np.linalg.svd(J, compute_uv=False)
    if s.min() < 1e-6:
        # singular: the projector above still holds; w = 0 there and sqrt(det) has no gradient
        return
    # the null-space rates of (5.8)-(5.9) move no part of the end effector, even with DLS
    np.testing.assert_allclose(J @ qd0, 0.0, atol=_PROJECTOR_TOLERANCE * max(1.0, np.abs(qd0).max()))
    # and k0 > 0 is an ascent direction of w
    assert g @ qd0 >= 0.0
    # full rank: the same projector as I - J^+ J of (5.7)-(5.8)
    np.testing.assert_allclose(N, np.eye(7) - np.linalg.pinv(J) @ J, atol=1e-9)
    # the literal I - J* J with the damped inverse is not one: it leaks into the task
    # by k^2 / (sigma^2 + k^2) on the row space (0.08 at sigma_min = 0.068, k = 0.02)
    assert np.abs(J @ N_dls).max() > 1e-3
    assert np.abs(N_dls @ N_dls - N_dls).max() > 1e-2


def test_manipulability_finite_in_float32_at_the_elbow_singularity(arm):
    """The elbow straight (q4 -> 0): sigma_min(J) ~ 1e-5, where a Cholesky of J J^T rounds
    negative in float32; w from the QR of J^T and its gradient stay finite and match float64.
    With the DH offset of joint 4 the elbow is straight at q4 = -pi/2."""
    q64 = jnp.asarray([0.3, 0.4, -0.2, -np.pi / 2 + 2e-5, 0.1, -0.7, 0.2])
    s = np.linalg.svd(np.asarray(hj_arm.jacobian(arm, q64)), compute_uv=False)
    assert s[-1] < 1e-4 * s[0]  # the case is really near-singular
    arm32 = arm.astype(jnp.float32)
    q32 = q64.astype(jnp.float32)
    w32 = hj_arm.manipulability(arm32, q32)
    g32 = hj_arm.manipulability_gradient(arm32, q32)
    assert w32.dtype == jnp.float32 and np.isfinite(float(w32)) and np.isfinite(np.asarray(g32)).all()
    w64 = float(hj_arm.manipulability(arm, q64))
    assert abs(float(w32) - w64) < 1e-3 * float(np.max(np.abs(hj_arm.manipulability_gradient(arm, q64)))) + 1e-6
