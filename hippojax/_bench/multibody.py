"""Benchmark: I-AUV multibody steps/s (13 DOF, hydrodynamics and current on, RK4, float32),
side by side with MJX stepping the same generated MJCF.

I-AUV-steps/s = batch x steps / wall time (median of ``repeats``), compile excluded
(``compile_s``: the first call minus one timed run), the loop inside the program, the
result blocked. Rows:

* ``hippojax``: :func:`hippojax.dynamics.multibody.step` vmapped over (B, 27), exact
  added mass, rk4 (the generic path);
* ``hippojax_soa``: :func:`~hippojax.dynamics.multibody.rollout_soa`, the same physics
  component-wise over a structure-of-arrays layout in a ``lax.scan`` (coefficients as
  arrays: no recompilation when values change); ``hippojax_soa_baked`` the same with the
  shared coefficients compiled in;
* ``hippojax_pallas``: :func:`~hippojax.dynamics.multibody.rollout_pallas`, ``pallas_steps``
  rk4 steps per Triton kernel launch, state in registers (GPU only);
* ``mjx_hydro``: the MJX backend (:mod:`hippojax.dynamics.mjx_backend`): MuJoCo's RK4 on
  the MJCF with the rigid-form added mass folded in and hippojax's hydrodynamics through
  ``qfrc_applied`` every step: the same model on MJX;
* ``mjx_rigid``: MJX on the rigid MJCF alone (gravity, no hydrodynamics): MJX's own cost.

The slow rows (generic vmap, MJX) run ``min(steps, max(10, work // batch))`` steps so
that a GPU run of all sizes fits in one call; every row records its own ``steps``. A row
that fails (an OOM, no mujoco) records ``error`` instead of stopping the run. Each row
carries ``vs_mjx_hydro``: its rate over MJX's at the same batch, when both ran.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["run", "step_cost"]

_DT = 1e-3
_CURRENT = (0.1, 0.0, 0.0)
ROWS = ("hippojax", "hippojax_soa", "hippojax_soa_baked", "hippojax_pallas", "mjx_hydro", "mjx_rigid")
_SLOW = ("hippojax", "mjx_hydro", "mjx_rigid")


def _states(batch: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    x0 = np.zeros((batch, 27), np.float32)
    x0[:, 3] = 1.0
    x0[:, 7:14] = rng.uniform(-1, 1, (batch, 7))
    x0[:, 14:] = rng.normal(scale=0.1, size=(batch, 13))
    return x0


def _robot():
    from hippojax.vehicles._iauv import iauv

    return iauv(dtype=jnp.float32)


def _hippojax_runner(batch: int, steps: int, **_):
    from hippojax.dynamics import multibody as mb

    mp = _robot().multibody.astype(jnp.float32)
    tau = jnp.zeros((batch, 13), jnp.float32)
    current = jnp.asarray(_CURRENT, jnp.float32)
    dt = jnp.asarray(_DT, jnp.float32)

    @jax.jit
    def roll(x):
        def body(x, _):
            return jax.vmap(lambda xi, ti: mb.step(mp, xi, ti, dt, "rk4", current))(x, tau), None

        return jax.lax.scan(body, x, None, length=steps)[0]

    return roll, jnp.asarray(_states(batch))


def _soa_runner(batch: int, steps: int, bake: bool = False, **_):
    from hippojax.dynamics import multibody as mb

    model = mb.MultibodySoA.from_params(_robot().multibody.astype(jnp.float32))
    tau = jnp.zeros((batch, 13), jnp.float32)
    current = jnp.asarray(_CURRENT, jnp.float32)

    def roll(x):  # rollout_soa is jitted itself (with the CPU's compiler options)
        return mb.rollout_soa(model, x, tau, _DT, steps, current, bake=bake)

    return roll, jnp.asarray(_states(batch))


def _pallas_runner(batch: int, steps: int, block: int = 128, num_warps: int = 4, **_):
    from hippojax.dynamics import multibody as mb

    model = mb.MultibodySoA.from_params(_robot().multibody.astype(jnp.float32))
    tau = jnp.zeros((batch, 13), jnp.float32)

    def roll(x):
        return mb.rollout_pallas(model, x, tau, _DT, steps, _CURRENT, block=block, num_warps=num_warps)

    return roll, jnp.asarray(_states(batch))


def _mjx_hydro_runner(batch: int, steps: int, **_):
    from hippojax.dynamics import mjx_backend as mxb

    robot = _robot()
    system = mxb.MjxIAUV.create(robot.multibody, robot.vehicle, robot.arm, _DT)
    tau = jnp.zeros((batch, 13), jnp.float32)
    current = jnp.asarray(_CURRENT, jnp.float32)
    x0 = jnp.asarray(_states(batch))
    init = jax.jit(jax.vmap(lambda x, t: mxb.mjx_init(system, x, t, current)))

    @jax.jit
    def roll(carry):
        def body(c, _):
            d, a = c
            d1, a1, _ = jax.vmap(lambda di, ai, ti: mxb.mjx_step(system, di, ai, ti, current))(d, a, tau)
            return (d1, a1), None

        return jax.lax.scan(body, carry, None, length=steps)[0]

    return roll, init(x0, tau)


def _mjx_runner(batch: int, steps: int, **_):
    import mujoco
    from mujoco import mjx

    from hippojax.dynamics._mjcf import iauv_mjcf
    from hippojax.vehicles._iauv import iauv

    robot = iauv()
    model = mujoco.MjModel.from_xml_string(iauv_mjcf(robot.vehicle, robot.arm, timestep=_DT))
    mx = mjx.put_model(model)
    d0 = mjx.make_data(mx)
    x0 = _states(batch)
    qpos, qvel = x0[:, :14], x0[:, 14:]
    data = jax.vmap(lambda qp, qv: d0.replace(qpos=qp, qvel=qv))(jnp.asarray(qpos), jnp.asarray(qvel))

    @jax.jit
    def roll(d):
        def body(d, _):
            return jax.vmap(lambda di: mjx.step(mx, di))(d), None

        return jax.lax.scan(body, d, None, length=steps)[0]

    return roll, data


_RUNNERS = {
    "hippojax": _hippojax_runner,
    "hippojax_soa": _soa_runner,
    "hippojax_soa_baked": lambda b, s, **k: _soa_runner(b, s, bake=True),
    "hippojax_pallas": _pallas_runner,
    "mjx_hydro": _mjx_hydro_runner,
    "mjx_rigid": _mjx_runner,
}


def _time(roll, x0, repeats: int) -> tuple[float, float]:
    t = time.perf_counter()
    jax.block_until_ready(roll(x0))  # compile + one run
    first = time.perf_counter() - t
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(roll(x0))
        times.append(time.perf_counter() - t)
    wall = statistics.median(times)
    return wall, max(first - wall, 0.0)


def step_cost(batch: int = 1024) -> dict[str, float]:
    """FLOPs and transcendentals per I-AUV-step of one float32 rk4 step (XLA's cost analysis
    of the unoptimised program, so fusion's recomputation is not counted), arrays and baked."""
    from hippojax.dynamics import multibody as mb

    model = mb.MultibodySoA.from_params(_robot().multibody.astype(jnp.float32))
    X = tuple(jnp.zeros((batch,), jnp.float32) for _ in range(27))
    T = tuple(jnp.zeros((batch,), jnp.float32) for _ in range(13))
    out = {}
    for tag, cols in (("", None), ("_baked", model.baked())):
        def f(m, X, T, cols=cols):
            return mb.rk4_soa(m.columns() if cols is None else cols, X, T, jnp.float32(_DT), _CURRENT, rolled=False)

        ca = jax.jit(f).lower(model, X, T).cost_analysis()
        ca = ca[0] if isinstance(ca, list) else ca
        out[f"flops_per_iauv_step{tag}"] = float(ca.get("flops", float("nan"))) / batch
        out[f"transcendentals_per_iauv_step{tag}"] = float(ca.get("transcendentals", float("nan"))) / batch
    return out


def run(sizes: list[int], *, steps: int, repeats: int, rows: tuple[str, ...] | None = None,
        pallas_steps: int = 1000, work: int | None = None, progress=None) -> list[dict[str, Any]]:
    """Times every row at each batch size.

    Args:
      steps: steps of the SoA rows (the slow rows: capped by ``work``).
      rows: subset of :data:`ROWS` (default all; on a GPU all but ``hippojax_soa_baked``).
      pallas_steps: steps per kernel launch.
      work: cap on batch x steps for the slow rows (default 2e7 on a GPU, 2e5 on a CPU).

    Returns:
      one dict per (row, batch): name, backend, batch, steps, wall_s, iauv_steps_per_s,
      compile_s, device, dtype, flops_per_iauv_step..., vs_mjx_hydro; or error / skipped.
    """
    from ._timing import card_ceilings, device_info

    info = device_info()
    on_gpu = info["platform"] == "gpu"
    device = str(jax.devices()[0])
    work = work or (20_000_000 if on_gpu else 200_000)
    out: list[dict[str, Any]] = []
    if rows is None:  # the baked row is a CPU comparison; on a GPU it only adds compile time
        rows = tuple(r for r in ROWS if on_gpu is False or r != "hippojax_soa_baked")
    for batch in sizes:
        for name in rows:
            k = pallas_steps if name == "hippojax_pallas" else steps
            if name in _SLOW:
                k = min(steps, max(10, work // batch))
            row = dict(name=f"iauv_{name}", backend=name, batch=batch, steps=k, device=device, dtype="float32")
            if name == "hippojax_pallas" and not on_gpu:
                row["skipped"] = "Pallas Triton kernel needs a GPU (checked in interpret mode by tests/multibody)"
            else:
                try:
                    roll, x0 = _RUNNERS[name](batch, k)
                    sec, compile_s = _time(roll, x0, repeats)
                    row.update(wall_s=sec, seconds=sec, iauv_steps_per_s=batch * k / sec, compile_s=compile_s)
                except Exception as e:  # noqa: BLE001  (an OOM or a missing mujoco must not lose the rest)
                    row["error"] = f"{type(e).__name__}: {e}"[:300]
            out.append(row)
            if progress is not None:
                progress(row)
    try:
        cost = step_cost()
    except Exception as e:  # noqa: BLE001
        cost = {"cost_error": f"{type(e).__name__}: {e}"[:200]}
    ceil = card_ceilings()
    mjx = {r["batch"]: r["iauv_steps_per_s"] for r in out if r["backend"] == "mjx_hydro" and "iauv_steps_per_s" in r}
    for r in out:
        if r["backend"].startswith("hippojax"):
            r.update(cost)
            if ceil and "flops_per_iauv_step" in cost:
                r["compute_roofline_iauv_steps_per_s"] = ceil["fp32_flops"] / cost["flops_per_iauv_step"]
        if "iauv_steps_per_s" in r and r["batch"] in mjx:
            r["vs_mjx_hydro"] = r["iauv_steps_per_s"] / mjx[r["batch"]]
    return out


def sweep_pallas(batch: int, steps: int, blocks=(32, 64, 128), warps=(1, 2, 4), repeats: int = 3) -> list[dict]:
    """Pallas block / num_warps sweep at one batch size (GPU)."""
    rows = []
    for block in blocks:
        for nw in warps:
            if block < 32 * nw:  # fewer vehicles than threads: idle lanes
                continue
            row = dict(name="iauv_hippojax_pallas", batch=batch, steps=steps, block=block, num_warps=nw)
            try:
                roll, x0 = _pallas_runner(batch, steps, block=block, num_warps=nw)
                sec, compile_s = _time(roll, x0, repeats)
                row.update(wall_s=sec, iauv_steps_per_s=batch * steps / sec, compile_s=compile_s)
            except Exception as e:  # noqa: BLE001
                row["error"] = f"{type(e).__name__}: {e}"[:300]
            print(row, flush=True)
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json
    from pathlib import Path

    p = argparse.ArgumentParser(prog="python -m hippojax._bench.multibody", description=__doc__.split("\n")[0])
    p.add_argument("--sizes", default="1,64,1024")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--pallas-steps", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--rows", default=None, help=f"comma-separated subset of {','.join(ROWS)}")
    p.add_argument("--work", type=float, default=None, help="batch x steps cap for the slow rows")
    p.add_argument("--fast", action="store_true", help="repeats 1, work 2e6 (GPU) / 5e4 (CPU)")
    p.add_argument("--sweep", action="store_true", help="also sweep Pallas block/num_warps at the largest size")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    sizes = [int(float(s)) for s in a.sizes.split(",")]
    repeats, work = a.repeats, (int(a.work) if a.work else None)
    if a.fast:
        repeats = 1
        work = work or (2_000_000 if jax.devices()[0].platform == "gpu" else 50_000)
    rows = run(sizes, steps=a.steps, repeats=repeats, rows=tuple(a.rows.split(",")) if a.rows else None,
               pallas_steps=a.pallas_steps, work=work, progress=lambda r: print(json.dumps(r), flush=True))
    if a.sweep and jax.devices()[0].platform == "gpu":
        rows += sweep_pallas(max(sizes), a.pallas_steps)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps({"meta": {"jax": jax.__version__, "device": str(jax.devices()[0]),
                                                    "argv": argv}, "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
