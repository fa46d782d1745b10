"""Benchmark of the §7.1 closed loop: 5 vehicles, potentials + comms + PID + allocation +
thruster lag + RK4 Fossen dynamics, in vehicle-steps/s = scenarios x 5 x steps / wall.

float32, compile excluded (one warm-up call per batch size), results blocked on.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["run"]


def run(sizes: list[int], *, steps: int, repeats: int) -> list[dict]:
    """One row per batch size: the best of ``repeats`` timed rollouts of ``steps`` steps."""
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

    for row in run([1, 16, 128], steps=200, repeats=3):
        print(json.dumps(row))
