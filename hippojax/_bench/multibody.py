"""Benchmark: I-AUV multibody steps/s (13 DOF, hydrodynamics on, RK4, float32), batched
with ``vmap``, side by side with MJX stepping the same generated MJCF.

I-AUV-steps/s = batch x steps / wall time, compile excluded (reported separately as
``compile_s``), the loop inside ``lax.scan``, the result blocked. Rows:

* ``hippojax``: :func:`hippojax.dynamics.multibody.step`, exact added mass, rk4;
* ``mjx_hydro``: the MJX backend (:mod:`hippojax.dynamics.mjx_backend`): MuJoCo's RK4 on
  the MJCF with the rigid-form added mass folded in, and hippojax's hydrodynamics
  (drag, buoyancy, current, the rest of the added mass fed back with the last
  acceleration) through ``qfrc_applied`` every step: the same model on MJX;
* ``mjx_rigid``: MJX on the rigid MJCF alone (gravity, no hydrodynamics): MJX's own cost.
"""

from __future__ import annotations

import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["run"]

_DT = 1e-3


def _hippojax_runner(batch: int, steps: int):
    from hippojax.dynamics import multibody as mb
    from hippojax.vehicles._iauv import iauv

    robot = iauv(dtype=jnp.float32)
    mp = robot.multibody.astype(jnp.float32)
    x0 = _states(batch)
    tau = jnp.zeros((batch, 13), jnp.float32)
    current = jnp.asarray([0.1, 0.0, 0.0], jnp.float32)
    dt = jnp.asarray(_DT, jnp.float32)

    @jax.jit
    def roll(x):
        def body(x, _):
            return jax.vmap(lambda xi, ti: mb.step(mp, xi, ti, dt, "rk4", current))(x, tau), None

        return jax.lax.scan(body, x, None, length=steps)[0]

    return roll, jnp.asarray(x0)


def _states(batch: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    x0 = np.zeros((batch, 27), np.float32)
    x0[:, 3] = 1.0
    x0[:, 7:14] = rng.uniform(-1, 1, (batch, 7))
    x0[:, 14:] = rng.normal(scale=0.1, size=(batch, 13))
    return x0


def _mjx_hydro_runner(batch: int, steps: int):
    from hippojax.dynamics import mjx_backend as mxb
    from hippojax.vehicles._iauv import iauv

    robot = iauv(dtype=jnp.float32)
    system = mxb.MjxIAUV.create(robot.multibody, robot.vehicle, robot.arm, _DT)
    tau = jnp.zeros((batch, 13), jnp.float32)
    current = jnp.asarray([0.1, 0.0, 0.0], jnp.float32)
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


def _mjx_runner(batch: int, steps: int):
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


def _time(roll, x0, repeats: int) -> tuple[float, float]:
    t = time.perf_counter()
    jax.block_until_ready(roll(x0))  # compile + warm
    compile_s = time.perf_counter() - t
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(roll(x0))
        best = min(best, time.perf_counter() - t)
    return best, compile_s


def run(sizes: list[int], *, steps: int, repeats: int) -> list[dict[str, Any]]:
    """Times both backends at each batch size.

    Returns:
      one dict per (backend, batch): name, backend, batch, steps, seconds = wall_s (best of ``repeats``),
      iauv_steps_per_s, compile_s (first call: compile + one run), device, dtype.
    """
    device = str(jax.devices()[0])
    rows = []
    for batch in sizes:
        for name, make in (("hippojax", _hippojax_runner), ("mjx_hydro", _mjx_hydro_runner),
                           ("mjx_rigid", _mjx_runner)):
            roll, x0 = make(batch, steps)
            sec, compile_s = _time(roll, x0, repeats)
            rows.append(dict(name=f"iauv_{name}", backend=name, batch=batch, steps=steps, seconds=sec, wall_s=sec,
                             iauv_steps_per_s=batch * steps / sec, compile_s=compile_s, device=device,
                             dtype="float32"))
    return rows


if __name__ == "__main__":
    import json
    import sys

    sizes = [int(s) for s in sys.argv[1:]] or [1, 16, 256]
    for row in run(sizes, steps=100, repeats=3):
        print(json.dumps(row))
