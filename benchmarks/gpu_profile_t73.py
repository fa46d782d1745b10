"""Where the §7.3 closed loop's GPU time goes: one profiled rollout, kernels ranked by time.

Usage (device machine, repo root on PYTHONPATH): python3 benchmarks/gpu_profile_t73.py OUT_DIR [BATCH] [STEPS]

Times the rollout (compile excluded, best of 2), then traces one more call with
``jax.profiler.trace`` and aggregates the device plane's kernel events by name
(``jax.profiler.ProfileData``). Writes OUT_DIR/profile_t73.json (the ranked kernels, each with its
share of the traced device time) and OUT_DIR/t73_hlo.txt (the optimised HLO, to map fusion names
to their ops), and prints the top 40.
"""

from __future__ import annotations

import collections
import glob
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np


def _aggregate(trace_dir: str) -> dict:
    files = sorted(glob.glob(os.path.join(trace_dir, "**", "*.xplane.pb"), recursive=True))
    if not files:
        return {"error": f"no xplane.pb under {trace_dir}"}
    pd = jax.profiler.ProfileData.from_file(files[-1])
    out = {}
    for plane in pd.planes:
        if not (plane.name.startswith("/device:GPU") or plane.name.startswith("/host:CPU")):
            continue
        for line in plane.lines:
            agg = collections.defaultdict(lambda: [0, 0.0])
            for ev in line.events:
                a = agg[ev.name]
                a[0] += 1
                a[1] += ev.duration_ns
            if not agg:
                continue
            total = sum(v[1] for v in agg.values())
            ranked = sorted(agg.items(), key=lambda kv: -kv[1][1])
            out[f"{plane.name} | {line.name}"] = dict(
                total_ms=total / 1e6, n_events=sum(v[0] for v in agg.values()), n_names=len(agg),
                top=[dict(name=k, count=v[0], ms=v[1] / 1e6, share=v[1] / total) for k, v in ranked[:60]])
    return out


def main() -> None:
    out_dir = sys.argv[1]
    batch = int(sys.argv[2]) if len(sys.argv) > 2 else 100_000
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 200
    os.makedirs(out_dir, exist_ok=True)
    from hippojax import sim
    from hippojax.swarm import scenarios as sc

    spec = sc.transport_7_3(dtype=jnp.float32)
    world = spec.world
    fn = jax.jit(jax.vmap(lambda s: sim.transport_rollout(world, s, steps)[0].x))
    s0 = jax.jit(jax.vmap(lambda k: sim.transport_init(world, spec.qs0, k)))(jax.random.split(jax.random.key(0), batch))
    t0 = time.perf_counter()
    compiled = fn.lower(s0).compile()
    jax.block_until_ready(compiled(s0))
    compile_s = time.perf_counter() - t0
    with open(os.path.join(out_dir, "t73_hlo.txt"), "w") as f:
        f.write(compiled.as_text())
    best = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        x = jax.block_until_ready(compiled(s0))
        best = min(best, time.perf_counter() - t0)
    rate = batch * 4 * steps / best
    row = dict(batch=batch, steps=steps, wall_s=best, compile_s=compile_s, iauv_steps_per_s=rate,
               nonfinite=int(np.sum(~np.all(np.isfinite(np.asarray(x)), axis=1))), device=str(jax.devices()[0]))
    print(json.dumps(row), flush=True)
    trace_dir = os.path.join("/tmp", "t73_trace")
    with jax.profiler.trace(trace_dir):
        jax.block_until_ready(compiled(s0))
    prof = _aggregate(trace_dir)
    with open(os.path.join(out_dir, "profile_t73.json"), "w") as f:
        json.dump(dict(row=row, lines=prof), f, indent=1)
    for key, line in prof.items():
        if not isinstance(line, dict) or line["total_ms"] < 1:
            continue
        print(f"== {key}: {line['total_ms']:.1f} ms, {line['n_events']} events, {line['n_names']} names")
        for e in line["top"][:40]:
            print(f"  {e['share'] * 100:5.1f}%  {e['ms']:9.2f} ms  x{e['count']:<6d} {e['name'][:110]}")


if __name__ == "__main__":
    main()
