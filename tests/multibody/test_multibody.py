"""Multibody I-AUV dynamics: against MuJoCo C, the Fossen core, energy, gradients."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from jax.test_util import check_grads

from hippojax.dynamics import accel_R, rotation_matrix_from_quat
from hippojax.dynamics import multibody as mb
from hippojax.dynamics._mjcf import iauv_mjcf

# MuJoCo C computes in float64 with a different algorithm (its own CRB/RNE over
# com-based quantities); agreement is round-off times the condition of H (~1e4): the
# issue's rtol 1e-8.
_MUJOCO_RTOL = 1e-8
# the single-body multibody and the Fossen core are the same equations rearranged
# (Galilean shift of C_RB): float64 round-off only.
_CORE_TOLERANCE = 1e-10


@pytest.fixture(scope="module")
def rigid(vehicle, arm):
    return mb.MultibodyParams.from_vehicle_arm(vehicle, arm, added_mass=False, fluid=False)


_STILL = jnp.zeros(3)  # no current: the shared compiled functions always take one
# every batched call uses this many states: one executable per compiled function
_BATCH = 100


def test_mass_matrix_and_qacc_match_mujoco(vehicle, arm, rigid, jitted, rand_states):
    model = mujoco.MjModel.from_xml_string(iauv_mjcf(vehicle, arm))
    data = mujoco.MjData(model)
    Q, V, TAU = rand_states(np.random.default_rng(7), _BATCH)
    # all 100 states in one batched call of each compiled function
    M_all = np.asarray(jitted["M"](rigid, Q))
    vd_all = np.asarray(jitted["fd"](rigid, Q, V, TAU, _STILL))
    Mmj = np.zeros((model.nv, model.nv))
    worst_M, worst_a = 0.0, 0.0
    for q, v, tau, M_ours, vd in zip(np.asarray(Q), np.asarray(V), np.asarray(TAU), M_all, vd_all):
        R = np.asarray(rotation_matrix_from_quat(jnp.asarray(q[3:7])))
        T = np.eye(13)
        T[:3, :3] = R  # MuJoCo's free joint: world-frame linear velocity, body-frame angular
        data.qpos[:] = q
        data.qvel[:] = T @ v
        # the conjugate force of that velocity: world-frame force, body-frame torque
        data.qfrc_applied[:] = np.concatenate([R @ tau[:3], tau[3:]])
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, Mmj)
        M_ref = T.T @ Mmj @ T
        worst_M = max(worst_M, np.max(np.abs(M_ours - M_ref)) / np.max(np.abs(M_ref)))
        u, w = v[:3], v[3:6]
        vd_ref = np.concatenate([R.T @ data.qacc[:3] - np.cross(w, u), data.qacc[3:]])
        worst_a = max(worst_a, np.max(np.abs(vd - vd_ref)) / np.max(np.abs(vd_ref)))
    assert worst_M < _MUJOCO_RTOL, worst_M
    assert worst_a < _MUJOCO_RTOL, worst_a


def test_single_body_equals_fossen_core(vehicle, jitted, rand_states):
    single = mb.MultibodyParams.from_vehicle_arm(vehicle, None)
    Q, V, TAU = rand_states(np.random.default_rng(3), 10, n=0)
    core = jax.jit(jax.vmap(lambda q, nu, tau, c: accel_R(vehicle, rotation_matrix_from_quat(q[3:7]), nu, tau, c),
                            in_axes=(0, 0, 0, None)))
    for c in (_STILL, jnp.asarray([0.3, -0.2, 0.05])):
        ours = jitted["fd"](single, Q, V, TAU, c)
        ref = core(Q, V, TAU, c)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=_CORE_TOLERANCE * max(1.0, float(jnp.max(jnp.abs(ref)))))
    # and the multibody code's own no-current branch is the same equations
    plain = jax.jit(jax.vmap(lambda q, v, t: mb.forward_dynamics(single, q, v, t)))(Q, V, TAU)
    np.testing.assert_allclose(plain, core(Q, V, TAU, _STILL), rtol=0,
                               atol=_CORE_TOLERANCE * max(1.0, float(jnp.max(jnp.abs(plain)))))


def test_mass_matrix_is_symmetric_positive_definite(vehicle, arm, jitted, rand_states):
    mp = mb.MultibodyParams.from_vehicle_arm(vehicle, arm)
    Q, _, _ = rand_states(np.random.default_rng(5), _BATCH)
    H = np.asarray(jitted["M"](mp, Q))
    np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), atol=1e-12)
    assert np.linalg.eigvalsh(H).min() > 0
    # the added mass raises every direction's inertia
    H0 = np.asarray(jitted["M"](mb.MultibodyParams.from_vehicle_arm(vehicle, arm, added_mass=False), Q))
    assert np.linalg.eigvalsh(H - H0).min() > -1e-12


# RK4's energy error per unit time is O(dt^4 |v|^5 / L^4); at dt = 2 ms and |v| ~ 0.3
# it stays ~1e-10 over the run, two orders inside the 1e-8.
_ENERGY_RTOL = 1e-8
# the rollout is run in chunks of this many steps: the same compiled scan as the
# I-AUV hover test (test_iauv.py), so the energy tests add no compile of their own
_CHUNK = 50


def _energy_run(vehicle, arm, jitted, steps):
    mp = mb.MultibodyParams.from_vehicle_arm(vehicle, arm, fluid=False, gravity=False)
    rng = np.random.default_rng(11)
    qa = rng.normal(size=4)
    q0 = np.concatenate([np.zeros(3), qa / np.linalg.norm(qa), rng.uniform(-1, 1, 7)])
    v0 = np.concatenate([rng.normal(scale=0.2, size=6), rng.normal(scale=0.4, size=7)])
    x = jnp.asarray(np.concatenate([q0, v0]))
    zeros = jnp.zeros((_CHUNK, 13))
    xs = [x]
    for _ in range(steps // _CHUNK):
        x = mb.rollout(mp, x, zeros, 2e-3)[-1]
        xs.append(x)
    xs = jnp.stack(xs)
    nq = mp.nq
    E = np.asarray(jitted["ke"](mp, xs[:, :nq], xs[:, nq:]))
    rigid = mp.replace(added_mass=jnp.zeros_like(mp.added_mass))
    E_rigid = np.asarray(jitted["ke"](rigid, xs[:, :nq], xs[:, nq:]))
    return xs, E, E_rigid


def _check_energy(xs, E, E_rigid, min_swing):
    drift = np.max(np.abs(E - E[0])) / E[0]
    assert drift < _ENERGY_RTOL, drift
    # the run really moved: the arm swung and the added mass mattered
    assert float(jnp.max(jnp.abs(xs[-1, 7:14] - xs[0, 7:14]))) > min_swing
    assert E_rigid[0] < 0.9 * E[0]
    # the tolerance discriminates: the rigid bodies alone trade energy with the fluid
    # along this run by orders of magnitude more than the bound, so a model that lost
    # the fluid's share (added mass outside the inertia, a wrong C_A) would fail it
    assert np.max(np.abs(E_rigid - E_rigid[0])) / E_rigid[0] > 1e3 * _ENERGY_RTOL


def test_kinetic_energy_with_added_mass_is_conserved(vehicle, arm, jitted):
    # 2000 rk4 steps (4 s): the exchange between rigid and fluid energy is already large
    _check_energy(*_energy_run(vehicle, arm, jitted, 2_000), min_swing=0.02)


@pytest.mark.slow
def test_kinetic_energy_conserved_1e4_steps(vehicle, arm, jitted):
    # the 1e4 steps; the fast test above covers the same path at 2000
    _check_energy(*_energy_run(vehicle, arm, jitted, 10_000), min_swing=0.1)


# check_grads compares with central differences of step 1e-4 in float64 (its defaults):
# truncation ~1e-8 relative; its own default tolerance for float64 is 1e-5.
_GRAD_TOLERANCE = 1e-5


def test_check_grads_through_forward_dynamics(vehicle, arm, rand_state):
    mp = mb.MultibodyParams.from_vehicle_arm(vehicle, arm)
    q, v, tau = rand_state(np.random.default_rng(2))
    current = jnp.asarray([0.2, 0.1, 0.0])

    # a scale on every body's added mass: a perturbation of the raw (8, 6, 6) entries
    # of 1e-4 would make the wrist links' tiny (1e-5 kg m^2) inertias indefinite
    def f(v, tau, scale):
        return mb.forward_dynamics(mp.replace(added_mass=scale * mp.added_mass), q, v, tau, current)

    check_grads(jax.jit(f), (v, tau, jnp.asarray(1.0)), order=1, modes=("rev",),
                atol=_GRAD_TOLERANCE, rtol=_GRAD_TOLERANCE)


def test_no_recompilation_when_values_change(vehicle, arm, jitted, rand_states):
    fd = jitted["fd"]
    Q, V, TAU = rand_states(np.random.default_rng(4), _BATCH)
    a = fd(mb.MultibodyParams.from_vehicle_arm(vehicle, arm), Q, V, TAU, _STILL)
    size = fd._cache_size()
    b = fd(mb.MultibodyParams.from_vehicle_arm(vehicle, arm, added_mass=False, fluid=False), Q, V * 2, TAU,
           jnp.asarray([0.1, 0.0, 0.0]))
    assert fd._cache_size() == size
    assert not np.allclose(a, b)
