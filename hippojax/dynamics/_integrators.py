"""Fixed-step integrators: euler, semi-implicit euler, rk4, dopri5.

Each takes a vector field ``f(x) -> x_dot`` (the input is held over the step, zero-order
hold) and returns the state after one step of ``dt``. dopri5 is the 5th-order
Dormand-Prince solution at a fixed step, like the thesis's MATLAB ODE5 at 1e-4 s.
The semi-implicit (symplectic) Euler needs the split of x into positions (first
``split`` entries) and velocities: it advances the velocities first and moves the
positions with the new velocities at the old positions.
"""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp

from hippojax.types import Array

__all__ = ["METHODS", "integrate"]

METHODS = ("euler", "semi_implicit_euler", "rk4", "dopri5")

# Dormand & Prince (1980), the 5th-order weights; the 7th (FSAL) stage only serves
# the embedded error estimate, which a fixed step does not use.
_DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
_DP_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)


def _combine(x: Array, dt: Array, coeffs: tuple[float, ...], ks: list[Array]) -> Array:
    acc = x
    for c, k in zip(coeffs, ks):
        if c != 0.0:
            acc = acc + (dt * c) * k
    return acc


def integrate(f: Callable[[Array], Array], x: Array, dt: Array, method: str = "rk4", split: int | None = None) -> Array:
    """One step of ``method`` for x_dot = f(x).

    Args:
      f: vector field (n,) -> (n,).
      x: (n,) state.
      dt: () step, s.
      method: one of ``METHODS``.
      split: number of position entries, for "semi_implicit_euler" (default n // 2).

    Returns:
      (n,) state at t + dt.
    """
    if method == "euler":
        return x + dt * f(x)
    if method == "semi_implicit_euler":
        s = x.shape[0] // 2 if split is None else split
        v_new = x[s:] + dt * f(x)[s:]
        x_mid = jnp.concatenate([x[:s], v_new])
        return jnp.concatenate([x[:s] + dt * f(x_mid)[:s], v_new])
    if method == "rk4":
        k1 = f(x)
        k2 = f(x + (dt / 2) * k1)
        k3 = f(x + (dt / 2) * k2)
        k4 = f(x + dt * k3)
        return x + (dt / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    if method == "dopri5":
        ks: list[Array] = []
        for a in _DP_A:
            ks.append(f(_combine(x, dt, a, ks)))
        return _combine(x, dt, _DP_B, ks)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")
