"""One vehicle's step and rollout (``lax.scan``), Euler-angle and quaternion states.

States: ``x = [eta, nu]`` (12,) with Euler angles, or ``xq = [n_p_b, n_q_b, nu]`` (13,)
with a wxyz quaternion, which has no singularity at pitch +-90 degrees.
Inputs are held constant over each step (zero-order hold, as a controller's output).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array

from ._integrators import integrate
from ._kinematics import quat_derivative, quat_normalize, rotation_matrix_from_quat
from ._params import VehicleParams
from ._vehicle import CurrentModel, accel_R, derivative

__all__ = ["step", "rollout", "derivative_quat", "step_quat", "rollout_quat", "NonFiniteError", "check_finite"]


class NonFiniteError(FloatingPointError):
    """A rollout produced NaN or Inf; ``.step`` (and ``.scenario``) say where first."""

    def __init__(self, message: str, step: int, scenario: int | None = None):
        super().__init__(message)
        self.step = step
        self.scenario = scenario


def check_finite(traj: Array, what: str = "rollout", time_axis: int = 0) -> None:
    """Raises :class:`NonFiniteError` naming the first non-finite step (and scenario).

    Args:
      traj: (T+1, ..., n) or, with ``time_axis=1``, (S, T+1, ..., n) states; row 0 is x0.
      what: name used in the message.
      time_axis: axis of time; a leading scenario axis when 1.
    """
    a = np.asarray(traj)
    bad = ~np.isfinite(a)
    if not bad.any():
        return
    if time_axis == 0:
        per_step = bad.reshape(a.shape[0], -1).any(axis=1)
        k = int(np.argmax(per_step))
        raise NonFiniteError(f"{what} became non-finite at step {k} (state row {k}; row 0 is x0)", step=k)
    per = bad.reshape(a.shape[0], a.shape[1], -1).any(axis=2)  # (S, T+1)
    first = np.where(per.any(axis=1), per.argmax(axis=1), a.shape[1])
    s = int(np.argmin(first))
    k = int(first[s])
    n_bad = int(per.any(axis=1).sum())
    raise NonFiniteError(
        f"{what} became non-finite in scenario {s} at step {k} ({n_bad} scenario(s) affected)", step=k, scenario=s
    )


def _is_traced(*xs: object) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(xs))


def step(
    p: VehicleParams,
    x: Array,
    tau: Array,
    dt: Array | float,
    method: str = "rk4",
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
) -> Array:
    """Advances x = [eta, nu] by dt.

    Args:
      p: vehicle.
      x: (12,) [eta (NED pose, m, rad), nu (body twist, m/s, rad/s)].
      tau: (6,) body wrench held over the step, N and N m.
      dt: () step, s.
      method: "euler", "semi_implicit_euler", "rk4" or "dopri5".
      current: (3,) current in n, m/s, or None.

    Returns:
      (12,) state at t + dt.
    """
    with jax.named_scope(f"vehicle_step_{method}"):
        f = lambda s: derivative(p, s, tau, current, current_model=current_model)  # noqa: E731
        return integrate(f, x, jnp.asarray(dt, x.dtype), method, split=6)


@partial(jax.jit, static_argnames=("step_fn", "method", "current_model"))
def _rollout(step_fn, p, x0, taus, dt, current, method, current_model):
    def body(x, tau):
        x1 = step_fn(p, x, tau, dt, method, current, current_model=current_model)
        return x1, x1

    _, xs = jax.lax.scan(body, x0, taus)
    return jnp.concatenate([x0[None], xs], axis=0)


def _checked_rollout(step_fn, n_state, p, x0, taus, dt, method, current, current_model, check):
    x0 = jnp.asarray(x0)
    if x0.shape != (n_state,):
        raise ValueError(f"x0 must have shape ({n_state},), got {x0.shape}")
    taus = jnp.asarray(taus, x0.dtype)
    if taus.ndim != 2 or taus.shape[1] != 6:
        raise ValueError(f"taus must have shape (T, 6), got {taus.shape}")
    dt = jnp.asarray(dt, x0.dtype)
    xs = _rollout(step_fn, p, x0, taus, dt, current, method, current_model)
    if check and not _is_traced(p, x0, taus, dt, current):
        check_finite(xs)
    return xs


def rollout(
    p: VehicleParams,
    x0: Array,
    taus: Array,
    dt: Array | float,
    method: str = "rk4",
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
    check: bool = True,
) -> Array:
    """Integrates T steps with ``lax.scan``.

    Args:
      x0: (12,) initial state.
      taus: (T, 6) body wrench per step.
      check: with concrete inputs, raise :class:`NonFiniteError` at the first
        non-finite step (a host sync; ignored under jit/vmap/grad).

    Returns:
      (T+1, 12) states; row 0 is x0.
    """
    return _checked_rollout(step, 12, p, x0, taus, dt, method, current, current_model, check)


def derivative_quat(
    p: VehicleParams, xq: Array, tau: Array, current: Array | None = None, *, current_model: CurrentModel = "3d"
) -> Array:
    """x_dot of the 13-state [n_p_b (3,), n_q_b wxyz (4,), nu (6,)]."""
    q, nu = xq[3:7], xq[7:]
    R = rotation_matrix_from_quat(q)
    nu_dot = accel_R(p, R, nu, tau, current, current_model=current_model)
    return jnp.concatenate([R @ nu[:3], quat_derivative(q, nu[3:]), nu_dot])


def step_quat(
    p: VehicleParams,
    xq: Array,
    tau: Array,
    dt: Array | float,
    method: str = "rk4",
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
) -> Array:
    """Advances the 13-state (quaternion attitude) by dt and renormalises q."""
    f = lambda s: derivative_quat(p, s, tau, current, current_model=current_model)  # noqa: E731
    x1 = integrate(f, xq, jnp.asarray(dt, xq.dtype), method, split=7)
    return jnp.concatenate([x1[:3], quat_normalize(x1[3:7]), x1[7:]])


def rollout_quat(
    p: VehicleParams,
    x0: Array,
    taus: Array,
    dt: Array | float,
    method: str = "rk4",
    current: Array | None = None,
    *,
    current_model: CurrentModel = "3d",
    check: bool = True,
) -> Array:
    """Like :func:`rollout` for the 13-state quaternion form: (T+1, 13)."""
    return _checked_rollout(step_quat, 13, p, x0, taus, dt, method, current, current_model, check)
