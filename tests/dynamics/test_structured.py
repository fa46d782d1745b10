"""The structured fast path and its Pallas kernel compute the general core's physics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hippojax as hj
from hippojax.dynamics._pallas import rollout_pallas
from hippojax.dynamics._structured import StructuredVehicle, rollout_soa

_TOLERANCE = 1e-12  # float64: the same arithmetic reordered; observed 6e-16 after 20 steps


@pytest.fixture(scope="module")
def setup():
    p = hj.vehicles.feelhippo()
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    x0 = jax.random.uniform(k1, (37, 12), minval=-0.5, maxval=0.5)
    tau = jax.random.uniform(k2, (37, 6), minval=-3.0, maxval=3.0)
    general = jax.vmap(lambda x, t: hj.dynamics.rollout(p, x, jnp.tile(t, (20, 1)), 0.05)[-1])(x0, tau)
    return p, StructuredVehicle.from_params(p), x0, tau, general


def test_structured_equals_general(setup):
    p, sv, x0, tau, general = setup
    np.testing.assert_allclose(rollout_soa(sv, x0, tau, 0.05, 20), general, atol=_TOLERANCE)


def test_pallas_kernel_equals_general(setup):
    # interpret mode runs the very kernel body on the CPU; N = 37 is not a multiple of
    # the block, so the padding path is exercised too
    p, sv, x0, tau, general = setup
    out = rollout_pallas(sv, x0, tau, 0.05, 20, block=16, interpret=True)
    np.testing.assert_allclose(out, general, atol=_TOLERANCE)


def test_per_vehicle_parameters(setup):
    p, sv, x0, tau, _ = setup
    scales = jnp.linspace(0.5, 2.0, x0.shape[0])
    sweep = hj.types.replace(sv, d_quad=sv.d_quad[:, None] * scales[None, :])
    out = rollout_soa(sweep, x0, tau, 0.05, 20)
    for i in (0, 17, 36):
        pi = p.replace(D_quad=p.D_quad * scales[i])
        ref = hj.dynamics.rollout(pi, x0[i], jnp.tile(tau[i], (20, 1)), 0.05)[-1]
        np.testing.assert_allclose(out[i], ref, atol=_TOLERANCE)


def test_structure_is_checked():
    p = hj.vehicles.feelhippo()
    with pytest.raises(ValueError, match="CG at the body origin"):
        StructuredVehicle.from_params(p.replace(r_g=jnp.array([0.0, 0.0, 0.01])))
    with pytest.raises(ValueError, match="diagonal M"):
        StructuredVehicle.from_params(p.replace(M_A=p.M_A.at[0, 4].set(0.5).at[4, 0].set(0.5)))


def test_gradient_through_structured_path(setup):
    p, sv, x0, tau, _ = setup
    x0, tau = x0[:4], tau[:4]
    loss = lambda x: jnp.sum(rollout_soa(sv, x, tau, 0.05, 5, remat=True) ** 2)  # noqa: E731
    ref = lambda x: jnp.sum(  # noqa: E731
        jax.vmap(lambda a, t: hj.dynamics.rollout(p, a, jnp.tile(t, (5, 1)), 0.05, check=False)[-1])(x, tau) ** 2)
    np.testing.assert_allclose(jax.grad(loss)(x0), jax.grad(ref)(x0), rtol=1e-10, atol=1e-12)
