"""Thrusters: allocation (1.31)-(1.32), saturation, first-order lag, wrench -> thrusts.

Thrusts are forces in N along each thruster's unit direction; the body wrench is
tau = B @ thrusts. Allocation solves the least-squares problem min |B u - tau|
(min |u| among the solutions), then redistributes around saturated thrusters: the
saturated ones are frozen at their limit and the remaining wrench is re-solved
with the others, ``count`` times at most. This serves under-actuated vehicles
(FeelHippo: 4 thrusters, x y z yaw) and fully actuated ones alike.

In a batched world step the small linear solves dominate, so the same algorithm has a
table form: the least-squares matrix of every subset of free thrusters (2^n of them)
is computed once per vehicle (:func:`allocation_table`), and each iteration of
:func:`allocate_with_table` is a gather and a matrix-vector product.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hippojax.types import Array

from ._params import ThrusterParams

__all__ = ["wrench", "saturate", "lag_derivative", "lag_step", "allocate", "allocation_table", "allocate_with_table"]

# Tikhonov regularisation of the normal equations, relative to the largest diagonal
# entry of B^T B: small enough to leave the solution unchanged at float32
# resolution (1e-7), large enough to keep the masked system invertible.
_ALLOC_DAMPING = 1e-9


def wrench(tp: ThrusterParams, thrusts: Array) -> Array:
    """tau = B @ thrusts (1.31). thrusts: (n,) N -> (6,) body wrench, N and N m."""
    return tp.B @ thrusts


def saturate(tp: ThrusterParams, thrusts: Array) -> Array:
    """Clips each thrust to [thrust_min, thrust_max]. (n,) -> (n,) N."""
    return jnp.clip(thrusts, tp.thrust_min, tp.thrust_max)


def lag_derivative(tp: ThrusterParams, actual: Array, command: Array) -> Array:
    """First-order lag d(actual)/dt = (sat(command) - actual) / time_constant. (n,) N/s."""
    return (saturate(tp, command) - actual) / tp.time_constant


def lag_step(tp: ThrusterParams, actual: Array, command: Array, dt: Array | float) -> Array:
    """Exact discretisation of the lag over dt with the command held: (n,) N."""
    alpha = 1.0 - jnp.exp(-jnp.asarray(dt, actual.dtype) / tp.time_constant)
    return actual + alpha * (saturate(tp, command) - actual)


def _masked_lstsq(B: Array, r: Array, free: Array) -> Array:
    Bf = B * free[None, :]
    BtB = Bf.T @ Bf
    lam = _ALLOC_DAMPING * jnp.max(jnp.diag(B.T @ B))
    return jnp.linalg.solve(BtB + lam * jnp.eye(B.shape[1], dtype=B.dtype), Bf.T @ r) * free


def allocate(tp: ThrusterParams, tau: Array, weights: Array | None = None) -> Array:
    """Thrusts that best produce ``tau`` within the limits.

    Args:
      tp: thrusters.
      tau: (6,) desired body wrench, N and N m. Components the thrusters cannot act
        on (roll and pitch for FeelHippo) are left out by the least squares.
      weights: (6,) optional weight per wrench component (default all 1).

    Returns:
      (n,) thrusts, N, each within [thrust_min, thrust_max].
    """
    B = tp.B if weights is None else tp.B * weights[:, None]
    r = tau if weights is None else tau * weights
    n = tp.count

    def body(_, carry):
        u, free = carry
        fixed = u * (1.0 - free)
        u_free = _masked_lstsq(B, r - B @ fixed, free)
        u_new = fixed + u_free
        over = (u_new > tp.thrust_max) | (u_new < tp.thrust_min)
        free_new = free * (1.0 - over.astype(u.dtype))
        return saturate(tp, u_new), free_new

    u0 = jnp.zeros((n,), tau.dtype)
    free0 = jnp.ones((n,), tau.dtype)
    u, _ = jax.lax.fori_loop(0, n, body, (u0, free0))
    return u


def _free_masks(n: int, dtype) -> Array:
    idx = jnp.arange(2**n)
    return ((idx[:, None] >> jnp.arange(n)[None, :]) & 1).astype(dtype)  # (2^n, n), bit i = thruster i free


def allocation_table(tp: ThrusterParams, weights: Array | None = None) -> Array:
    """Least-squares matrices of every free-thruster subset, weights folded in.

    Entry k maps a wrench residual r (6,) to the free thrusts, P_k @ r, where bit i of k
    says thruster i is free. Computed once per vehicle; 2^n entries (n <= 10 sensible).

    Returns:
      (2^n, n, 6) table.
    """
    n = tp.count
    if n > 12:
        raise ValueError(f"allocation_table needs 2^n entries; n = {n} thrusters is too many, use allocate()")
    w = jnp.ones((6,), tp.B.dtype) if weights is None else weights
    B = tp.B * w[:, None]
    lam = _ALLOC_DAMPING * jnp.max(jnp.diag(B.T @ B))

    def one(free):
        Bf = B * free[None, :]
        P = jnp.linalg.solve(Bf.T @ Bf + lam * jnp.eye(n, dtype=B.dtype), Bf.T)  # (n, 6)
        return (P * free[:, None]) * w[None, :]

    return jax.vmap(one)(_free_masks(n, B.dtype))


def allocate_with_table(tp: ThrusterParams, table: Array, tau: Array) -> Array:
    """:func:`allocate` with a precomputed :func:`allocation_table` (same result, no solves).

    Args:
      tp: thrusters.  table: (2^n, n, 6) from :func:`allocation_table` with the same weights.
      tau: (6,) desired body wrench.

    Returns:
      (n,) thrusts within the limits.
    """
    n = tp.count
    bits = 2 ** jnp.arange(n)

    def body(_, carry):
        u, free = carry
        fixed = u * (1.0 - free)
        k = jnp.sum(bits * (free > 0.5).astype(bits.dtype))
        u_new = fixed + table[k] @ (tau - tp.B @ fixed)
        over = (u_new > tp.thrust_max) | (u_new < tp.thrust_min)
        return saturate(tp, u_new), free * (1.0 - over.astype(u.dtype))

    u0 = jnp.zeros((n,), tau.dtype)
    u, _ = jax.lax.fori_loop(0, n, body, (u0, jnp.ones((n,), tau.dtype)))
    return u
