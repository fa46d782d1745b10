"""The MJX backend (hippojax.dynamics.mjx_backend) against hippojax's exact multibody."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax.dynamics import mjx_backend as mxb
from hippojax.dynamics import multibody as mb
from hippojax.dynamics._mjcf import iauv_mjcf

# the folded MJCF's mass matrix vs hippojax's rigid + fold: the same test as the rigid
# comparison with MuJoCo C (round-off times the condition of H): the rtol 1e-8
_FOLD_RTOL = 1e-8
# Backend agreement. MJX differs from hippojax by two first-order effects: the added
# mass not folded into the MJCF acts with last step's acceleration (error ~ M_rem a_dot dt)
# and qfrc_applied is held over MuJoCo's four RK4 stages (error ~ f_dot dt). So the
# difference must halve with the step (first order) and, at dt = 4 ms over 0.2 s, stay
# below 2 % of the velocity scale (measured 0.3-0.6 %; a missing or doubled force term,
# a frame slip or an unstable feedback gives O(1) or growing errors).
_AGREEMENT_RTOL = 2e-2
_ORDER_RATIO = (0.35, 0.65)  # err(dt/2) / err(dt) for a first-order difference
_CHUNK = 50
# MuJoCo's semi-implicit Euler: first order like the two effects above, and its MJX step
# compiles in a fraction of the time of MJX's RK4 (three unrolled stages); the benchmark
# runs RK4
_INTEGRATOR = "Euler"


@pytest.fixture(scope="module")
def setup():
    robot = hv.iauv()
    rng = np.random.default_rng(0)
    q0 = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), jnp.asarray([0.2, 0.4, -0.2, 0.9, 0.1, 0.5, 0.0])])
    v0 = jnp.asarray(np.concatenate([rng.normal(scale=0.2, size=6), rng.normal(scale=0.3, size=7)]))
    tau = jnp.concatenate([jnp.asarray([3.0, 0.0, 1.0, 0.0, 0.0, 0.2]), jnp.zeros(7)])
    current = jnp.asarray([0.1, 0.05, 0.0])

    def chunk(system, carry):
        def body(c, _):
            d, a = c
            d1, a1, x1 = mxb.mjx_step(system, d, a, tau, current)
            return (d1, a1), x1

        return jax.lax.scan(body, carry, None, length=_CHUNK)

    # MJX's internals rely on NumPy-style promotion; our conftest makes it strict
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        run = jax.jit(chunk)
        init = jax.jit(lambda s, x: mxb.mjx_init(s, x, tau, current))

    def mjx_final(dt, chunks):
        system = mxb.MjxIAUV.create(robot.multibody, robot.vehicle, robot.arm, dt, integrator=_INTEGRATOR)
        with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
            carry = init(system, jnp.concatenate([q0, v0]))
            for _ in range(chunks):
                carry, xs = run(system, carry)
        return xs[-1]

    def hj_final(dt, chunks):
        x = jnp.concatenate([q0, v0])
        taus = jnp.tile(tau, (_CHUNK, 1))
        for _ in range(chunks):
            x = mb.rollout(robot.multibody, x, taus, dt, current=current)[-1]
        return x

    return robot, q0, v0, mjx_final, hj_final


def test_folded_mjcf_holds_rigid_form_added_mass(setup):
    robot, q0, _, _, _ = setup
    mp = robot.multibody
    F = jax.jit(mxb.fold_added_mass)(mp)
    model = mujoco.MjModel.from_xml_string(
        iauv_mjcf(robot.vehicle, robot.arm, g=0.0, body_inertias=np.asarray(mp.inertia_rb + F)))
    data = mujoco.MjData(model)
    data.qpos[:] = np.asarray(q0)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    R = np.asarray(jax.jit(mb.body_transforms)(mp, q0)[0][0])
    T = np.eye(13)
    T[:3, :3] = R
    M_of = jax.jit(mb.mass_matrix)
    ours = np.asarray(M_of(mp.replace(inertia_rb=mp.inertia_rb + F, added_mass=0 * mp.added_mass), q0))
    ref = T.T @ M @ T
    assert np.max(np.abs(ours - ref)) / np.max(np.abs(ref)) < _FOLD_RTOL
    # the fold is a real part of the added mass: what is left stays positive semidefinite
    rem = np.asarray(M_of(mp.replace(inertia_rb=0 * F, added_mass=mp.added_mass - F), q0))
    assert np.linalg.eigvalsh(rem).min() > -1e-12
    # the lag's per-step gain (acceleration feedback): below 1, and the fold lowers it
    radius = jax.jit(mxb.feedback_radius, static_argnums=2)
    r_fold, r_none = float(radius(mp, q0, True)), float(radius(mp, q0, False))
    assert r_fold < r_none < 1.0, (r_fold, r_none)


def _error(setup, dt, chunks):
    _, _, v0, mjx_final, hj_final = setup
    xm, xh = mjx_final(dt, chunks), hj_final(dt, chunks)
    scale = float(jnp.max(jnp.abs(v0)))
    # positions after 0.2 s: the velocity error integrated, so well inside scale * 0.2 s
    assert float(jnp.max(jnp.abs(xm[:3] - xh[:3]))) < _AGREEMENT_RTOL * scale * 0.2
    return float(jnp.max(jnp.abs(xm[14:] - xh[14:]))), scale


def test_mjx_backend_agrees_with_hippojax(setup):
    err, scale = _error(setup, 4e-3, 1)
    assert err < _AGREEMENT_RTOL * scale, (err, scale)


@pytest.mark.slow
def test_mjx_backend_difference_is_first_order(setup):
    # the fast test above runs the same path at one step size
    (e1, scale), (e2, _) = _error(setup, 4e-3, 1), _error(setup, 2e-3, 2)
    assert e1 < _AGREEMENT_RTOL * scale, (e1, scale)
    assert _ORDER_RATIO[0] < e2 / e1 < _ORDER_RATIO[1], (e1, e2)
