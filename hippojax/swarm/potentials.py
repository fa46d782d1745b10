"""Artificial potentials of chapter 6, each its own pure function of one displacement.

Every function takes a displacement ``delta`` (3,) in NED, m, from the source of the field
to the vehicle (``x_i - x_target``, ``x_i - x_j``, ``x_i - x_obstacle``, ``x_v - x_ee``);
the force on the vehicle is ``-grad_delta U`` (which equals ``-grad_{x_i} U``). Forces are
in the planner's units (the thesis makes the vehicle velocity proportional to them, §6.1).

Equations and the choices made where the thesis, read literally, contradicts itself
(DESIGN.md, thesis errata):

* attractive (6.3)-(6.5) and repulsive (6.6)-(6.7): as printed; they are consistent.
* swarm (6.9)-(6.10): with both minus signs as printed, F points away from G_d when
  d > R. The text wants attraction outside the sphere and a free inside, so we use
  F = -k_s (d^2 - R^2) (x - G)/d for d > R; U = k_s (d^3/3 - R^2 d + 2R^3/3), C^1 at d = R.
  Inside, the text's free interior (``k_in = 0``) makes "N - 1 vehicles on the edge, one at
  the centre" a stable equilibrium: the ring's repulsion holds the centre vehicle in a
  potential well (the trace of the Hessian of the ring's polygon potential is > 0 there), a
  local minimum that scattered starts fall into (scenarios.centre_trap shows it). So the
  inside carries the same polynomial weighted by ``k_in`` (default 0.5): a push towards the
  edge that vanishes at d = R, keeping U continuous and C^1 and leaving the polygon's
  equilibrium radius unchanged.
* polygon (6.11)-(6.12), collision (6.13)-(6.14), arm collision (6.18)-(6.19) and obstacle
  (6.20)-(6.21): as printed, f = k (1/d^2 - 1/b^2) turns negative (attractive) beyond its
  bound b. The text builds them on the bounded repulsive potential (6.6)-(6.7), zero beyond
  its threshold, so we set f = 0 for d >= b. Potential U(d) = k [(1/d - 1/b) - (b - d)/b^2]
  for d < b (so -dU/dd = f and U(b) = 0).
* polygon bound: the thesis says "equal to the radius R". Five vehicles on the circle of
  radius R are 2 R sin(36 deg) = 1.18 R apart, so with bound R the field vanishes on every
  spread-out configuration and the regular polygon is not its unique equilibrium. We keep the
  bound as its own gain ``d_p`` and default it to the sphere's diameter 2 R (the largest
  distance two vehicles inside the sphere can have): every pair inside the sphere repels,
  which spreads the vehicles evenly around the sphere's edge (Fig. 6.5).
* obstacle distance: (6.20) measures to the obstacle's centre. For a spherical obstacle of
  radius r_O we measure to its surface, d = |x - c| - r_O, so d_O is a clearance and the
  force grows without bound at contact; r_O = 0 is the thesis's form.
* workspace (6.16)-(6.17): as printed, inside [R_min, R_max] it pulls the vehicle towards the
  end effector, most at R_min and not at all at R_max, and nothing is defined beyond R_max.
  The text wants the end effector kept inside the workspace with a saturated force, so we
  mirror the swarm potential: zero for d <= R_max, f = min(k_WS (d^2 - R_max^2), f_ws_max)
  beyond (a pull towards the end effector when the arm is overstretched); R_min is the arm
  collision potential's bound. U integrates the saturated f, so F = -grad U holds exactly.

Distances use a norm whose gradient is finite at zero (the self-pair is masked by the
planner; a zero distance gives zero force here instead of a NaN).
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from hippojax.types import Array, check_leaves, pytree_dataclass

__all__ = [
    "SwarmParams",
    "safe_norm",
    "attractive_potential",
    "attractive_force",
    "repulsive_potential",
    "repulsive_force",
    "swarm_potential",
    "swarm_force",
    "polygon_potential",
    "polygon_force",
    "collision_potential",
    "collision_force",
    "workspace_potential",
    "workspace_force",
    "arm_collision_potential",
    "arm_collision_force",
    "obstacle_potential",
    "obstacle_force",
    "bounded_inverse_square",
]


@pytree_dataclass
class SwarmParams:
    """Every gain of the swarm's potentials and planner (all () jax arrays).

    Vehicle-vehicle (6.8)-(6.14): k_s, k_in (weight of the swarm potential inside the sphere,
      0 = the thesis's free interior, see module doc), R (swarm sphere radius, m), k_p, d_p (polygon bound, m;
      default 2 R, see module doc), k_c, d_c (collision bound, m), k_z (depth keeping, the
      attractive potential (6.3) on z towards G_d's depth, which makes the polygon planar).
    Vehicle-object (6.15)-(6.19): k_WS, R_min, R_max (m), f_ws_max (workspace force
      saturation), k_RA.
    Vehicle-environment (6.20)-(6.21): k_O, d_O (clearance bound, m).
    Planner (§6.1, §7.2): k_v (m/s per unit force), v_max (speed saturation, m/s),
      k_ff (weight of the feed-forward of G_d's velocity, 0 or 1), v_yaw (speed, m/s, above
      which the direction of motion sets the desired yaw), T_yaw (s, time constant of the
      desired yaw turning towards the direction of motion).
    """

    k_s: Array
    k_in: Array
    R: Array
    k_p: Array
    d_p: Array
    k_c: Array
    d_c: Array
    k_z: Array
    k_WS: Array
    R_min: Array
    R_max: Array
    f_ws_max: Array
    k_RA: Array
    k_O: Array
    d_O: Array
    k_v: Array
    v_max: Array
    k_ff: Array
    v_yaw: Array
    T_yaw: Array

    @classmethod
    def create(cls, dtype: Any = None, **overrides: Any) -> SwarmParams:
        """Defaults for a FeelHippo-sized swarm (assumed: chosen for §7.1-7.2, see scenarios)."""
        dtype = dtype or jnp.result_type(float)
        R = float(overrides.get("R", 2.0))
        values = dict(
            k_s=2.0, k_in=0.5, R=R, k_p=3.0, d_p=2.0 * R, k_c=5.0, d_c=1.0, k_z=1.0,
            k_WS=1.0, R_min=0.3, R_max=0.9, f_ws_max=2.0, k_RA=0.1,
            k_O=2.0, d_O=1.5, k_v=0.15, v_max=0.5, k_ff=1.0, v_yaw=0.05, T_yaw=1.0,
        )
        unknown = set(overrides) - set(values)
        if unknown:
            raise TypeError(f"SwarmParams has no field(s) {sorted(unknown)}")
        values.update(overrides)
        for name in ("R", "d_p", "d_c", "R_min", "R_max", "d_O", "v_max", "v_yaw", "T_yaw", "f_ws_max"):
            if float(values[name]) <= 0:
                raise ValueError(f"SwarmParams.{name} must be > 0, got {values[name]!r}")
        if float(values["R_min"]) >= float(values["R_max"]):
            raise ValueError(f"SwarmParams.R_min ({values['R_min']!r}) must be < R_max ({values['R_max']!r})")
        out = cls(**{k: jnp.asarray(v, dtype) for k, v in values.items()})
        check_leaves(out)
        return out


def safe_norm(v: Array) -> Array:
    """|v| over the last axis with a zero (not NaN) gradient at v = 0."""
    sq = jnp.sum(v * v, axis=-1)
    ok = sq > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)


def _unit(delta: Array) -> tuple[Array, Array]:
    d = safe_norm(delta)
    safe_d = jnp.where(d > 0, d, 1.0)
    return d, delta / safe_d


def bounded_inverse_square(d: Array, k: Array, b: Array) -> tuple[Array, Array]:
    """(U, f) of the bounded repulsion f = k (1/d^2 - 1/b^2) for 0 < d < b, 0 beyond.

    Args:
      d: () distance, m (> 0 where it matters).  k: () gain.  b: () bound, m.

    Returns:
      U(d) = k [(1/d - 1/b) - (b - d)/b^2] and f(d) = -dU/dd, both 0 for d >= b.
    """
    inside = (d < b) & (d > 0)
    ds = jnp.where(inside, d, b)
    U = k * ((1.0 / ds - 1.0 / b) - (b - ds) / (b * b))
    f = k * (1.0 / (ds * ds) - 1.0 / (b * b))
    return jnp.where(inside, U, 0.0), jnp.where(inside, f, 0.0)


def _radial_force(delta: Array, f: Array) -> Array:
    _, u = _unit(delta)
    return f * u


# --- generic attractive / repulsive potentials of §6.1 -------------------------------------------

def attractive_potential(delta: Array, k_att: Array) -> Array:
    """(6.3): U = k_att d^2 / 2 with delta = q - q_target (any length), m."""
    return 0.5 * k_att * jnp.sum(delta * delta)


def attractive_force(delta: Array, k_att: Array) -> Array:
    """(6.5): F = -k_att (q - q_target); same shape as delta."""
    return -k_att * delta


def repulsive_potential(delta: Array, k_obst: Array, d0: Array) -> Array:
    """(6.6): U = k (1/d - 1/d0)^2 / 2 for d < d0 else 0; delta = q - q_obs (3,), m."""
    d = safe_norm(delta)
    inside = (d < d0) & (d > 0)
    ds = jnp.where(inside, d, d0)
    return jnp.where(inside, 0.5 * k_obst * (1.0 / ds - 1.0 / d0) ** 2, 0.0)


def repulsive_force(delta: Array, k_obst: Array, d0: Array) -> Array:
    """(6.7): F = k (1/d - 1/d0) (q - q_obs) / d^3 for d < d0 else 0. (3,)."""
    d = safe_norm(delta)
    inside = (d < d0) & (d > 0)
    ds = jnp.where(inside, d, d0)
    return jnp.where(inside, k_obst * (1.0 / ds - 1.0 / d0) / ds**3, 0.0) * delta


# --- vehicle-vehicle (6.8)-(6.14) -----------------------------------------------------------------

def swarm_potential(p: SwarmParams, delta: Array) -> Array:
    """Swarm potential, (6.9)-(6.10) corrected (module doc). delta = x_i - G_d(t), (3,) m."""
    d = safe_norm(delta)
    U = p.k_s * (d**3 / 3.0 - p.R**2 * d + 2.0 * p.R**3 / 3.0)
    return jnp.where(d > p.R, U, p.k_in * U)


def swarm_force(p: SwarmParams, delta: Array) -> Array:
    """(6.9)-(6.10) corrected: -k_s (d^2 - R^2) (x - G)/d outside the sphere, k_in times that inside. (3,)."""
    d = safe_norm(delta)
    f = -p.k_s * (d * d - p.R**2)
    f = jnp.where(d > p.R, f, p.k_in * f)
    return _radial_force(delta, f)


def polygon_potential(p: SwarmParams, delta: Array) -> Array:
    """(6.11)-(6.12), bounded at d_p (module doc). delta = x_i - x_j, (3,) m."""
    return bounded_inverse_square(safe_norm(delta), p.k_p, p.d_p)[0]


def polygon_force(p: SwarmParams, delta: Array) -> Array:
    """(6.11)-(6.12): +k_p (1/d^2 - 1/d_p^2) (x_i - x_j)/d for d < d_p, else 0. (3,)."""
    return _radial_force(delta, bounded_inverse_square(safe_norm(delta), p.k_p, p.d_p)[1])


def collision_potential(p: SwarmParams, delta: Array) -> Array:
    """(6.13)-(6.14), bounded at d_c. delta = x_i - x_j, (3,) m."""
    return bounded_inverse_square(safe_norm(delta), p.k_c, p.d_c)[0]


def collision_force(p: SwarmParams, delta: Array) -> Array:
    """(6.13)-(6.14): +k_c (1/d^2 - 1/d_c^2) (x_i - x_j)/d for d < d_c, else 0. (3,)."""
    return _radial_force(delta, bounded_inverse_square(safe_norm(delta), p.k_c, p.d_c)[1])


# --- vehicle-object (6.15)-(6.19) -----------------------------------------------------------------

def _workspace_f_and_U(p: SwarmParams, d: Array) -> tuple[Array, Array]:
    # Saturation distance: k_WS (d_s^2 - R_max^2) = f_ws_max.
    d_sat = jnp.sqrt(p.R_max**2 + p.f_ws_max / p.k_WS)
    U_q = lambda r: p.k_WS * (r**3 / 3.0 - p.R_max**2 * r + 2.0 * p.R_max**3 / 3.0)  # noqa: E731
    dq = jnp.clip(d, p.R_max, d_sat)
    U = U_q(dq) + p.f_ws_max * jnp.maximum(d - d_sat, 0.0)
    f = jnp.where(d > p.R_max, jnp.minimum(p.k_WS * (d * d - p.R_max**2), p.f_ws_max), 0.0)
    return U, f


def workspace_potential(p: SwarmParams, delta: Array) -> Array:
    """(6.16)-(6.17) corrected (module doc). delta = x_v - x_ee, (3,) m."""
    return _workspace_f_and_U(p, safe_norm(delta))[0]


def workspace_force(p: SwarmParams, delta: Array) -> Array:
    """(6.16)-(6.17) corrected: -min(k_WS (d^2 - R_max^2), f_ws_max) (x_v - x_ee)/d beyond R_max. (3,)."""
    return _radial_force(delta, -_workspace_f_and_U(p, safe_norm(delta))[1])


def arm_collision_potential(p: SwarmParams, delta: Array) -> Array:
    """(6.18)-(6.19), bounded at R_min. delta = x_v - x_ee, (3,) m."""
    return bounded_inverse_square(safe_norm(delta), p.k_RA, p.R_min)[0]


def arm_collision_force(p: SwarmParams, delta: Array) -> Array:
    """(6.18)-(6.19): +k_RA (1/d^2 - 1/R_min^2) (x_v - x_ee)/d for d < R_min, else 0. (3,)."""
    return _radial_force(delta, bounded_inverse_square(safe_norm(delta), p.k_RA, p.R_min)[1])


# --- vehicle-environment (6.20)-(6.21) ------------------------------------------------------------

def obstacle_potential(p: SwarmParams, delta: Array, radius: Array) -> Array:
    """(6.20)-(6.21) with surface distance (module doc). delta = x_i - c_o (3,) m; radius () m."""
    return bounded_inverse_square(safe_norm(delta) - radius, p.k_O, p.d_O)[0]


def obstacle_force(p: SwarmParams, delta: Array, radius: Array) -> Array:
    """(6.20)-(6.21): +k_O (1/s^2 - 1/d_O^2) (x_i - c_o)/|x_i - c_o| with s = |x_i - c_o| - r_O < d_O."""
    return _radial_force(delta, bounded_inverse_square(safe_norm(delta) - radius, p.k_O, p.d_O)[1])
