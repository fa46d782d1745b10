"""Many rk4 steps per GPU kernel, the state kept in registers (Pallas, Triton backend).

Plain XLA runs one kernel per scan step, so every step reads and writes the whole
state from memory (96 bytes per vehicle-step in float32): that is the memory roofline
DESIGN.md describes. This kernel loads each block of vehicles once, runs ``steps``
rk4 steps of the structured model (``_structured.derivative_soa``, the very same
function the XLA path uses) in registers and writes the final state once. It is a
forward-only fast path for sweeps; gradients use the XLA path.

``interpret=True`` runs the kernel through the Pallas interpreter on any backend:
the tests use it to check the kernel against ``rollout_soa`` on the CPU.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from hippojax.types import Array

from ._structured import StructuredVehicle, from_soa, rk4_soa, to_soa

__all__ = ["rollout_pallas"]

_N_STATE, _N_TAU, _N_COEFF = 12, 6, 29


def _kernel(*refs, steps: int):
    x_refs = refs[:_N_STATE]
    tau_refs = refs[_N_STATE:_N_STATE + _N_TAU]
    c_refs = refs[_N_STATE + _N_TAU:_N_STATE + _N_TAU + _N_COEFF]
    dt_ref = refs[_N_STATE + _N_TAU + _N_COEFF]
    out_refs = refs[_N_STATE + _N_TAU + _N_COEFF + 1:]
    X = tuple(r[...] for r in x_refs)
    T = tuple(r[...] for r in tau_refs)
    C = tuple(r[...] for r in c_refs)
    dt = dt_ref[...]
    X = jax.lax.fori_loop(0, steps, lambda _, s: rk4_soa(C, s, T, dt), X)
    for r, x in zip(out_refs, X):
        r[...] = x


@partial(jax.jit, static_argnames=("steps", "block", "num_warps", "interpret"))
def rollout_pallas(sv: StructuredVehicle, x0: Array, tau: Array, dt: Array | float, steps: int,
                   block: int = 128, num_warps: int = 4, interpret: bool = False) -> Array:
    """``steps`` rk4 steps of N vehicles in one kernel launch; final states only.

    Args:
      sv: structured coefficients, shared or per vehicle.
      x0: (N, 12) states.  tau: (N, 6) wrenches held over the run.  dt: () s.
      block: vehicles per program (a power of 2); N is padded up to a multiple.

    Returns:
      (N, 12) states after ``steps`` steps, as :func:`rollout_soa` would give.
    """
    from jax.experimental import pallas as pl
    from jax.experimental.pallas import triton as pltriton

    n = x0.shape[0]
    n_pad = -(-n // block) * block
    pad = lambda a: jnp.pad(a, (0, n_pad - n))  # noqa: E731
    cols = [pad(jnp.broadcast_to(jnp.asarray(c, x0.dtype), (n,))) for c in sv.columns()]
    X = [pad(a) for a in to_soa(x0)]
    T = [pad(a) for a in to_soa(tau)]
    dts = pad(jnp.full((n,), dt, x0.dtype))
    spec = pl.BlockSpec((block,), lambda i: (i,))
    n_in = _N_STATE + _N_TAU + _N_COEFF + 1
    out = pl.pallas_call(
        partial(_kernel, steps=steps),
        out_shape=[jax.ShapeDtypeStruct((n_pad,), x0.dtype)] * _N_STATE,
        grid=(n_pad // block,),
        in_specs=[spec] * n_in,
        out_specs=[spec] * _N_STATE,
        compiler_params=None if interpret else pltriton.CompilerParams(num_warps=num_warps, num_stages=1),
        interpret=interpret,
        name="hippojax_rk4_structured",
    )(*X, *T, *cols, dts)
    return from_soa(tuple(o[:n] for o in out))
