"""Linear algebra of small matrices (n <= ~30) as plain elementwise code, for huge batches.

``jnp.linalg.cholesky``, ``solve``, ``qr`` and ``solve_triangular`` lower to one library call
each (LAPACK on the CPU, cuSOLVER / cuBLAS batched kernels on the GPU). A batched call on
millions of 6x6 or 13x13 matrices is a kernel of its own that XLA cannot fuse with its
neighbours, and the batched library kernels are tuned for fewer, larger matrices. The functions
here write the same factorisations as Python-unrolled column (or row) sweeps of multiplies and
sums over the trailing matrix axes: under ``vmap`` they become elementwise and reduce fusions over
the batch, which XLA fuses with the code around them, and they are differentiable by ordinary
autodiff. One sweep step per column keeps the traced program small (n steps, not n^2 scalars).

Every function takes leading batch axes (``...``) as well as being vmappable. They assume what
their names say (symmetric positive definite for the Cholesky, full column rank for the QR) and
do not pivot: use them where the structure guarantees it (mass matrices, J H^-1 J^T of a full-rank
constraint Jacobian, damped normal equations), not for general solves.

On the CPU the sweeps buy nothing (LAPACK on a 13x13 matrix is as fast) and cost compile time
(the §7.3 loop compiled in 43 s instead of 23 s on a 2-core CPU), so :func:`cholesky`,
:func:`solve_lower`, :func:`solve_upper`, :func:`cho_solve` and :func:`qr` choose per platform
at lowering (``jax.lax.platform_dependent``): the library call on the CPU, the sweep elsewhere.
The sweeps themselves are ``cholesky_sweep`` etc., tested against the library in float64.

Measured on one H100, the §7.3 closed loop at 1e4 scenarios in float32
(``benchmarks/gpu_profile_t73.py``): with the library calls (fe02db8) the cuSOLVER/cuBLAS kernels
and their copies (batched potrf, trsm, getrf, the Householder product) took 36 % of the device
time and the loop ran at 1.43e7 I-AUV-steps/s; with the sweeps (and the Woodbury Schur solve of
:mod:`hippojax.dynamics.multibody._closed`, d1af0e0) at 2.05e7.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hippojax.types import Array

__all__ = ["cholesky", "cho_solve", "solve_lower", "solve_upper", "qr", "matmul", "cholesky_sweep",
           "solve_lower_sweep", "solve_upper_sweep", "qr_sweep"]


def matmul(a: Array, b: Array) -> Array:
    """a @ b for (..., m, k) x (..., k, n) as a multiply and a sum (a fusible reduce, not a GEMM)."""
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def cholesky_sweep(A: Array) -> Array:
    """Lower Cholesky factor L (..., n, n) of a symmetric positive definite A (..., n, n), L L^T = A.

    Reads A's lower triangle only. Not pivoted: a matrix that is not positive definite gives NaN
    on the diagonal (as ``jnp.linalg.cholesky``)."""
    n = A.shape[-1]
    cols: list[Array] = []  # column j of L, rows j..n-1
    for j in range(n):
        s = A[..., j:, j]
        if j:
            Lj = jnp.stack([c[..., j - k:] for k, c in enumerate(cols)], axis=-1)  # (..., n-j, j): L[j:, :j]
            s = s - jnp.sum(Lj * Lj[..., :1, :], axis=-1)
        d = jnp.sqrt(s[..., 0])
        cols.append(jnp.concatenate([d[..., None], s[..., 1:] / d[..., None]], axis=-1))
    zeros = jnp.zeros(A.shape[:-2], A.dtype)
    return jnp.stack([jnp.concatenate([jnp.broadcast_to(zeros[..., None], A.shape[:-2] + (j,)), c], axis=-1)
                      if j else c for j, c in enumerate(cols)], axis=-1)


def solve_lower_sweep(L: Array, B: Array) -> Array:
    """X (..., n, m) with L X = B, L (..., n, n) lower triangular (forward substitution)."""
    n = L.shape[-1]
    rows: list[Array] = []
    for i in range(n):
        r = B[..., i, :]
        if i:
            r = r - jnp.sum(L[..., i, :i, None] * jnp.stack(rows, axis=-2), axis=-2)
        rows.append(r / L[..., i, i, None])
    return jnp.stack(rows, axis=-2)


def solve_upper_sweep(U: Array, B: Array) -> Array:
    """X (..., n, m) with U X = B, U (..., n, n) upper triangular (back substitution)."""
    n = U.shape[-1]
    rows: list[Array] = []  # rows n-1, n-2, ... of X
    for i in range(n - 1, -1, -1):
        r = B[..., i, :]
        if rows:
            r = r - jnp.sum(U[..., i, i + 1:, None] * jnp.stack(rows[::-1], axis=-2), axis=-2)
        rows.append(r / U[..., i, i, None])
    return jnp.stack(rows[::-1], axis=-2)


def qr_sweep(A: Array) -> tuple[Array, Array]:
    """Reduced QR of a tall A (..., m, n), m >= n, by Householder reflections: Q (..., m, n) with
    orthonormal columns, R (..., n, n) upper triangular, A = Q R.

    The reflector of column k maps it onto -sign(a_kk) |a_k| e_k (the cancellation-free sign), so
    R's diagonal may be negative; |R_kk| is the k-th column's distance from the span of the ones
    before it. A zero column gives a zero reflector (R_kk = 0), never a NaN: the square root takes
    a floor of the dtype's smallest normal number."""
    m, n = A.shape[-2], A.shape[-1]
    tiny = jnp.finfo(A.dtype).tiny
    cols = [A[..., :, j] for j in range(n)]  # working columns (..., m)
    vs, betas, diag = [], [], []
    for k in range(n):
        x = cols[k][..., k:]
        sq = jnp.sum(x * x, axis=-1)
        norm = jnp.sqrt(jnp.maximum(sq, tiny))
        sign = jnp.where(x[..., 0] >= 0, 1.0, -1.0).astype(A.dtype)
        alpha = -sign * norm
        v = jnp.concatenate([(x[..., 0] - alpha)[..., None], x[..., 1:]], axis=-1)
        vtv = jnp.sum(v * v, axis=-1)
        beta = jnp.where(vtv > tiny, 2.0 / jnp.maximum(vtv, tiny), 0.0)
        vs.append(v)
        betas.append(beta)
        diag.append(jnp.where(sq > 0, alpha, 0.0))
        for j in range(k + 1, n):
            c = cols[j][..., k:]
            c = c - (beta * jnp.sum(v * c, axis=-1))[..., None] * v
            cols[j] = jnp.concatenate([cols[j][..., :k], c], axis=-1)
    zeros = jnp.zeros(A.shape[:-2], A.dtype)
    R = jnp.stack([jnp.stack([cols[j][..., i] if i < j else (diag[j] if i == j else zeros) for j in range(n)],
                             axis=-1) for i in range(n)], axis=-2)
    # Q = H_0 H_1 ... H_{n-1} [e_0 .. e_{n-1}]: apply the reflectors to each unit column, last first
    qcols = []
    eye = jnp.eye(m, n, dtype=A.dtype)
    for j in range(n):
        q = jnp.broadcast_to(eye[:, j], A.shape[:-2] + (m,))
        for k in range(min(j, n - 1), -1, -1):  # H_k leaves e_j alone for k > j
            t = q[..., k:]
            t = t - (betas[k] * jnp.sum(vs[k] * t, axis=-1))[..., None] * vs[k]
            q = jnp.concatenate([q[..., :k], t], axis=-1)
        qcols.append(q)
    return jnp.stack(qcols, axis=-1), R


# --- the public functions: the library call on the CPU, the sweep elsewhere (module doc) ------------


def _tri_lib(lower: bool):
    return lambda T, B: jax.lax.linalg.triangular_solve(T, B, left_side=True, lower=lower)


def cholesky(A: Array) -> Array:
    """Lower Cholesky factor of a symmetric positive definite A (..., n, n) (:func:`cholesky_sweep`)."""
    return jax.lax.platform_dependent(A, cpu=jnp.linalg.cholesky, default=cholesky_sweep)


def solve_lower(L: Array, B: Array) -> Array:
    """X (..., n, m) with L X = B, L lower triangular (:func:`solve_lower_sweep`)."""
    return jax.lax.platform_dependent(L, B, cpu=_tri_lib(True), default=solve_lower_sweep)


def solve_upper(U: Array, B: Array) -> Array:
    """X (..., n, m) with U X = B, U upper triangular (:func:`solve_upper_sweep`)."""
    return jax.lax.platform_dependent(U, B, cpu=_tri_lib(False), default=solve_upper_sweep)


def cho_solve(L: Array, B: Array) -> Array:
    """X (..., n, m) with L L^T X = B, from the lower Cholesky factor L (..., n, n)."""
    return solve_upper(jnp.swapaxes(L, -1, -2), solve_lower(L, B))


def qr(A: Array) -> tuple[Array, Array]:
    """Reduced QR of a tall A (..., m, n) (:func:`qr_sweep`; LAPACK's geqrf uses the same sign
    convention, so both give the same Q and R up to round-off)."""
    return jax.lax.platform_dependent(A, cpu=lambda A: tuple(jnp.linalg.qr(A)), default=qr_sweep)
