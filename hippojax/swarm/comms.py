"""What each vehicle knows of the others: USBL positions relayed by a supervisor and ranges
from acoustic-modem time of flight, over a TDMA schedule, with delay, dropout and noise.

The thesis assumes "communication always possible, delays negligible" (§6.2); that is the
setting :meth:`CommsParams.perfect`. The model (a fixed-shape, jittable state machine):

* TDMA: time is cut into slots of ``slot_s``; in slot k (mod N) vehicle k pings. Every other
  vehicle measures its range from the time of flight, tof = d / c (c = 1500 m/s), with
  Gaussian timing noise of std ``range_sigma / c``, and receives from the supervisor the USBL
  fix of vehicle k (std ``usbl_sigma`` per axis). ``slot_s = 0`` lets every vehicle ping
  every step (no TDMA).
* delay: what arrives describes the world ``delay_s`` ago (acoustic latency, relay and
  processing); the past true positions live in a ring buffer of ``history`` steps (static),
  the delay is rounded to whole steps and clamped to the buffer. The time of flight itself
  (ms) is far below a step and is not added to the delay.
* messages: one per sender per slot, sent at the slot's first step (with ``slot_s = 0``, one
  every step). Its range noise, USBL noise and dropout are drawn once for that message: the
  receiver does not re-measure during the slot, so noise is not averaged away by the control
  loop's rate.
* dropout: each (receiver, sender) message is lost with probability ``dropout``; the receiver
  keeps its last knowledge.
* knowledge: vehicle i estimates x_j - x_i as range_ij * unit(p_j - p_i), the range from the
  modem and the direction from the relayed USBL fixes (thesis §6.2.1: modulus from the
  modem, direction from the supervisor), both from the same (delayed) ping.
* dead reckoning (``dead_reckoning = 1``, off by default): each message also carries the
  sender's velocity at the ping (the supervisor's USBL track: here its position history
  differenced over one step) and the ping's timestamp; the receiver extrapolates the sender to
  now, x_j(t) ~ x_j(t_m) + v_j(t_m) (t - t_m), and subtracts its own displacement since t_m
  (its own navigation is exact): rel = rel_m + v_j(t_m) (t - t_m) - (x_i(t) - x_i(t_m)). Without
  it a 1 s delay lets closing vehicles come closer than d_c by about their closing speed x 1 s
  (0.72 m in §7.1 against d_c = 1 m).

Randomness only from the explicit key in the state.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from hippojax.types import Array, check_leaves, pytree_dataclass, static

from .potentials import safe_norm

__all__ = ["CommsParams", "CommsState", "comms_init", "comms_step", "SOUND_SPEED"]

SOUND_SPEED = 1500.0  # m/s, nominal in sea water (thesis §6.2: ranges from modem time of flight)


@pytree_dataclass
class CommsParams:
    """delay_s, dropout (probability), range_sigma (m), usbl_sigma (m), slot_s (s), sound_speed
    (m/s), dead_reckoning (0 off, 1 on; a float leaf so that switching it does not recompile):
    () arrays. history (static): ring-buffer length in steps (>= delay/dt + 2)."""

    delay_s: Array
    dropout: Array
    range_sigma: Array
    usbl_sigma: Array
    slot_s: Array
    sound_speed: Array
    dead_reckoning: Array
    history: int = static(1)

    @classmethod
    def create(cls, *, delay_s: Any = 0.0, dropout: Any = 0.0, range_sigma: Any = 0.0, usbl_sigma: Any = 0.0,
               slot_s: Any = 0.0, sound_speed: Any = SOUND_SPEED, dead_reckoning: Any = 0.0, history: int = 1,
               dtype: Any = None) -> CommsParams:
        dtype = dtype or jnp.result_type(float)
        if float(dead_reckoning) not in (0.0, 1.0):
            raise ValueError(f"CommsParams.dead_reckoning must be 0 or 1, got {dead_reckoning!r}")
        vals = dict(delay_s=delay_s, dropout=dropout, range_sigma=range_sigma, usbl_sigma=usbl_sigma, slot_s=slot_s,
                    sound_speed=sound_speed, dead_reckoning=dead_reckoning)
        for k, v in vals.items():
            if float(v) < 0:
                raise ValueError(f"CommsParams.{k} must be >= 0, got {v!r}")
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"CommsParams.dropout must be in [0, 1), got {dropout!r}")
        if float(sound_speed) <= 0:
            raise ValueError(f"CommsParams.sound_speed must be > 0, got {sound_speed!r}")
        if int(history) < 1:
            raise ValueError(f"CommsParams.history must be >= 1 step, got {history!r}")
        out = cls(**{k: jnp.asarray(v, dtype) for k, v in vals.items()}, history=int(history))
        check_leaves(out)
        return out

    @classmethod
    def perfect(cls, dtype: Any = None) -> CommsParams:
        """The thesis's assumption: every range and position, every step, exact, no delay."""
        return cls.create(dtype=dtype)


@pytree_dataclass
class CommsState:
    """hist: (H, N, 3) past true positions (ring buffer), head: () int32 index of the newest,
    step: () int32 steps since start, rel_dir: (N, N, 3) last known unit(p_j - p_i),
    rel_range: (N, N) last known range, m, age: (N, N) steps since that knowledge's ping,
    own_then: (N, N, 3) receiver i's position at the ping of j's last message, m,
    vel_then: (N, N, 3) j's velocity in that message, m/s (n), key."""

    hist: Array
    head: Array
    step: Array
    rel_dir: Array
    rel_range: Array
    age: Array
    own_then: Array
    vel_then: Array
    key: Array


def _geometry(p_obs: Array) -> tuple[Array, Array]:
    d = p_obs[None, :, :] - p_obs[:, None, :]  # (N, N, 3): p_j - p_i
    r = safe_norm(d)
    safe = jnp.where(r > 0, r, 1.0)
    return d / safe[..., None], r


def comms_init(params: CommsParams, x: Array, key: Array) -> CommsState:
    """Every vehicle starts knowing the true initial configuration. x: (N, 3) m."""
    n = x.shape[0]
    hist = jnp.broadcast_to(x, (params.history, n, 3))
    u, r = _geometry(x)
    zero = jnp.zeros((), jnp.int32)
    return CommsState(hist=hist, head=zero, step=zero, rel_dir=u, rel_range=r,
                      age=jnp.zeros((n, n), jnp.int32), own_then=jnp.broadcast_to(x[:, None, :], (n, n, 3)),
                      vel_then=jnp.zeros((n, n, 3), x.dtype), key=key)


def comms_step(params: CommsParams, state: CommsState, x: Array, dt: Array) -> tuple[Array, CommsState]:
    """One comms tick.

    Args:
      x: (N, 3) true positions now, m.  dt: () step, s.

    Returns:
      rel (N, N, 3): rel[i, j] = what i knows of x_j - x_i, m (rel[i, i] = 0), and the next state.
    """
    H = params.history
    n = x.shape[0]
    dtype = x.dtype
    head = (state.head + 1) % H
    hist = state.hist.at[head].set(x)
    k_delay = jnp.clip(jnp.round(params.delay_s / dt).astype(jnp.int32), 0, H - 1)
    x_then = hist[(head - k_delay) % H]
    # the sender's velocity at the ping, from the track (one step back; at rest before the start)
    k_prev = jnp.minimum(k_delay + 1, jnp.minimum(state.step + 1, H - 1))
    v_then = (x_then - hist[(head - k_prev) % H]) / dt * (k_prev > k_delay).astype(dtype)

    key, k_drop, k_range, k_usbl = jax.random.split(state.key, 4)
    # TDMA: which sender pings in this step's slot (every sender when slot_s = 0), once per slot.
    t = state.step.astype(dtype) * dt
    slot_len = jnp.where(params.slot_s > 0, params.slot_s, 1.0)
    slot_abs = jnp.floor(t / slot_len).astype(jnp.int32)
    prev_abs = jnp.floor((t - dt) / slot_len).astype(jnp.int32)
    slot = slot_abs % n
    new_slot = (params.slot_s <= 0) | (state.step == 0) | (slot_abs != prev_abs)
    senders = jnp.arange(n, dtype=jnp.int32)
    pinging = new_slot & ((params.slot_s <= 0) | (senders == slot))  # (N,)
    kept = jax.random.uniform(k_drop, (n, n), dtype) >= params.dropout
    received = pinging[None, :] & kept  # (receiver i, sender j)

    p_usbl = x_then + params.usbl_sigma * jax.random.normal(k_usbl, (n, 3), dtype)
    u, _ = _geometry(p_usbl)
    r_true = safe_norm(x_then[None, :, :] - x_then[:, None, :])
    tof = r_true / params.sound_speed + (params.range_sigma / params.sound_speed) * jax.random.normal(
        k_range, (n, n), dtype)
    r_meas = jnp.abs(params.sound_speed * tof)

    rel_dir = jnp.where(received[..., None], u, state.rel_dir)
    rel_range = jnp.where(received, r_meas, state.rel_range)
    age = jnp.where(received, k_delay, state.age + 1)
    own_then = jnp.where(received[..., None], x_then[:, None, :], state.own_then)
    vel_then = jnp.where(received[..., None], v_then[None, :, :], state.vel_then)
    eye = jnp.eye(n, dtype=dtype)
    off = (1.0 - eye)[..., None]
    # dead reckoning (module doc): the sender moved on at its last velocity, the receiver by its own track
    dr = vel_then * (age.astype(dtype) * dt)[..., None] - (x[:, None, :] - own_then)
    rel = (rel_dir * rel_range[..., None] + params.dead_reckoning * dr) * off
    nxt = CommsState(hist=hist, head=head, step=state.step + 1, rel_dir=rel_dir, rel_range=rel_range, age=age,
                     own_then=own_then, vel_then=vel_then, key=key)
    return rel, nxt
