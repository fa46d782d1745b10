"""GPU measurements of the Fossen core beyond ``hippojax bench``: the Pallas kernel's
correctness on the card, its block/warp choice, and batch sizes up to 1.6e7.

Usage (on a GPU machine, repo root): python benchmarks/gpu_core.py OUT.json
"""

from __future__ import annotations

import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from hippojax import vehicles
from hippojax._bench._timing import card_ceilings, device_info, time_call
from hippojax._bench.core import step_cost
from hippojax.dynamics._pallas import rollout_pallas
from hippojax.dynamics._structured import StructuredVehicle, rollout_soa


def main(out_path: str) -> None:
    p = vehicles.feelhippo(dtype=jnp.float32)
    sv = StructuredVehicle.from_params(p)
    dt = jnp.float32(0.05)
    rows = []
    # 1. correctness on the card: kernel vs the XLA structured path, fresh random inputs
    for n, steps in ((1000, 200), (100_000, 500)):
        k1, k2 = jax.random.split(jax.random.PRNGKey(n))
        x0 = jax.random.uniform(k1, (n, 12), jnp.float32, -0.5, 0.5)
        tau = jax.random.uniform(k2, (n, 6), jnp.float32, -3.0, 3.0)
        a = np.asarray(rollout_pallas(sv, x0, tau, dt, steps), np.float64)
        b = np.asarray(rollout_soa(sv, x0, tau, dt, steps), np.float64)
        rel = float(np.linalg.norm(a - b) / np.linalg.norm(b))
        rows.append({"check": "pallas_vs_xla", "batch": n, "steps": steps, "rel_err": rel,
                     "finite": bool(np.isfinite(a).all())})
        print(rows[-1], flush=True)
    # 2. block / warps sweep at 1e6 vehicles, 1000 steps per kernel
    n, steps = 1_000_000, 1000
    k1, k2 = jax.random.split(jax.random.PRNGKey(1))
    x0 = jax.random.uniform(k1, (n, 12), jnp.float32, -0.5, 0.5)
    tau = jax.random.uniform(k2, (n, 6), jnp.float32, -3.0, 3.0)
    best = None
    for block in (128, 256, 512):
        for warps in (2, 4):
            if block // (32 * warps) < 1:
                continue
            fn = jax.jit(lambda x, t, b=block, w=warps: rollout_pallas(sv, x, t, dt, steps, block=b, num_warps=w))
            try:
                first, wall = time_call(fn, x0, tau, repeats=3)
                r = {"name": "structured_pallas", "batch": n, "steps": steps, "block": block, "num_warps": warps,
                     "wall_s": wall, "vehicle_steps_per_s": n * steps / wall}
                if best is None or r["vehicle_steps_per_s"] > best["vehicle_steps_per_s"]:
                    best = r
            except Exception as e:  # noqa: BLE001
                r = {"name": "structured_pallas", "block": block, "num_warps": warps, "error": str(e)[:300]}
            rows.append(r)
            print(r, flush=True)
    # 3. batch sweep with the best configuration, and the XLA structured path beside it
    for n in (10_000, 100_000, 1_000_000, 4_000_000, 16_000_000):
        k1, k2 = jax.random.split(jax.random.PRNGKey(n))
        x0 = jax.random.uniform(k1, (n, 12), jnp.float32, -0.5, 0.5)
        tau = jax.random.uniform(k2, (n, 6), jnp.float32, -3.0, 3.0)
        for name, fn, k in (
            ("structured_pallas", jax.jit(lambda x, t: rollout_pallas(sv, x, t, dt, 1000, block=best["block"],
                                                                      num_warps=best["num_warps"])), 1000),
            ("structured_xla", jax.jit(lambda x, t: rollout_soa(sv, x, t, dt, 200)), 200),
        ):
            try:
                first, wall = time_call(fn, x0, tau, repeats=3)
                r = {"name": name, "batch": n, "steps": k, "wall_s": wall, "vehicle_steps_per_s": n * k / wall}
            except Exception as e:  # noqa: BLE001
                r = {"name": name, "batch": n, "error": str(e)[:300]}
            rows.append(r)
            print(r, flush=True)
    meta = {"device": device_info(), "ceilings": card_ceilings(), "step_cost": step_cost(), "best_pallas": best}
    with open(out_path, "w") as f:
        json.dump({"meta": meta, "rows": rows}, f, indent=1)
    print(json.dumps(meta, indent=1))


if __name__ == "__main__":
    main(sys.argv[1])
