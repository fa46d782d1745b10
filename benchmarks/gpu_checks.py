"""GPU correctness checks run beside the benchmarks (one device call): the I-AUV's Pallas
kernel, its structure-of-arrays XLA scan and the generic vmapped step must agree on the
card in float32, and the float32 §7.3 closed loop must stay finite.

Usage (on the GPU machine): python benchmarks/gpu_checks.py OUT.json [--only=multibody_agreement] [--small]
"""

from __future__ import annotations

import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np


def multibody_agreement(batch: int = 4096, steps: int = 200) -> dict:
    from hippojax.dynamics import multibody as mb
    from hippojax.vehicles._iauv import iauv

    mp = iauv(dtype=jnp.float32).multibody.astype(jnp.float32)
    model = mb.MultibodySoA.from_params(mp)
    rng = np.random.default_rng(1)
    x0 = np.zeros((batch, 27), np.float32)
    x0[:, 3] = 1.0
    x0[:, 7:14] = rng.uniform(-1, 1, (batch, 7))
    x0[:, 14:] = rng.normal(scale=0.1, size=(batch, 13))
    # body wrench ~2 N, joint torques ~0.02 N m: the wrist's inertia is tiny, and 2 N m there spun it to
    # ~3e3 rad/s in 0.2 s, where rk4 at 1 ms is meaningless and float32 rounding decides the trajectory
    tau = np.concatenate([rng.normal(scale=2.0, size=(batch, 6)), rng.normal(scale=0.02, size=(batch, 7))],
                         axis=1).astype(np.float32)
    x0, tau = jnp.asarray(x0), jnp.asarray(tau)
    cur = (0.1, 0.0, 0.0)
    dt = 1e-3
    pallas = mb.rollout_pallas(model, x0, tau, dt, steps, cur, interpret=jax.devices()[0].platform == "cpu")
    soa = mb.rollout_soa(model, x0, tau, dt, steps, jnp.asarray(cur, jnp.float32))

    @jax.jit
    def generic(x):
        c = jnp.asarray(cur, jnp.float32)
        body = lambda x, _: (jax.vmap(lambda xi, ti: mb.step(mp, xi, ti, jnp.float32(dt), "rk4", c))(x, tau), None)  # noqa: E731
        return jax.lax.scan(body, x, None, length=steps)[0]

    gen = generic(x0)
    # float64 on the CPU for a small subset as the reference
    with jax.default_device(jax.devices("cpu")[0]):
        jax.config.update("jax_enable_x64", True)
        mp64 = iauv(dtype=jnp.float64).multibody
        m64 = mb.MultibodySoA.from_params(mp64)
        k = min(64, batch)
        ref = np.asarray(mb.rollout_soa(m64, jnp.asarray(np.asarray(x0[:k]), jnp.float64),
                                        jnp.asarray(np.asarray(tau[:k]), jnp.float64), dt, steps,
                                        jnp.asarray(cur, jnp.float64)))
        jax.config.update("jax_enable_x64", False)
    P, S, G = (np.asarray(a, np.float64) for a in (pallas, soa, gen))
    scale = np.maximum(np.abs(S), 1.0)
    out = dict(batch=batch, steps=steps,
               finite=bool(np.isfinite(P).all() and np.isfinite(S).all() and np.isfinite(G).all()),
               max_rel_pallas_vs_soa=float(np.max(np.abs(P - S) / scale)),
               max_rel_soa_vs_generic=float(np.max(np.abs(S - G) / scale)),
               max_rel_pallas_vs_f64=float(np.max(np.abs(P[:k] - ref) / np.maximum(np.abs(ref), 1.0))),
               max_rel_generic_vs_f64=float(np.max(np.abs(G[:k] - ref) / np.maximum(np.abs(ref), 1.0))),
               lane_quantiles_50_90_100_pallas_vs_f64=np.quantile(
                   np.max(np.abs(P[:k] - ref) / np.maximum(np.abs(ref), 1.0), axis=1), [0.5, 0.9, 1.0]).tolist(),
               max_abs_rate_f64=float(np.max(np.abs(ref[:, 13:]))))
    return out


def transport_finite(batch: int = 256, steps: int = 400) -> dict:
    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    spec = sc.transport_7_3(dtype=jnp.float32)
    world = spec.world
    fn = jax.jit(jax.vmap(lambda s: sim.transport_rollout(world, s, steps)[0].x))
    keys = jax.random.split(jax.random.key(0), batch)
    s0 = jax.vmap(lambda k: sim.transport_init(world, spec.qs0, k))(keys)
    t = time.perf_counter()
    x = np.asarray(fn(s0))
    return dict(batch=batch, steps=steps, wall_s_incl_compile=time.perf_counter() - t,
                nonfinite_scenarios=int((~np.isfinite(x.reshape(batch, -1)).all(axis=1)).sum()))


def main() -> int:
    out = {"device": str(jax.devices()[0]), "jax": jax.__version__}
    small = "--small" in sys.argv  # a CPU smoke run of this script
    args = {"multibody_agreement": dict(batch=8, steps=3) if small else {},
            "transport_float32": dict(batch=2, steps=3) if small else {}}
    checks = (("multibody_agreement", multibody_agreement), ("transport_float32", transport_finite))
    only = [a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--only=")]
    for name, fn in checks:
        if only and name not in only[0].split(","):
            continue
        try:
            out[name] = fn(**args[name])
        except Exception as e:  # noqa: BLE001  (record and go on: one device call)
            out[name] = {"error": f"{type(e).__name__}: {e}"[:400]}
        print(name, json.dumps(out[name]), flush=True)
    paths = [a for a in sys.argv[1:] if not a.startswith("--")]
    if paths:
        with open(paths[0], "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
