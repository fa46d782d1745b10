"""Benchmarks of the swarm closed loops, float32, compile excluded (one warm-up call per batch
size), results blocked on:

* §7.1: 5 vehicles, potentials + comms + PID + allocation + thruster lag + RK4 Fossen dynamics,
  in vehicle-steps/s = scenarios x 5 x steps / wall;
* §7.3: 4 I-AUVs, potentials + comms + 6-DOF PID + CLIK + the closed-chain multibody (DAE (5.15),
  semi-implicit Euler), in I-AUV-steps/s = scenarios x 4 x steps / wall.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["run"]


def run(sizes: list[int], *, steps: int, repeats: int) -> list[dict]:
    """Rows of both closed loops: :func:`run_7_1` then :func:`run_7_3`."""
    return run_7_1(sizes, steps=steps, repeats=repeats) + run_7_3(sizes, steps=steps, repeats=repeats)


def _best(fn, arg, repeats):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(arg))
    compile_s = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(arg))
        best = min(best, time.perf_counter() - t0)
    return best, compile_s


def run_7_3(sizes: list[int], *, steps: int, repeats: int) -> list[dict]:
    """§7.3 rows: the best of ``repeats`` timed rollouts of ``steps`` steps per batch size (the
    compile, about a minute on a 2-core CPU, is reported as ``compile_s``)."""
    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    spec = sc.transport_7_3(dtype=jnp.float32)
    world = spec.world
    fn = jax.jit(jax.vmap(lambda s: sim.transport_rollout(world, s, steps)[0].x))
    rows = []
    for size in sizes:
        keys = jax.random.split(jax.random.key(0), size)
        s0 = jax.vmap(lambda k: sim.transport_init(world, spec.qs0, k))(keys)
        best, compile_s = _best(fn, s0, repeats)
        rows.append(dict(name="transport_7_3_closed_loop", batch=size, vehicles=4, steps=steps, wall_s=best,
                         compile_s=compile_s, vehicle_steps_per_s=size * 4 * steps / best,
                         iauv_steps_per_s=size * 4 * steps / best, device=str(jax.devices()[0]), dtype="float32"))
    return rows


def run_7_1(sizes: list[int], *, steps: int, repeats: int) -> list[dict]:
    """§7.1 rows: the best of ``repeats`` timed rollouts of ``steps`` steps per batch size."""
    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    spec = sc.swarm_7_1(dtype=jnp.float32)
    world = spec.world
    n_veh = spec.eta0.shape[0]
    fn = jax.jit(jax.vmap(lambda s: sim.rollout(world, s, steps)[0].x))
    rows = []
    for size in sizes:
        rng = np.random.default_rng(size)
        eta0 = jnp.asarray(np.asarray(spec.eta0)[None] + rng.normal(0, 0.3, (size, n_veh, 6)) * [1, 1, 1, 0, 0, 1],
                           jnp.float32)
        keys = jax.random.split(jax.random.key(0), size)
        s0 = jax.vmap(lambda e, k: sim.init_state(world, e, k))(eta0, keys)
        t0 = time.perf_counter()
        jax.block_until_ready(fn(s0))
        compile_s = time.perf_counter() - t0
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(s0))
            best = min(best, time.perf_counter() - t0)
        rows.append(dict(name="swarm_7_1_closed_loop", batch=size, vehicles=n_veh, steps=steps, wall_s=best,
                         compile_s=compile_s, vehicle_steps_per_s=size * n_veh * steps / best,
                         device=str(jax.devices()[0]), dtype="float32"))
    return rows


if __name__ == "__main__":
    import json

    for row in run([1, 16], steps=200, repeats=3):
        print(json.dumps(row))
