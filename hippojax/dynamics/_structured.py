"""Structured fast path: diagonal M, CG at the origin, diagonal damping, component-wise.

The general core works on one vehicle's (6,) vectors and is vmapped. For large batches
the same physics written component by component over a structure-of-arrays layout
(12 arrays of shape (N,)) lets XLA fuse the whole step into a few elementwise loops
(DESIGN.md measured 2.7x over vmap on CPU). The same function body runs inside the
Pallas kernel of ``_pallas.py``, whose values are (BLOCK,) vectors.

Valid when M_A and the inertia are diagonal, r_g = 0 and D_lin, D_quad are diagonal:
FeelHippo's case. :meth:`StructuredVehicle.from_params` checks that and raises
otherwise. Every field broadcasts: a scalar for a shared vehicle, or (N,) per vehicle
(a parameter sweep).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array, pytree_dataclass

from ._params import VehicleParams

__all__ = ["StructuredVehicle", "derivative_soa", "rk4_soa", "rollout_soa", "to_soa", "from_soa"]

# Off-diagonal entries below this fraction of the largest diagonal count as zero when
# deciding whether a vehicle has the structure (float64 round-off of a TOML value).
_STRUCTURE_RTOL = 1e-12


@pytree_dataclass
class StructuredVehicle:
    """Diagonal-structure vehicle coefficients, shared or per vehicle.

    m: (6,) or (6, N) diagonal of M = M_RB + M_A.  m_inv: its inverse.
    d_lin, d_quad: (6,) or (6, N) damping diagonals.  weight, buoyancy: () or (N,), N.
    r_b: (3,) or (3, N) CB in b, m.
    """

    m: Array
    m_inv: Array
    d_lin: Array
    d_quad: Array
    weight: Array
    buoyancy: Array
    r_b: Array

    @classmethod
    def from_params(cls, p: VehicleParams) -> StructuredVehicle:
        """Extracts the diagonal coefficients; ``ValueError`` if ``p`` lacks the structure."""
        if np.abs(np.asarray(p.r_g)).max() > 0:
            raise ValueError(f"structured path needs the CG at the body origin, r_g = {np.asarray(p.r_g)!r}")
        for name in ("M", "D_lin", "D_quad"):
            A = np.asarray(getattr(p, name))
            off = A - np.diag(np.diag(A))
            if np.abs(off).max() > _STRUCTURE_RTOL * max(np.abs(A).max(), 1e-300):
                raise ValueError(f"structured path needs a diagonal {name}; max off-diagonal {np.abs(off).max():.3g}")
        m = jnp.diag(p.M)
        return cls(m=m, m_inv=1.0 / m, d_lin=jnp.diag(p.D_lin), d_quad=jnp.diag(p.D_quad),
                   weight=p.weight, buoyancy=p.buoyancy, r_b=p.r_b)

    def columns(self) -> tuple[Array, ...]:
        """The 29 scalar coefficients in a fixed order (for kernels taking flat inputs)."""
        return (*(self.m[i] for i in range(6)), *(self.m_inv[i] for i in range(6)),
                *(self.d_lin[i] for i in range(6)), *(self.d_quad[i] for i in range(6)),
                self.weight, self.buoyancy, self.r_b[0], self.r_b[1], self.r_b[2])


def _unpack(c: tuple[Any, ...]):
    return c[0:6], c[6:12], c[12:18], c[18:24], c[24], c[25], c[26:29]


def derivative_soa(coeffs: tuple[Any, ...], X: tuple[Any, ...], tau: tuple[Any, ...]) -> tuple[Any, ...]:
    """x_dot of (1.7)/(1.10) component-wise, without current.

    Args:
      coeffs: ``StructuredVehicle.columns()``: 29 values, each scalar or (N,).
      X: 12 arrays [x y z phi theta psi u v w p q r], each (N,) (or (BLOCK,)).
      tau: 6 body-wrench components, each broadcastable to (N,), N and N m.

    Returns:
      12 arrays: the state derivative.
    """
    m, minv, dl, dq, W, B, rb = _unpack(coeffs)
    _, _, _, phi, th, psi, u, v, w, p, q, r = X
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(th), jnp.sin(th)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    # kinematics (1.2)-(1.6)
    xd = cp * ct * u + (cp * st * sf - sp * cf) * v + (sp * sf + cp * cf * st) * w
    yd = sp * ct * u + (cp * cf + sf * st * sp) * v + (sp * st * cf - cp * sf) * w
    zd = -st * u + ct * sf * v + ct * cf * w
    qs_rc = q * sf + r * cf
    phid = p + qs_rc * (st / ct)
    thd = q * cf - r * sf
    psid = qs_rc / ct
    # Coriolis C(nu) nu of a diagonal M: [nu2 x a, nu1 x a + nu2 x b], a = M11 nu1, b = M22 nu2
    a1, a2, a3 = m[0] * u, m[1] * v, m[2] * w
    b1, b2, b3 = m[3] * p, m[4] * q, m[5] * r
    c1 = q * a3 - r * a2
    c2 = r * a1 - p * a3
    c3 = p * a2 - q * a1
    c4 = v * a3 - w * a2 + q * b3 - r * b2
    c5 = w * a1 - u * a3 + r * b1 - p * b3
    c6 = u * a2 - v * a1 + p * b2 - q * b1
    # restoring g(eta) with r_g = 0: [-(W - B) e_z, B r_b x e_z], e_z = (-s_th, c_th s_phi, c_th c_phi)
    ez1, ez2, ez3 = -st, ct * sf, ct * cf
    net = W - B
    g1, g2, g3 = -net * ez1, -net * ez2, -net * ez3
    g4 = B * (rb[1] * ez3 - rb[2] * ez2)
    g5 = B * (rb[2] * ez1 - rb[0] * ez3)
    g6 = B * (rb[0] * ez2 - rb[1] * ez1)
    nu = (u, v, w, p, q, r)
    cor = (c1, c2, c3, c4, c5, c6)
    gs = (g1, g2, g3, g4, g5, g6)
    acc = tuple(
        minv[i] * (tau[i] - cor[i] - (dl[i] + dq[i] * jnp.abs(nu[i])) * nu[i] - gs[i]) for i in range(6)
    )
    return (xd, yd, zd, phid, thd, psid, *acc)


def rk4_soa(coeffs, X, tau, dt):
    """One rk4 step of :func:`derivative_soa` (input held over the step)."""
    f = lambda s: derivative_soa(coeffs, s, tau)  # noqa: E731
    add = lambda s, k, h: tuple(si + h * ki for si, ki in zip(s, k))  # noqa: E731
    k1 = f(X)
    k2 = f(add(X, k1, dt / 2))
    k3 = f(add(X, k2, dt / 2))
    k4 = f(add(X, k3, dt))
    return tuple(x + (dt / 6) * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(X, k1, k2, k3, k4))


def to_soa(x: Array) -> tuple[Array, ...]:
    """(..., k) -> k arrays of (...): e.g. (N, 12) states -> 12 arrays of (N,)."""
    return tuple(x[..., i] for i in range(x.shape[-1]))


def from_soa(X: tuple[Array, ...]) -> Array:
    """k arrays of (...) -> (..., k)."""
    return jnp.stack(X, axis=-1)


def rollout_soa(sv: StructuredVehicle, x0: Array, tau: Array, dt: Array | float, steps: int,
                remat: bool = False) -> Array:
    """``steps`` rk4 steps of N vehicles with a wrench held per vehicle; final states only.

    Args:
      sv: coefficients, shared (scalars) or per vehicle ((N,) leaves).
      x0: (N, 12) states.  tau: (N, 6) body wrenches.  dt: () s.
      remat: recompute each step in the backward pass (``jax.checkpoint``) so memory
        for gradients is one state per step, not every intermediate.

    Returns:
      (N, 12) states after ``steps`` steps.
    """
    coeffs = sv.columns()
    T = to_soa(tau)
    dt = jnp.asarray(dt, x0.dtype)

    def body(X, _):
        return rk4_soa(coeffs, X, T, dt), None

    if remat:
        body = jax.checkpoint(body)
    X, _ = jax.lax.scan(body, to_soa(x0), None, length=steps)
    return from_soa(X)
