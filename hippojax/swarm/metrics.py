"""Swarm metrics of a rollout: formation error to the polygon vertices, minimum inter-vehicle
distance, minimum obstacle clearance, control effort, settling time, and a local-minimum flag.

The target polygon is the regular N-gon that the potentials themselves make: centred on
G_d(t), in its horizontal plane, with the circumradius r* at which the swarm potential's pull
balances the radial push of the polygon and collision potentials (:func:`polygon_radius`;
r* is a little larger than R). Its rotation is free (the thesis does not fix it): vehicles are
assigned to vertices in the order of their bearing around G_d, and the rotation is the
circular mean of the bearing offsets. The error is the largest vehicle-to-vertex distance.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hippojax.types import Array

from . import potentials as pot
from .planner import Mission, swarm_centre
from .potentials import SwarmParams

__all__ = ["polygon_radius", "polygon_vertices", "formation_error", "min_pair_distance", "min_obstacle_clearance",
           "control_effort", "settling_time", "summary", "LOCAL_MINIMUM_ERROR", "SETTLE_TOLERANCE"]

# Formation error above which a settled swarm is reported as stuck in a local minimum: a fifth
# of R = 2 m, ten times the settling tolerance.
LOCAL_MINIMUM_ERROR = 0.4
# "Settled" means within 5 cm of the vertices (the §7.1 requirement of issue 4).
SETTLE_TOLERANCE = 0.05


def polygon_radius(p: SwarmParams, n: int) -> Array:
    """Equilibrium circumradius r* (m) of the regular n-gon under the swarm + pair potentials.

    Solves k_s (r^2 - R^2) = sum_j f_pair(2 r sin(pi j/n)) sin(pi j/n) by bisection on [R, 2R];
    differentiable in the gains (implicit function theorem).
    """
    j = jnp.arange(1, n, dtype=p.R.dtype)
    s = jnp.sin(jnp.pi * j / n)

    def residual(r):
        d = 2 * r * s
        f = pot.bounded_inverse_square(d, p.k_p, p.d_p)[1] + pot.bounded_inverse_square(d, p.k_c, p.d_c)[1]
        return p.k_s * (r * r - p.R**2) - jnp.sum(f * s)

    def body(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        neg = residual(mid) < 0
        return jnp.where(neg, mid, lo), jnp.where(neg, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 60, body, (p.R, 2 * p.R))
    # Bisection has a zero derivative w.r.t. the gains; one Newton step from the (stopped)
    # root carries the implicit-function derivative dr = -d(res)/d(gain) / d(res)/dr.
    r0 = jax.lax.stop_gradient(0.5 * (lo + hi))
    return r0 - residual(r0) / jax.grad(residual)(r0)


def polygon_vertices(pos: Array, G: Array, r: Array) -> tuple[Array, Array]:
    """Best-rotated regular polygon for one instant.

    Args:
      pos: (N, 3) positions, m.  G: (3,) centre, m.  r: () circumradius, m.

    Returns:
      vertices (N, 3) assigned to the vehicles (row i for vehicle i), and the rotation (rad).
    """
    n = pos.shape[0]
    d = pos - G[None, :]
    bearing = jnp.arctan2(d[:, 1], d[:, 0])
    order = jnp.argsort(bearing)
    k = jnp.zeros((n,), pos.dtype).at[order].set(jnp.arange(n, dtype=pos.dtype))  # rank of each vehicle
    off = bearing - 2 * jnp.pi * k / n
    theta0 = jnp.arctan2(jnp.mean(jnp.sin(off)), jnp.mean(jnp.cos(off)))
    ang = theta0 + 2 * jnp.pi * k / n
    verts = G[None, :] + jnp.stack([r * jnp.cos(ang), r * jnp.sin(ang), jnp.zeros_like(ang)], axis=1)
    return verts, theta0


def formation_error(p: SwarmParams, m: Mission, t: Array, pos: Array) -> Array:
    """(T,) largest distance (m) from a vehicle to its polygon vertex. t: (T,) s; pos: (T, N, 3)."""
    r = polygon_radius(p, pos.shape[1])

    def one(ti, pi):
        G, _ = swarm_centre(m, ti)
        v, _ = polygon_vertices(pi, G, r)
        return jnp.max(pot.safe_norm(pi - v))

    return jax.vmap(one)(t, pos)


def min_pair_distance(pos: Array) -> Array:
    """Smallest distance (m) between two vehicles over the run. pos: (T, N, 3)."""
    n = pos.shape[1]
    d = pot.safe_norm(pos[:, :, None, :] - pos[:, None, :, :])
    return jnp.min(jnp.where(jnp.eye(n, dtype=bool)[None], jnp.inf, d))


def min_obstacle_clearance(m: Mission, pos: Array) -> Array:
    """Smallest |x - c| - r_O (m) over vehicles, obstacles and time; +inf without obstacles."""
    d = pot.safe_norm(pos[:, :, None, :] - m.obstacles[None, None]) - m.obstacle_radius[None, None]
    return jnp.min(d, initial=jnp.inf)


def control_effort(thrust: Array, dt: Array) -> Array:
    """Integral over the run of the sum of squared thrusts, N^2 s. thrust: (T, N, n)."""
    return jnp.sum(thrust * thrust) * dt


def settling_time(err: Array, t: Array, tol: float | Array = SETTLE_TOLERANCE) -> Array:
    """First time (s) after which err (T,) stays below tol; +inf if it never settles."""
    above = err >= tol
    last_above = jnp.max(jnp.where(above, jnp.arange(err.shape[0]), -1))
    never = above[-1]
    idx = jnp.clip(last_above + 1, 0, err.shape[0] - 1)
    return jnp.where(never, jnp.inf, t[idx])


def summary(p: SwarmParams, m: Mission, t: Array, x: Array, thrust: Array, dt: Array) -> dict[str, Array]:
    """All metrics of one scenario. t: (T+1,), x: (T+1, N, 12), thrust: (T, N, n)."""
    pos = x[..., :3]
    err = formation_error(p, m, t, pos)
    # Speed of the formation relative to G_d over the last 10 % of the run: small = settled.
    tail = max(2, t.shape[0] // 10)
    G_tail = jax.vmap(lambda ti: swarm_centre(m, ti)[0])(t[-tail:])
    rel = pos[-tail:] - G_tail[:, None, :]
    drift = jnp.max(pot.safe_norm(rel[-1] - rel[0])) / (t[-1] - t[-tail])
    stuck = (err[-1] > LOCAL_MINIMUM_ERROR) & (drift < 0.01)
    return dict(
        final_formation_error=err[-1], max_formation_error_last_10pct=jnp.max(err[-tail:]),
        min_pair_distance=min_pair_distance(pos), min_obstacle_clearance=min_obstacle_clearance(m, pos),
        control_effort=control_effort(thrust, dt), settling_time=settling_time(err, t),
        relative_drift=drift, local_minimum=stuck, formation_error=err,
    )
