"""The structure-of-arrays I-AUV path (``_soa``) and its Pallas kernel against ``_dynamics``.

Float64. The vector field is compared on the full 7-joint I-AUV and on the general
coupled vehicle of conftest; the rollouts, the kernel and the gradient use the first two
joints of the I-AUV (the same code paths, a quarter of the compile time on a 2-core CI).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax.dynamics import multibody as mb
from hippojax.dynamics.multibody import _soa
from hippojax.vehicles import iauv

from .conftest import make_arm, make_vehicle

# Both paths do the same float64 arithmetic in a different order (Cholesky of the same H,
# transforms applied in parts): agreement to a few hundred ulps of the largest entry.
_TOLERANCE = 1e-12
_CURRENT = jnp.asarray([0.2, -0.1, 0.05])


def _truncate(mp, k):
    """The same MultibodyParams cut after joint k (a valid, smaller chain)."""
    per_body = ("inertia_rb", "added_mass", "X_hydro", "D_lin", "D_quad", "weight", "buoyancy", "r_g", "r_b")
    return mp.replace(X_tree=mp.X_tree[:k], R_tree=mp.R_tree[:k], p_tree=mp.p_tree[:k],
                      **{f: getattr(mp, f)[:k + 1] for f in per_body})


def _states(rng, count, n):
    qa = rng.normal(size=(count, 4))
    qa /= np.linalg.norm(qa, axis=1, keepdims=True)
    x = np.concatenate([rng.normal(size=(count, 3)), qa, rng.uniform(-2.5, 2.5, (count, n)),
                        rng.normal(scale=0.3, size=(count, 6)), rng.normal(scale=0.8, size=(count, n))], axis=1)
    tau = np.concatenate([rng.normal(scale=5.0, size=(count, 6)), rng.normal(scale=0.5, size=(count, n))], axis=1)
    return jnp.asarray(x), jnp.asarray(tau)


def _rel(a, b):
    return float(jnp.max(jnp.abs(a - b)) / jnp.max(jnp.abs(b)))


@pytest.fixture(scope="module")
def small():
    """The I-AUV's first two joints, its SoA model and a jitted reference rollout."""
    mp = _truncate(iauv().multibody, 2)
    return mp, mb.MultibodySoA.from_params(mp)


@pytest.mark.parametrize("which", ["iauv", "general"])
def test_derivative_matches_dynamics(which):
    # the general vehicle is dense (every coupling non-zero): three joints keep its compile short
    mp = (iauv().multibody if which == "iauv"
          else _truncate(mb.MultibodyParams.from_vehicle_arm(make_vehicle(), make_arm()), 3))
    model = mb.MultibodySoA.from_params(mp)
    x, tau = _states(np.random.default_rng(3), 20, mp.n_joints)
    ref = jax.jit(jax.vmap(lambda xi, ti: mb.derivative(mp, xi, ti, _CURRENT)))(x, tau)
    soa = jax.jit(lambda m, X, T, c: mb.derivative_soa(m.columns(), X, T, c), compiler_options=_soa._cpu_options())
    out = mb.from_soa(soa(model, mb.to_soa(x), mb.to_soa(tau), tuple(_CURRENT)))
    assert out.shape == ref.shape
    assert _rel(out, ref) <= _TOLERANCE


def test_rollout_matches_dynamics_and_no_recompile(small):
    mp, model = small
    steps, dt = 3, 0.02
    x, tau = _states(np.random.default_rng(4), 3, mp.n_joints)
    ref = jax.jit(jax.vmap(lambda xi, ti: mb.rollout(mp, xi, jnp.tile(ti, (steps, 1)), dt, "rk4", _CURRENT)[-1]))(
        x, tau)
    out = mb.rollout_soa(model, x, tau, dt, steps, _CURRENT)
    assert _rel(out, ref) <= _TOLERANCE
    # new coefficient values, same pattern: same executable (the jit cache does not grow)
    jitted = _soa._rollout_jit()
    size = jitted._cache_size()
    heavier = model.replace(net_weight=model.net_weight * 1.1)
    out2 = mb.rollout_soa(heavier, x, tau, dt, steps, _CURRENT)
    assert jitted._cache_size() == size
    assert _rel(out2, out) > 1e-9  # the new value took effect
    baked = mb.rollout_soa(model, x, tau, dt, steps, _CURRENT, bake=True)
    assert _rel(baked, ref) <= _TOLERANCE


def test_pallas_interpret_matches_rollout_soa(small):
    mp, model = small
    steps, dt = 3, 0.02
    x, tau = _states(np.random.default_rng(5), 8, mp.n_joints)
    ref = mb.rollout_soa(model, x, tau, dt, steps, _CURRENT)
    out = mb.rollout_pallas(model, x, tau, dt, steps, _CURRENT, block=4, interpret=True)
    assert out.shape == ref.shape
    assert _rel(out, ref) <= _TOLERANCE


def test_per_vehicle_coefficients(small):
    mp, model = small
    other = mb.MultibodySoA.from_params(mp.replace(buoyancy=mp.buoyancy * 0.9, D_quad=mp.D_quad * 2.0))
    both = mb.MultibodySoA.stack([model, other])
    x, tau = _states(np.random.default_rng(6), 1, mp.n_joints)
    x2, tau2 = jnp.concatenate([x, x]), jnp.concatenate([tau, tau])
    # batch 3 and 3 steps: the single-model rollouts reuse test_rollout's executable
    x3, tau3 = jnp.concatenate([x, x, x]), jnp.concatenate([tau, tau, tau])
    out = mb.rollout_soa(both, x2, tau2, 0.02, 3, _CURRENT)
    assert _rel(out[0], mb.rollout_soa(model, x3, tau3, 0.02, 3, _CURRENT)[0]) <= _TOLERANCE
    assert _rel(out[1], mb.rollout_soa(other, x3, tau3, 0.02, 3, _CURRENT)[0]) <= _TOLERANCE


def test_gradient_matches_finite_difference(small):
    mp, model = small
    x, tau = _states(np.random.default_rng(7), 2, mp.n_joints)
    w = jnp.asarray(np.random.default_rng(8).normal(size=x.shape))

    def loss(x0, m):
        return jnp.sum(w * mb.rollout_soa(m, x0, tau, 0.02, 2, _CURRENT, remat=True))

    opts = _soa._cpu_options()
    g_x, g_m = jax.jit(jax.grad(loss, argnums=(0, 1)), compiler_options=opts)(x, model)
    f = jax.jit(loss, compiler_options=opts)
    d = jnp.asarray(np.random.default_rng(9).normal(size=x.shape))
    eps = 1e-6
    fd = (f(x + eps * d, model) - f(x - eps * d, model)) / (2 * eps)
    # central difference: error O(eps^2) ~ 1e-12 times the third derivative, plus round-off
    np.testing.assert_allclose(float(jnp.sum(g_x * d)), float(fd), rtol=1e-6)
    # the loss is nearly linear in the drag over two short steps: a larger step, less round-off
    dD, eps = model.D_quad, 1e-3
    fd_m = (f(x, model.replace(D_quad=model.D_quad + eps * dD)) - f(x, model.replace(D_quad=model.D_quad - eps * dD)))
    g_d, fd_d = float(jnp.sum(g_m.D_quad * dD)), float(fd_m / (2 * eps))
    assert abs(g_d) > 1e-8  # the drag matters here, so the check is not 0 == 0
    np.testing.assert_allclose(g_d, fd_d, rtol=1e-5)


def test_unsupported_structure_raises():
    mp = iauv().multibody
    bad = mp.added_mass.at[1, 0, 3].add(0.5)  # asymmetric added mass
    with pytest.raises(ValueError, match=r"symmetric MultibodyParams.added_mass\[1\]"):
        mb.MultibodySoA.from_params(mp.replace(added_mass=bad))
    Xh = mp.X_hydro.at[2, 0, 4].set(0.3)  # not a rigid motion transform (top-right block)
    with pytest.raises(ValueError, match=r"X_hydro\[2\] to be a rigid motion transform"):
        mb.MultibodySoA.from_params(mp.replace(X_hydro=Xh))
    with pytest.raises(ValueError, match="power of 2"):
        mb.rollout_pallas(mb.MultibodySoA.from_params(mp), jnp.zeros((2, 27)), jnp.zeros((2, 13)), 0.01, 1, block=6)
