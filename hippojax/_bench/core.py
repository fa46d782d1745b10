"""Fossen core throughput: vehicle-steps/s of rk4 rollouts, forward and forward+backward.

Rows (FeelHippo, float32, a wrench held per vehicle, final state kept):
  generic_vmap       the general per-vehicle core (``dynamics.step``) vmapped over (N, 12)
  structured_xla     the component-wise structured path over a (12, N) layout, plain XLA
  structured_pallas  the same physics, ``steps`` rk4 steps per GPU kernel (GPU only)
  *_grad             forward+backward: d(sum of final states^2)/d(x0), with remat per step
  numpy_*            one-vehicle NumPy loops in PythonVehicleSimulator's style (CPU only)

vehicle-steps/s = N * steps / median wall time, compile excluded, results blocked.
FLOPs and bytes of one step come from XLA's cost analysis of a single rk4 step over N
vehicles (one kernel per step: the naive layout whose memory roofline DESIGN.md cites).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ._timing import card_ceilings, device_info, time_call

__all__ = ["run", "step_cost"]


def _inputs(n: int, dtype):
    key = jax.random.PRNGKey(0)
    k1, k2 = jax.random.split(key)
    x0 = jax.random.uniform(k1, (n, 12), dtype, -0.3, 0.3).at[:, 2].add(5.0)
    tau = jax.random.uniform(k2, (n, 6), dtype, -3.0, 3.0)
    return x0, tau


def step_cost(n: int = 4096) -> dict[str, float]:
    """FLOPs, transcendentals and bytes per vehicle-step of one structured rk4 step (XLA)."""
    from hippojax import vehicles
    from hippojax.dynamics._structured import StructuredVehicle, rk4_soa

    sv = StructuredVehicle.from_params(vehicles.feelhippo(dtype=jnp.float32))
    X = tuple(jnp.zeros((n,), jnp.float32) for _ in range(12))
    T = tuple(jnp.zeros((n,), jnp.float32) for _ in range(6))
    compiled = jax.jit(lambda X, T: rk4_soa(sv.columns(), X, T, jnp.float32(0.05))).lower(X, T).compile()
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, list) else ca
    return {
        "flops_per_vehicle_step": float(ca.get("flops", float("nan"))) / n,
        "transcendentals_per_vehicle_step": float(ca.get("transcendentals", float("nan"))) / n,
        "bytes_per_vehicle_step": float(ca.get("bytes accessed", float("nan"))) / n,
    }


def _row(name: str, n: int, steps: int, first: float, wall: float, **extra: Any) -> dict[str, Any]:
    return {"name": name, "batch": n, "steps": steps, "compile_s": round(first - wall, 4), "wall_s": wall,
            "vehicle_steps_per_s": n * steps / wall, **extra}


def run(sizes: list[int], *, steps: int = 200, repeats: int = 3, pallas_steps: int = 2000,
        grad: bool = True, numpy_steps: int = 2000, progress=None) -> list[dict[str, Any]]:
    """Measures every row at every size; a row that fails records its error instead."""
    from hippojax import dynamics, vehicles
    from hippojax.dynamics._pallas import rollout_pallas
    from hippojax.dynamics._structured import StructuredVehicle, rollout_soa

    dtype = jnp.float32
    p = vehicles.feelhippo(dtype=dtype)
    sv = StructuredVehicle.from_params(p)
    dt = jnp.asarray(0.05, dtype)
    on_gpu = device_info()["platform"] == "gpu"

    def generic(x0, tau):
        def one(x, t):
            return jax.lax.fori_loop(0, steps, lambda _, s: dynamics.step(p, s, t, dt), x)
        return jax.vmap(one)(x0, tau)

    def generic_loss(x0, tau):
        def one(x, t):
            body = jax.checkpoint(lambda s, _: (dynamics.step(p, s, t, dt), None))
            return jax.lax.scan(body, x, None, length=steps)[0]
        return jnp.sum(jax.vmap(one)(x0, tau) ** 2)

    structured = lambda x0, tau: rollout_soa(sv, x0, tau, dt, steps)  # noqa: E731
    structured_loss = lambda x0, tau: jnp.sum(rollout_soa(sv, x0, tau, dt, steps, remat=True) ** 2)  # noqa: E731

    cases: list[tuple[str, Any, int]] = [
        ("generic_vmap", jax.jit(generic), steps),
        ("structured_xla", jax.jit(structured), steps),
    ]
    if on_gpu:
        cases.append(("structured_pallas", jax.jit(lambda x0, tau: rollout_pallas(sv, x0, tau, dt, pallas_steps)),
                      pallas_steps))
    if grad:
        cases += [
            ("generic_vmap_grad", jax.jit(jax.grad(generic_loss)), steps),
            ("structured_xla_grad", jax.jit(jax.grad(structured_loss)), steps),
        ]
    rows: list[dict[str, Any]] = []
    for n in sizes:
        x0, tau = _inputs(n, dtype)
        for name, fn, k in cases:
            try:
                first, wall = time_call(fn, x0, tau, repeats=repeats)
                rows.append(_row(name, n, k, first, wall))
            except Exception as e:  # noqa: BLE001  (an OOM at 1e6 must not lose the other rows)
                rows.append({"name": name, "batch": n, "steps": k, "error": f"{type(e).__name__}: {e}"[:300]})
            if progress is not None:
                progress(rows[-1])
    if not on_gpu and numpy_steps:
        rows += _numpy_rows(p, numpy_steps)
    cost = step_cost()
    ceil = card_ceilings()
    for r in rows:
        r.update({k: v for k, v in cost.items()})
        if ceil and "vehicle_steps_per_s" in r:
            r["compute_roofline_vehicle_steps_per_s"] = ceil["fp32_flops"] / cost["flops_per_vehicle_step"]
            r["memory_roofline_naive_vehicle_steps_per_s"] = ceil["hbm_bytes_per_s"] / cost["bytes_per_vehicle_step"]
            r["fraction_of_compute_roofline"] = r["vehicle_steps_per_s"] / r["compute_roofline_vehicle_steps_per_s"]
    return rows


def _numpy_rows(p, steps: int) -> list[dict[str, Any]]:
    from hippojax.vehicles import remus100

    from .numpy_reference import feelhippo_rk4_loop, remus100_pvs_loop

    a = lambda x: np.asarray(x, np.float64)  # noqa: E731
    tau = np.array([3.0, 0.5, 0.2, 0.0, 0.0, 0.1])
    runs = [feelhippo_rk4_loop(a(p.M_RB), a(p.M_A), a(p.D_lin), a(p.D_quad), float(p.weight), float(p.buoyancy),
                               a(p.r_g), a(p.r_b), tau, 0.05, steps)[1] for _ in range(3)]
    rows = [{"name": "numpy_feelhippo_rk4_loop", "batch": 1, "steps": steps, "wall_s": float(np.median(runs)),
             "vehicle_steps_per_s": steps / float(np.median(runs))}]
    rp = remus100.remus100(dtype=jnp.float64) if jax.config.jax_enable_x64 else remus100.remus100()
    runs = [remus100_pvs_loop(rp, steps)[1] for _ in range(3)]
    rows.append({"name": "numpy_remus100_pvs_loop", "batch": 1, "steps": steps, "wall_s": float(np.median(runs)),
                 "vehicle_steps_per_s": steps / float(np.median(runs))})
    return rows
