"""Shared models for the multibody tests: a general Fossen vehicle (CG offset, coupled
added mass and damping) carrying the thesis arm, and the jitted functions, built once."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax.dynamics import VehicleParams
from hippojax.dynamics import arm as hj_arm
from hippojax.dynamics import multibody as mb


def _spd(rng, n, scale):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.5 * np.eye(n))


def make_vehicle(seed=1):
    rng = np.random.default_rng(seed)
    # a deliberately general vehicle: every coupling term non-zero, so a sign or
    # ordering slip between Fossen and Featherstone conventions cannot hide
    return VehicleParams.from_fossen(
        mass=25.0, r_g=(0.01, -0.005, 0.02), inertia=np.diag([0.6832, 0.5707, 1.1413]) + 0.01 * _spd(rng, 3, 1.0),
        M_A=_spd(rng, 6, 3.0), D_lin=_spd(rng, 6, 2.0), D_quad=np.abs(_spd(rng, 6, 5.0)),
        buoyancy=25.0 * 9.81 * 1.01, r_b=(0.0, 0.0, -0.015), g=9.81,
    )


def make_arm():
    # mounted front-bottom, frame <0> turned so its z axis points forward (Fig. 5.6)
    R0 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    return hj_arm.ArmParams.thesis(b_p_0=(0.15, 0.0, 0.1), b_R_0=R0)


@pytest.fixture(scope="session")
def vehicle():
    return make_vehicle()


@pytest.fixture(scope="session")
def arm():
    return make_arm()


@pytest.fixture(scope="session")
def jitted():
    """The compiled functions every test shares (one compile each per session): batched
    over states, the current always an array (zero for still water), so the 100-state
    comparisons are one call and single-state checks reuse the same executable."""
    return dict(
        M=jax.jit(jax.vmap(mb.mass_matrix, in_axes=(None, 0))),
        fd=jax.jit(jax.vmap(mb.forward_dynamics, in_axes=(None, 0, 0, 0, None))),
        ke=jax.jit(jax.vmap(mb.kinetic_energy, in_axes=(None, 0, 0))),
    )


def random_states(rng, count, n=7):
    """``count`` states stacked: q (count, 7+n), v (count, 6+n), tau (count, 6+n)."""
    qs, vs, ts = zip(*(random_state(rng, n) for _ in range(count)))
    return jnp.stack(qs), jnp.stack(vs), jnp.stack(ts)


def random_state(rng, n=7):
    qa = rng.normal(size=4)
    q = np.concatenate([rng.normal(size=3), qa / np.linalg.norm(qa), rng.uniform(-2.5, 2.5, n)])
    v = np.concatenate([rng.normal(scale=0.3, size=6), rng.normal(scale=0.8, size=n)])
    tau = np.concatenate([rng.normal(scale=5.0, size=6), rng.normal(scale=0.5, size=n)])
    return jnp.asarray(q), jnp.asarray(v), jnp.asarray(tau)


@pytest.fixture(scope="session")
def rand_state():
    return random_state


@pytest.fixture(scope="session")
def rand_states():
    return random_states
