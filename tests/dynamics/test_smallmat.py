"""The elementwise small-matrix linear algebra (hippojax.dynamics.smallmat) against LAPACK, in
float64, with gradients: both the sweeps and the public functions (the library on the CPU); and
the §7.3 world step lowered for CUDA, which must make no library linear-algebra call (each would
be a batched cuSOLVER/cuBLAS kernel of its own)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from hippojax.dynamics import smallmat as sm

# float64 round-off of an n <= 24 factorisation of a well-conditioned matrix (cond ~ 10)
_TOLERANCE = 1e-12
# the sweeps and the per-platform public functions (the library on this CPU)
_IMPLS = {"sweep": (sm.cholesky_sweep, sm.solve_lower_sweep, sm.solve_upper_sweep, sm.qr_sweep),
          "public": (sm.cholesky, sm.solve_lower, sm.solve_upper, sm.qr)}


def _spd(rng, batch, n):
    X = rng.normal(size=batch + (n, n))
    return X @ np.swapaxes(X, -1, -2) + n * np.eye(n)


@pytest.mark.parametrize("impl", sorted(_IMPLS))
@pytest.mark.parametrize("n", [1, 6, 13, 24])
def test_cholesky_and_solves_match_lapack(n, impl):
    cholesky, solve_lower, solve_upper, _ = _IMPLS[impl]
    rng = np.random.default_rng(n)
    A = _spd(rng, (3,), n)
    B = rng.normal(size=(3, n, 4))
    L = np.asarray(cholesky(jnp.asarray(A)))
    np.testing.assert_allclose(L, np.linalg.cholesky(A), atol=_TOLERANCE * n)
    U = np.swapaxes(L, -1, -2)
    np.testing.assert_allclose(U @ np.asarray(solve_upper(jnp.asarray(U), jnp.asarray(B))), B, atol=_TOLERANCE * n)
    np.testing.assert_allclose(L @ np.asarray(solve_lower(jnp.asarray(L), jnp.asarray(B))), B, atol=_TOLERANCE * n)
    np.testing.assert_allclose(np.asarray(sm.cho_solve(jnp.asarray(L), jnp.asarray(B))), np.linalg.solve(A, B),
                               atol=_TOLERANCE * n)


def test_cholesky_of_an_indefinite_matrix_is_nan_not_garbage():
    A = jnp.asarray([[1.0, 2.0], [2.0, 1.0]])  # eigenvalues 3 and -1
    assert np.isnan(np.asarray(sm.cholesky_sweep(A))[1, 1])


@pytest.mark.parametrize("impl", sorted(_IMPLS))
def test_qr_is_orthonormal_and_reconstructs(impl):
    rng = np.random.default_rng(0)
    A = rng.normal(size=(5, 7, 6))
    Q, R = (np.asarray(x) for x in _IMPLS[impl][3](jnp.asarray(A)))
    np.testing.assert_allclose(Q @ R, A, atol=_TOLERANCE)
    np.testing.assert_allclose(np.swapaxes(Q, -1, -2) @ Q, np.broadcast_to(np.eye(6), (5, 6, 6)), atol=_TOLERANCE)
    assert np.all(np.tril(R, -1) == 0)
    # |R_kk| is unique (the column's distance from the span of the ones before it)
    Q_np, R_np = np.linalg.qr(A)
    np.testing.assert_allclose(np.abs(np.diagonal(R, axis1=-2, axis2=-1)),
                               np.abs(np.diagonal(R_np, axis1=-2, axis2=-1)), atol=_TOLERANCE)
    # the same sign convention as LAPACK's geqrf, so the sweep and the library agree entry by entry
    Q_s, R_s = (np.asarray(x) for x in sm.qr_sweep(jnp.asarray(A)))
    np.testing.assert_allclose(R_s, R_np, atol=_TOLERANCE)
    np.testing.assert_allclose(Q_s, Q_np, atol=_TOLERANCE)


def test_qr_of_a_rank_deficient_matrix_stays_finite():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(7, 6))
    A[:, 3] = 2 * A[:, 1]
    Q, R = (np.asarray(x) for x in sm.qr_sweep(jnp.asarray(A)))
    assert np.all(np.isfinite(Q)) and np.all(np.isfinite(R))
    np.testing.assert_allclose(Q @ R, A, atol=_TOLERANCE)
    assert abs(R[3, 3]) < 1e-12


def test_gradients():
    rng = np.random.default_rng(2)
    X = jnp.asarray(rng.normal(size=(5, 5)))
    b = jnp.asarray(rng.normal(size=(5, 2)))
    def solve(X):
        L = sm.cholesky_sweep(X @ X.T + 5 * jnp.eye(5))
        return sm.solve_upper_sweep(L.T, sm.solve_lower_sweep(L, b))

    check_grads(solve, (X,), order=1, modes=["fwd", "rev"])
    check_grads(lambda A: sm.qr_sweep(A)[1], (jnp.asarray(rng.normal(size=(7, 6))),), order=1, modes=["fwd", "rev"])
    check_grads(lambda X: sm.cho_solve(sm.cholesky(X @ X.T + 5 * jnp.eye(5)), b), (X,), order=1, modes=["fwd", "rev"])
    g = jax.grad(lambda X: jnp.sum(solve(X)))(X)
    g_ref = jax.grad(lambda X: jnp.sum(jnp.linalg.solve(X @ X.T + 5 * jnp.eye(5), b)))(X)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), atol=_TOLERANCE)


def test_transport_step_lowered_for_cuda_makes_no_library_linear_algebra_call():
    import re

    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    spec = sc.transport_7_3(duration=0.1, dtype=jnp.float32)
    s0 = sim.stack([sim.transport_init(spec.world, spec.qs0, spec.key)] * 2)
    f = jax.jit(jax.vmap(lambda s: sim.transport_step(spec.world, s)[0].x))
    cuda = jax.export.export(f, platforms=["cuda"])(s0).mlir_module()
    cpu = jax.export.export(f, platforms=["cpu"])(s0).mlir_module()
    pattern = r"custom_call @\w*(?:cusolver|cublas|lapack)\w*|stablehlo\.(?:triangular_solve|cholesky)\b"
    assert re.search(pattern, cpu)  # the check sees library calls where there are some (the CPU's)
    assert not re.search(pattern, cuda), sorted(set(re.findall(pattern, cuda)))
