"""Benchmarks of the swarm closed loops, float32, compile excluded (one warm-up call per batch
size), results blocked on:

* §7.1: 5 vehicles, potentials + comms + PID + allocation + thruster lag + RK4 Fossen dynamics,
  in vehicle-steps/s = scenarios x 5 x steps / wall;
* §7.3: 4 I-AUVs, potentials + comms + 6-DOF PID + CLIK + the closed-chain multibody (DAE (5.15),
  semi-implicit Euler), in I-AUV-steps/s = scenarios x 4 x steps / wall.

Each row also carries XLA's cost analysis of the compiled rollout per scenario (the scan body is
counted once: ``flops_per_step``, ``bytes_per_step`` are what one world step of one scenario
costs, bytes as XLA's per-op estimate), and
``nonfinite_scenarios``, the count of scenarios whose final state is not finite. A row that
fails (out of memory, a compile error) is recorded with its ``error`` and the next size runs.
"""

from __future__ import annotations

import time
import traceback

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["run", "run_7_1", "run_7_3", "cost_per_step"]


def run(sizes: list[int], *, steps: int, repeats: int) -> list[dict]:
    """Rows of both closed loops: :func:`run_7_1` then :func:`run_7_3`."""
    return run_7_1(sizes, steps=steps, repeats=repeats) + run_7_3(sizes, steps=steps, repeats=repeats)


def cost_per_step(compiled, scenarios: int, steps: int) -> dict:
    """XLA's cost analysis of a compiled rollout, per scenario-step (empty if unavailable).

    XLA counts a while loop's body once, not times its trip count, so the scan's body (one world
    step of the whole batch) dominates the totals and they are divided by the scenarios only;
    ``steps`` is kept for the check that the rollout really is one loop."""
    try:
        ca = compiled.cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca
        n = scenarios
        return dict(flops_per_step=float(ca.get("flops", np.nan)) / n,
                    transcendentals_per_step=float(ca.get("transcendentals", np.nan)) / n,
                    bytes_per_step=float(ca.get("bytes accessed", np.nan)) / n)
    except Exception:  # noqa: BLE001 - cost analysis is backend-dependent; the timing still stands
        return {}


def _row(name: str, size: int, vehicles: int, steps: int, repeats: int, fn, s0, rate_key: str) -> dict:
    base = dict(name=name, batch=size, vehicles=vehicles, steps=steps, device=str(jax.devices()[0]), dtype="float32")
    try:
        t0 = time.perf_counter()
        compiled = fn.lower(s0).compile()
        out = jax.block_until_ready(compiled(s0))
        compile_s = time.perf_counter() - t0
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = jax.block_until_ready(compiled(s0))
            best = min(best, time.perf_counter() - t0)
        bad = int(np.sum(~np.all(np.isfinite(np.asarray(out).reshape(size, -1)), axis=1)))
        row = dict(base, wall_s=best, compile_s=compile_s, vehicle_steps_per_s=size * vehicles * steps / best,
                   nonfinite_scenarios=bad, **cost_per_step(compiled, size, steps))
        if rate_key != "vehicle_steps_per_s":
            row[rate_key] = row["vehicle_steps_per_s"]
        if bad:
            row["error"] = f"{bad} of {size} scenarios non-finite"
        return row
    except Exception as e:  # noqa: BLE001 - one failing size (e.g. out of memory) must not lose the others
        return dict(base, error=f"{type(e).__name__}: {str(e).splitlines()[0][:300] if str(e) else ''}",
                    traceback=traceback.format_exc(limit=3)[-2000:])


def run_7_3(sizes: list[int], *, steps: int, repeats: int) -> list[dict]:
    """§7.3 rows: the best of ``repeats`` timed rollouts of ``steps`` steps per batch size (the
    compile, about a minute on a 2-core CPU, is reported as ``compile_s``)."""
    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    spec = sc.transport_7_3(dtype=jnp.float32)
    world = spec.world
    fn = jax.jit(jax.vmap(lambda s: sim.transport_rollout(world, s, steps)[0].x))
    init = jax.jit(jax.vmap(lambda k: sim.transport_init(world, spec.qs0, k)))
    rows = []
    for size in sizes:
        try:
            s0 = init(jax.random.split(jax.random.key(0), size))
        except Exception as e:  # noqa: BLE001
            rows.append(dict(name="transport_7_3_closed_loop", batch=size,
                             error=f"init: {type(e).__name__}: {e}"[:300]))
            continue
        rows.append(_row("transport_7_3_closed_loop", size, 4, steps, repeats, fn, s0, "iauv_steps_per_s"))
        del s0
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
        try:
            rng = np.random.default_rng(size)
            eta0 = jnp.asarray(np.asarray(spec.eta0)[None] + rng.normal(0, 0.3, (size, n_veh, 6)) * [1, 1, 1, 0, 0, 1],
                               jnp.float32)
            keys = jax.random.split(jax.random.key(0), size)
            s0 = jax.vmap(lambda e, k: sim.init_state(world, e, k))(eta0, keys)
        except Exception as e:  # noqa: BLE001
            rows.append(dict(name="swarm_7_1_closed_loop", batch=size, error=f"init: {type(e).__name__}: {e}"[:300]))
            continue
        rows.append(_row("swarm_7_1_closed_loop", size, n_veh, steps, repeats, fn, s0, "vehicle_steps_per_s"))
        del s0
    return rows


if __name__ == "__main__":
    import json

    for row in run([1, 16], steps=200, repeats=3):
        print(json.dumps(row))
