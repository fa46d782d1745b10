"""Many I-AUV rk4 steps per GPU kernel, the state kept in registers (Pallas, Triton backend).

As the core's ``dynamics/_pallas.py``: each program loads a block of vehicles once,
runs ``steps`` rk4 steps of ``_soa.rk4_soa`` (the very function the XLA path uses, with
its stages rolled) in registers and writes the final state once. Forward only; gradients
use :func:`hippojax.dynamics.multibody.rollout_soa`.

Coefficients: the I-AUV has ~1300 coefficient columns (281 non-zero for the thesis
model). Passed as (BLOCK,) refs each would need a register per column per vehicle and
spill, so every *shared* coefficient that is concrete (and dt and the current, if
shared and concrete) is baked into the kernel as a compile-time constant: its zeros and
ones fold away and it costs no register. A new model value therefore compiles a new
kernel (cached per value); per-vehicle (B,) columns, and traced values, are passed as
refs. The XLA path keeps "no recompilation when only values change".

``interpret=True`` runs the kernel in the Pallas interpreter on any backend (CPU tests).
The Triton path differs from it only by the compiler parameters.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hippojax.types import Array

from ._soa import MultibodySoA, from_soa, merge_columns, rk4_soa, split_columns, to_soa

__all__ = ["rollout_pallas"]


def _kernel(*refs, n_state, n_tau, static, n_cur, steps, rolled):
    x_refs = refs[:n_state]
    tau_refs = refs[n_state:n_state + n_tau]
    extra = refs[n_state + n_tau:-n_state]
    out_refs = refs[-n_state:]
    X = tuple(r[...] for r in x_refs)
    T = tuple(r[...] for r in tau_refs)
    vals = merge_columns(static, [r[...] for r in extra])
    dt = vals[-1]
    cur = None if n_cur == 0 else vals[-1 - n_cur:-1]
    cols = vals[:len(vals) - 1 - n_cur]
    X = jax.lax.fori_loop(0, steps, lambda _, s: rk4_soa(cols, s, T, dt, cur, rolled), X)
    for r, x in zip(out_refs, X):
        r[...] = x


@partial(jax.jit, static_argnames=("static", "n_cur", "steps", "block", "num_warps", "rolled", "interpret"))
def _rollout(arrays, x0, tau, *, static, n_cur, steps, block, num_warps, rolled, interpret):
    from jax.experimental import pallas as pl
    from jax.experimental.pallas import triton as pltriton

    n = x0.shape[0]
    n_pad = -(-n // block) * block

    def pad(a):
        a = jnp.broadcast_to(jnp.asarray(a, x0.dtype), (n,))
        return jnp.pad(a, (0, n_pad - n), mode="edge")  # edge: padded lanes stay finite

    X = [pad(a) for a in to_soa(x0)]
    T = [pad(a) for a in to_soa(tau)]
    A = [pad(a) for a in arrays]
    n_state = len(X)
    spec = pl.BlockSpec((block,), lambda i: (i,))
    out = pl.pallas_call(
        partial(_kernel, n_state=n_state, n_tau=len(T), static=static, n_cur=n_cur, steps=steps, rolled=rolled),
        out_shape=[jax.ShapeDtypeStruct((n_pad,), x0.dtype)] * n_state,
        grid=(n_pad // block,),
        in_specs=[spec] * (n_state + len(T) + len(A)),
        out_specs=[spec] * n_state,
        compiler_params=None if interpret else pltriton.CompilerParams(num_warps=num_warps, num_stages=1),
        interpret=interpret,
        name="hippojax_iauv_rk4",
    )(*X, *T, *A)
    return from_soa(tuple(o[:n] for o in out))


def _concrete_scalar(x) -> bool:
    return not isinstance(x, jax.core.Tracer) and np.ndim(x) == 0


def rollout_pallas(model: MultibodySoA, x0: Array, tau: Array, dt: Any, steps: int, current: Any = None, *,
                   block: int = 128, num_warps: int = 4, rolled: bool = True, interpret: bool = False) -> Array:
    """``steps`` rk4 steps of B I-AUVs in one kernel launch; final states only.

    Args:
      model: coefficients (concrete; shared values are baked, per-vehicle ones passed).
      x0: (B, 13+2n) states.  tau: (B, 6+n) generalised forces held over the run.
      dt: () s.  current: (3,) or (B, 3) current in n, m/s, or None.
      block: vehicles per program (a power of 2); B is padded up to a multiple.
      num_warps: Triton warps per program (block / (32 num_warps) vehicles per thread).
      rolled: rk4 stages in a loop (one copy of the vector field in the kernel).
      interpret: run in the Pallas interpreter (any backend; for tests).

    Returns:
      (B, 13+2n) states after ``steps`` steps, as :func:`rollout_soa` gives.
    """
    if block & (block - 1):
        raise ValueError(f"block must be a power of 2, got {block}")
    n = model.n_joints
    x0 = jnp.asarray(x0)
    if x0.ndim != 2 or x0.shape[1] != 13 + 2 * n or jnp.shape(tau) != (x0.shape[0], 6 + n):
        raise ValueError(f"x0 (B, {13 + 2 * n}) and tau (B, {6 + n}) expected, got {x0.shape}, {jnp.shape(tau)}")
    cols = list(model.baked())
    extra: list[Any] = []
    if current is not None:
        cur = current if isinstance(current, jax.core.Tracer) else np.asarray(current)
        if jnp.ndim(cur) == 1:
            extra += [float(c) if _concrete_scalar(c) else c for c in cur]
        else:
            extra += [jnp.asarray(cur)[:, i] for i in range(3)]
    extra.append(float(dt) if _concrete_scalar(dt) else dt)
    static, arrays = split_columns(tuple(cols + extra))
    return _rollout(arrays, x0, jnp.asarray(tau, x0.dtype), static=static, n_cur=0 if current is None else 3,
                    steps=steps, block=block, num_warps=num_warps, rolled=rolled, interpret=interpret)
