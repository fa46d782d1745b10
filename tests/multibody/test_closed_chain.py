"""Closed chain (§7.3): 4 I-AUVs rigidly holding one object, DAE (5.15) + Baumgarte."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax.vehicles as hv
from hippojax.dynamics import VehicleParams, quat_from_euler, rotation_matrix
from hippojax.dynamics import multibody as mb
from hippojax.dynamics.multibody import closed

# the bound on the grasp drift (position part of psi), m
_DRIFT_TOLERANCE = 1e-6
K = 4


def _setup():
    robot = hv.iauv().multibody
    # assumed object: a 0.6 x 0.6 x 0.1 m box of 40 kg/m^3 net weight in water, with a
    # plate's added mass (heave large) and drag; its own hydrodynamics
    m_o = 20.0
    obj = mb.MultibodyParams.from_vehicle_arm(VehicleParams.from_fossen(
        mass=m_o, r_g=(0, 0, 0), inertia=np.diag([0.62, 0.62, 1.2]), M_A=np.diag([2.0, 2.0, 60.0, 1.5, 1.5, 0.2]),
        D_lin=np.diag([2.0, 2.0, 10.0, 0.5, 0.5, 0.5]), D_quad=np.diag([10.0, 10.0, 100.0, 1.0, 1.0, 1.0]),
        buoyancy=m_o * 9.81 * 0.98, r_b=(0, 0, -0.01), g=9.81))
    q_arm = jnp.asarray([0.2, 0.4, -0.2, 0.9, 0.1, 0.5, 0.0])
    qs, taus = [], []
    for k in range(K):
        yaw = k * np.pi / 2
        d = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        p = -0.45 * d
        quat = quat_from_euler(jnp.asarray([0.0, 0.0, yaw]))
        qs.append(jnp.concatenate([jnp.asarray(p), quat, q_arm]))
        R = rotation_matrix(jnp.asarray([0.0, 0.0, yaw]))
        # all four push the group along n's x axis and compensate their net buoyancy
        f_n = jnp.asarray([3.0, 0.0, 0.0])
        taus.append(jnp.concatenate([R.T @ f_n, jnp.zeros(3), jnp.zeros(7)]))
    qs, taus = jnp.stack(qs), jnp.stack(taus)
    T = jax.vmap(lambda q: mb.end_effector_pose(robot, q))(qs)
    q_obj = jnp.concatenate([jnp.mean(T[:, :3, 3], axis=0), jnp.asarray([1.0, 0, 0, 0])])
    R_g, p_g = closed.grasps_from(robot, qs, q_obj)
    cc = closed.ClosedChain(robot=robot, obj=obj, R_g=R_g, p_g=p_g, alpha=jnp.asarray(10.0), beta=jnp.asarray(10.0))
    x0 = jnp.concatenate([jnp.concatenate([qs, jnp.zeros((K, 13))], axis=1).reshape(-1), q_obj, jnp.zeros(6)])
    return cc, x0, taus, jnp.zeros(6)


@pytest.fixture(scope="module")
def chain():
    return _setup()


def _run(chain, steps):
    cc, x0, taus, tau_obj = chain
    x, drift = closed.rollout(cc, x0, taus, tau_obj, jnp.asarray(1e-3), steps, jnp.asarray([0.05, 0.02, 0.0]))
    return x, np.asarray(drift), x0


def _check(chain, x, drift, x0, min_travel):
    cc = chain[0]
    assert np.all(np.isfinite(np.asarray(x)))
    assert drift.max() < _DRIFT_TOLERANCE, drift.max()
    o = K * 27
    travel = float(jnp.linalg.norm(x[o: o + 3] - x0[o: o + 3]))
    assert travel > min_travel, travel  # the object really moved
    # the grasp wrenches are what hold it: constraint velocity stays ~0 too
    qs = x[:o].reshape(K, 27)
    Jv = closed.constraint_velocity(cc, qs[:, :14], qs[:, 14:], x[o: o + 7], x[o + 7:])
    assert float(jnp.max(jnp.abs(Jv))) < 1e-5


def test_closed_chain_holds_while_object_moves(chain):
    x, drift, x0 = _run(chain, 500)
    _check(chain, x, drift, x0, 1e-3)


@pytest.mark.slow
def test_closed_chain_holds_1e4_steps(chain):
    x, drift, x0 = _run(chain, 10_000)
    _check(chain, x, drift, x0, 0.05)
