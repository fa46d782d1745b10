"""Benchmark: I-AUV multibody steps/s (13 DOF, hydrodynamics on, RK4, float32), batched
with ``vmap``, side by side with MJX stepping the same generated MJCF.

I-AUV-steps/s = batch x steps / wall time, compile excluded, the loop inside
``lax.scan``, the result blocked. The MJX column steps the rigid part of the same model
(free vehicle + 7 hinges, gravity, MuJoCo's RK4); MuJoCo's inertia cannot hold the
anisotropic added mass, so MJX carries no hydrodynamics here: it is the cost of the
rigid multibody alone, a lower bound for any MJX-based I-AUV step.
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
    rng = np.random.default_rng(0)
    x0 = np.zeros((batch, 27), np.float32)
    x0[:, 3] = 1.0
    x0[:, 7:14] = rng.uniform(-1, 1, (batch, 7))
    x0[:, 14:] = rng.normal(scale=0.1, size=(batch, 13))
    tau = jnp.zeros((batch, 13), jnp.float32)
    current = jnp.asarray([0.1, 0.0, 0.0], jnp.float32)
    dt = jnp.asarray(_DT, jnp.float32)

    @jax.jit
    def roll(x):
        def body(x, _):
            return jax.vmap(lambda xi, ti: mb.step(mp, xi, ti, dt, "rk4", current))(x, tau), None

        return jax.lax.scan(body, x, None, length=steps)[0]

    return roll, jnp.asarray(x0)


def _mjx_runner(batch: int, steps: int):
    import mujoco
    from mujoco import mjx

    from hippojax.dynamics._mjcf import iauv_mjcf
    from hippojax.vehicles._iauv import iauv

    robot = iauv()
    model = mujoco.MjModel.from_xml_string(iauv_mjcf(robot.vehicle, robot.arm, timestep=_DT))
    mx = mjx.put_model(model)
    d0 = mjx.make_data(mx)
    rng = np.random.default_rng(0)
    qpos = np.tile(np.asarray(model.qpos0, np.float32), (batch, 1))
    qpos[:, 7:] = rng.uniform(-1, 1, (batch, 7))
    qvel = rng.normal(scale=0.1, size=(batch, model.nv)).astype(np.float32)
    data = jax.vmap(lambda qp, qv: d0.replace(qpos=qp, qvel=qv))(jnp.asarray(qpos), jnp.asarray(qvel))

    @jax.jit
    def roll(d):
        def body(d, _):
            return jax.vmap(lambda di: mjx.step(mx, di))(d), None

        return jax.lax.scan(body, d, None, length=steps)[0]

    return roll, data


def _time(roll, x0, repeats: int) -> float:
    jax.block_until_ready(roll(x0))  # compile + warm
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(roll(x0))
        best = min(best, time.perf_counter() - t)
    return best


def run(sizes: list[int], *, steps: int, repeats: int) -> list[dict[str, Any]]:
    """Times both backends at each batch size.

    Returns:
      one dict per (backend, batch): backend, batch, steps, seconds (best of ``repeats``),
      iauv_steps_per_s, device, dtype.
    """
    device = str(jax.devices()[0])
    rows = []
    for batch in sizes:
        for name, make in (("hippojax", _hippojax_runner), ("mjx_rigid", _mjx_runner)):
            roll, x0 = make(batch, steps)
            sec = _time(roll, x0, repeats)
            rows.append(dict(backend=name, batch=batch, steps=steps, seconds=sec,
                             iauv_steps_per_s=batch * steps / sec, device=device, dtype="float32"))
    return rows


if __name__ == "__main__":
    import json
    import sys

    sizes = [int(s) for s in sys.argv[1:]] or [1, 16, 256]
    for row in run(sizes, steps=100, repeats=3):
        print(json.dumps(row))
