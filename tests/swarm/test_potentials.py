"""Each potential's force equals minus the autodiff gradient of its potential; signs and bounds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax.swarm import potentials as pot

# float64 autodiff vs closed form: both exact up to round-off of a few operations.
_GRAD_TOLERANCE = 1e-10

P = pot.SwarmParams.create()
R_O = jnp.asarray(1.0)

CASES = {
    "swarm": (lambda d: pot.swarm_potential(P, d), lambda d: pot.swarm_force(P, d), [0.7, 1.5, 2.5, 4.0]),
    "polygon": (lambda d: pot.polygon_potential(P, d), lambda d: pot.polygon_force(P, d), [0.5, 2.0, 3.5]),
    "collision": (lambda d: pot.collision_potential(P, d), lambda d: pot.collision_force(P, d), [0.3, 0.9]),
    "workspace": (lambda d: pot.workspace_potential(P, d), lambda d: pot.workspace_force(P, d), [1.0, 1.2, 3.0]),
    "arm_collision": (lambda d: pot.arm_collision_potential(P, d), lambda d: pot.arm_collision_force(P, d),
                      [0.1, 0.25]),
    "obstacle": (lambda d: pot.obstacle_potential(P, d, R_O), lambda d: pot.obstacle_force(P, d, R_O), [1.2, 2.0]),
    "attractive": (lambda d: pot.attractive_potential(d, jnp.asarray(0.7)),
                   lambda d: pot.attractive_force(d, jnp.asarray(0.7)), [0.5, 3.0]),
    "repulsive": (lambda d: pot.repulsive_potential(d, jnp.asarray(0.7), jnp.asarray(2.0)),
                  lambda d: pot.repulsive_force(d, jnp.asarray(0.7), jnp.asarray(2.0)), [0.5, 1.5]),
}
DIRECTION = np.array([0.48, -0.6, 0.64])  # unit, not along an axis


@pytest.mark.parametrize("name", sorted(CASES))
def test_force_is_minus_gradient(name):
    U, F, dists = CASES[name]
    for r in dists:
        delta = jnp.asarray(r * DIRECTION)
        g = jax.grad(U)(delta)
        f = F(delta)
        assert float(jnp.linalg.norm(f)) > 0, f"{name} force vanishes at d={r}: the test point is uninformative"
        np.testing.assert_allclose(np.asarray(f), -np.asarray(g), atol=_GRAD_TOLERANCE, rtol=1e-9)


def test_bounds_and_signs():
    u = jnp.asarray(DIRECTION)
    # Swarm: attracts towards G_d outside R (the printed (6.9)+(6.10) would repel), zero at R.
    assert float(pot.swarm_force(P, 3.0 * u) @ u) < 0
    np.testing.assert_allclose(np.asarray(pot.swarm_force(P, P.R * u)), 0.0, atol=1e-12)
    # Free interior with k_in = 0 (the thesis's text), push to the edge with k_in > 0.
    P0 = pot.SwarmParams.create(k_in=0.0)
    np.testing.assert_allclose(np.asarray(pot.swarm_force(P0, 1.0 * u)), 0.0, atol=0)
    assert float(pot.swarm_force(P, 1.0 * u) @ u) > 0
    # Bounded repulsions: repel inside their bound, exactly zero beyond (never attractive).
    for F, b in ((pot.polygon_force, P.d_p), (pot.collision_force, P.d_c), (pot.arm_collision_force, P.R_min)):
        assert float(F(P, 0.9 * b * u) @ u) > 0
        np.testing.assert_array_equal(np.asarray(F(P, 1.5 * b * u)), 0.0)
    assert float(pot.obstacle_force(P, (R_O + 0.5 * P.d_O) * u, R_O) @ u) > 0
    np.testing.assert_array_equal(np.asarray(pot.obstacle_force(P, (R_O + 1.1 * P.d_O) * u, R_O)), 0.0)
    # Workspace: free inside R_max, pulls towards the end effector beyond, saturated far away.
    np.testing.assert_array_equal(np.asarray(pot.workspace_force(P, 0.8 * P.R_max * u)), 0.0)
    assert float(pot.workspace_force(P, 1.1 * P.R_max * u) @ u) < 0
    np.testing.assert_allclose(float(jnp.linalg.norm(pot.workspace_force(P, 10.0 * u))), float(P.f_ws_max), rtol=1e-12)


def test_zero_distance_gives_finite_gradients():
    z = jnp.zeros(3)
    for name, (U, F, _) in CASES.items():
        assert np.all(np.isfinite(np.asarray(jax.grad(U)(z)))), name
        assert np.all(np.isfinite(np.asarray(jax.jacobian(F)(z)))), name


def test_params_validation_names_field():
    with pytest.raises(ValueError, match="R_min"):
        pot.SwarmParams.create(R_min=2.0, R_max=1.0)
    with pytest.raises(ValueError, match="d_c"):
        pot.SwarmParams.create(d_c=-1.0)
    with pytest.raises(TypeError, match="k_nope"):
        pot.SwarmParams.create(k_nope=1.0)
