"""Trajectory planner of Fig. 6.3/6.7: the sum of the potentials -> each vehicle's desired motion.

Per vehicle i (written for one vehicle, vmapped over the swarm):

  F_i = F_swarm(x_i - G_d(t)) + F_depth(z_i - z_G) + sum_j [F_polygon + F_collision](x_i - x_j)
        + sum_o F_obstacle(x_i - c_o)
  v_i = k_ff dG_d/dt + sat(k_v F_i)          (§6.1: velocity proportional to the force)

``x_i - x_j`` is what vehicle i *knows* of the others (``rel``, from the comms model), own
position and G_d(t) come from its own navigation and mission plan. The depth term is the
attractive potential (6.3) on z alone; it keeps the polygon in the horizontal plane of G_d.
The feed-forward of G_d's velocity (k_ff = 1) is our choice: without it the swarm trails a
moving sphere (the semicircle of Fig. 7.14), with it the polygon is an equilibrium of the
moving frame. The saturation is smooth, v / sqrt(1 + |v|^2 / v_max^2), so gradients flow.

The desired pose eta_d integrates the desired velocity (a reference the PID (5.28) tracks);
desired yaw holds its initial value (§7.1) or follows the direction of motion (§7.2), blended
by w = |v_xy|^2 / (|v_xy|^2 + v_yaw^2) so that it holds still when the vehicle hovers, and
turned towards the heading with the time constant T_yaw (no step in the reference).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hippojax.types import Array, pytree_dataclass, static

from . import potentials as pot
from .potentials import SwarmParams

__all__ = ["Mission", "PlannerState", "swarm_centre", "vehicle_force", "desired_velocity",
           "planner_init", "planner_step", "saturate_velocity", "wrap_angle"]


@pytree_dataclass
class Mission:
    """What the swarm is asked to do, in n.

    G0: (3,) swarm centre at t = 0, m.  G_vel: (3,) its constant velocity, m/s (straight line).
    obstacles: (M, 3) centres of spherical obstacles, m (M may be 0).  obstacle_radius: (M,) m.
    yaw_from_motion (static): desired yaw from the direction of motion (§7.2) or held (§7.1).
    """

    G0: Array
    G_vel: Array
    obstacles: Array
    obstacle_radius: Array
    yaw_from_motion: bool = static(False)


@pytree_dataclass
class PlannerState:
    """eta_d: (N, 6) desired NED poses of the swarm, m and rad."""

    eta_d: Array


def swarm_centre(m: Mission, t: Array) -> tuple[Array, Array]:
    """G_d(t) (3,) m and dG_d/dt (3,) m/s."""
    return m.G0 + m.G_vel * t, m.G_vel


def wrap_angle(a: Array) -> Array:
    """Wraps to (-pi, pi] smoothly (atan2 of sin, cos)."""
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


def saturate_velocity(v: Array, v_max: Array) -> Array:
    """Smooth speed saturation v / sqrt(1 + |v|^2 / v_max^2): (3,) -> (3,), |out| < v_max."""
    return v / jnp.sqrt(1.0 + jnp.sum(v * v) / (v_max * v_max))


def vehicle_force(p: SwarmParams, m: Mission, x_i: Array, rel_i: Array, others: Array, G: Array) -> Array:
    """Total potential force on one vehicle.

    Args:
      x_i: (3,) own position in n, m.
      rel_i: (N, 3) known x_j - x_i for every j, m (row i ignored).
      others: (N,) 1 for the vehicles j != i that count, 0 otherwise.
      G: (3,) swarm centre G_d(t), m.

    Returns:
      (3,) force (planner units).
    """
    F = pot.swarm_force(p, x_i - G)
    F = F + jnp.zeros_like(F).at[2].set(pot.attractive_force(x_i[2] - G[2], p.k_z))
    deltas = -rel_i  # x_i - x_j
    pair = jax.vmap(lambda dlt: pot.polygon_force(p, dlt) + pot.collision_force(p, dlt))(deltas)
    F = F + jnp.sum(pair * others[:, None], axis=0)
    obs = jax.vmap(lambda c, r: pot.obstacle_force(p, x_i - c, r))(m.obstacles, m.obstacle_radius)
    return F + jnp.sum(obs, axis=0)


def desired_velocity(p: SwarmParams, m: Mission, x: Array, rel: Array, t: Array) -> Array:
    """Desired NED velocity of every vehicle.

    Args:
      x: (N, 3) own positions in n, m.  rel: (N, N, 3) rel[i, j] = known x_j - x_i, m.
      t: () time, s.

    Returns:
      (N, 3) m/s.
    """
    n = x.shape[0]
    G, G_dot = swarm_centre(m, t)
    others = 1.0 - jnp.eye(n, dtype=x.dtype)
    F = jax.vmap(vehicle_force, in_axes=(None, None, 0, 0, 0, None))(p, m, x, rel, others, G)
    v = jax.vmap(saturate_velocity, in_axes=(0, None))(p.k_v * F, p.v_max)
    return p.k_ff * G_dot[None, :] + v


def planner_init(eta0: Array) -> PlannerState:
    """Starts the reference at the vehicles' initial poses, roll and pitch levelled. eta0: (N, 6)."""
    return PlannerState(eta_d=eta0.at[:, 3:5].set(0.0))


def planner_step(
    p: SwarmParams, m: Mission, state: PlannerState, x: Array, rel: Array, t: Array, dt: Array
) -> tuple[Array, Array, PlannerState]:
    """One planner tick.

    Args:
      state: reference at t.  x: (N, 3) own positions, m.  rel: (N, N, 3) known x_j - x_i.
      t: () s.  dt: () s.

    Returns:
      eta_d (N, 6) reference for this tick, eta_d_dot (N, 6), and the next state.
    """
    v = desired_velocity(p, m, x, rel, t)
    eta_d = state.eta_d
    psi = eta_d[:, 5]
    if m.yaw_from_motion:
        sq = v[:, 0] ** 2 + v[:, 1] ** 2
        moving = sq > 0
        vx = jnp.where(moving, v[:, 0], 1.0)
        vy = jnp.where(moving, v[:, 1], 0.0)
        heading = jnp.arctan2(vy, vx)
        w = sq / (sq + p.v_yaw**2)
        psi_rate = w * wrap_angle(heading - psi) / p.T_yaw
    else:
        psi_rate = jnp.zeros_like(psi)
    zeros = jnp.zeros_like(v[:, :2])
    eta_d_dot = jnp.concatenate([v, zeros, psi_rate[:, None]], axis=1)
    nxt = eta_d + dt * eta_d_dot
    nxt = nxt.at[:, 5].set(wrap_angle(nxt[:, 5]))
    return eta_d, eta_d_dot, PlannerState(eta_d=nxt)
