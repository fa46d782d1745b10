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


def test_mass_matrix_and_qacc_match_mujoco(vehicle, arm, rigid, jitted, rand_state):
    model = mujoco.MjModel.from_xml_string(iauv_mjcf(vehicle, arm))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    Mmj = np.zeros((model.nv, model.nv))
    worst_M, worst_a = 0.0, 0.0
    for _ in range(100):
        q, v, tau = rand_state(rng)
        R = np.asarray(rotation_matrix_from_quat(q[3:7]))
        T = np.eye(13)
        T[:3, :3] = R  # MuJoCo's free joint: world-frame linear velocity, body-frame angular
        data.qpos[:] = np.asarray(q)
        data.qvel[:] = T @ np.asarray(v)
        # the conjugate force of that velocity: world-frame force, body-frame torque
        data.qfrc_applied[:] = np.concatenate([R @ np.asarray(tau[:3]), np.asarray(tau[3:])])
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, Mmj)
        M_ours = np.asarray(jitted["M"](rigid, q))
        M_ref = T.T @ Mmj @ T
        worst_M = max(worst_M, np.max(np.abs(M_ours - M_ref)) / np.max(np.abs(M_ref)))
        vd = np.asarray(jitted["fd"](rigid, q, v, tau))
        u, w = np.asarray(v[:3]), np.asarray(v[3:6])
        vd_ref = np.concatenate([R.T @ data.qacc[:3] - np.cross(w, u), data.qacc[3:]])
        worst_a = max(worst_a, np.max(np.abs(vd - vd_ref)) / np.max(np.abs(vd_ref)))
    assert worst_M < _MUJOCO_RTOL, worst_M
    assert worst_a < _MUJOCO_RTOL, worst_a


def test_single_body_equals_fossen_core(vehicle, jitted, rand_state):
    single = mb.MultibodyParams.from_vehicle_arm(vehicle, None)
    rng = np.random.default_rng(3)
    current = jnp.asarray([0.3, -0.2, 0.05])
    core = jax.jit(lambda R, nu, tau, c: accel_R(vehicle, R, nu, tau, c))
    for k in range(10):
        q, v, tau = rand_state(rng, n=0)
        c = None if k % 2 else current
        ours = jitted["fd"](single, q, v, tau, c)
        ref = core(rotation_matrix_from_quat(q[3:7]), v, tau, c)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=_CORE_TOLERANCE * max(1.0, float(jnp.max(jnp.abs(ref)))))


def test_mass_matrix_is_symmetric_positive_definite(vehicle, arm, jitted, rand_state):
    mp = mb.MultibodyParams.from_vehicle_arm(vehicle, arm)
    q, _, _ = rand_state(np.random.default_rng(5))
    H = np.asarray(jitted["M"](mp, q))
    np.testing.assert_allclose(H, H.T, atol=1e-12)
    assert np.linalg.eigvalsh(H).min() > 0
    # the added mass raises every direction's inertia
    H0 = np.asarray(jitted["M"](mb.MultibodyParams.from_vehicle_arm(vehicle, arm, added_mass=False), q))
    assert np.linalg.eigvalsh(H - H0).min() > -1e-12


# RK4's energy error per unit time is O(dt^4 |v|^5 / L^4); at dt = 2 ms and |v| ~ 0.3
# it stays ~1e-10 over the run, two orders inside the 1e-8.
_ENERGY_RTOL = 1e-8


def test_kinetic_energy_with_added_mass_is_conserved(vehicle, arm, jitted):
    mp = mb.MultibodyParams.from_vehicle_arm(vehicle, arm, fluid=False, gravity=False)
    rng = np.random.default_rng(11)
    qa = rng.normal(size=4)
    q0 = np.concatenate([np.zeros(3), qa / np.linalg.norm(qa), rng.uniform(-1, 1, 7)])
    v0 = np.concatenate([rng.normal(scale=0.2, size=6), rng.normal(scale=0.4, size=7)])
    x0 = jnp.asarray(np.concatenate([q0, v0]))
    steps = 10_000
    xs = mb.rollout(mp, x0, jnp.zeros((steps, 13)), 2e-3)
    nq = mp.nq
    E = jax.jit(jax.vmap(lambda x: mb.kinetic_energy(mp, x[:nq], x[nq:])))(xs[:: steps // 10])
    E = np.asarray(E)
    drift = np.max(np.abs(E - E[0])) / E[0]
    assert drift < _ENERGY_RTOL, drift
    # the run really moved: the arm swung and the added mass mattered
    assert float(jnp.max(jnp.abs(xs[-1, 7:14] - xs[0, 7:14]))) > 0.1
    E_rigid = mb.kinetic_energy(mb.MultibodyParams.from_vehicle_arm(vehicle, arm, added_mass=False),
                                x0[:nq], x0[nq:])
    assert float(E_rigid) < 0.9 * float(E[0])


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


def test_no_recompilation_when_values_change(vehicle, arm, rand_state):
    traces = []

    @jax.jit
    def fd(mp, q, v, tau):
        traces.append(1)
        return mb.forward_dynamics(mp, q, v, tau)

    q, v, tau = rand_state(np.random.default_rng(4))
    a = fd(mb.MultibodyParams.from_vehicle_arm(vehicle, arm), q, v, tau)
    b = fd(mb.MultibodyParams.from_vehicle_arm(vehicle, arm, added_mass=False, fluid=False), q, v * 2, tau)
    assert len(traces) == 1
    assert not np.allclose(a, b)
