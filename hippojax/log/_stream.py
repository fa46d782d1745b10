"""Simulate and log at once: a chunked rollout whose finished chunks are logged while the next one runs.

``stream_rollout(step, state, steps, log)`` runs ``steps`` applications of ``step`` as jitted
``lax.scan`` chunks of ``chunk_steps``, carrying the state between chunks, and hands each
finished chunk's outputs (NumPy, time first) to ``log``. With ``pipelined=True`` (the default)
``log`` runs on a background thread while the next chunk simulates: XLA runs without the GIL,
the writer's NumPy encoding mostly does too, and zstd and file writes run on the writer's own
I/O thread. A bounded queue of ``queue_chunks`` chunks holds the simulation back if logging
falls behind, so memory stays bounded. ``log`` is called in chunk order, exactly as with
``pipelined=False``; a file written either way is the same run.

The jitted chunk is cached per (``step``, chunk length): pass the same ``step`` object to run again
without compiling. Durability: what ``log`` has written obeys the writer's ``flush_interval_s``; a
killed process also loses the chunks still simulating or queued (at most ``queue_chunks`` + 2 chunks'
wall time), which a simulation can recompute.

This module imports jax only inside the function (hippojax.log imports no jax at import time).
"""

from __future__ import annotations

import functools
import queue
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["stream_rollout", "world_logger"]


@functools.lru_cache(maxsize=32)
def _chunk_scan(step: Callable, k: int) -> Callable:
    """The jitted scan of ``k`` steps of ``step``, kept across calls so a second run compiles nothing."""
    import jax

    def run(s):
        return jax.lax.scan(lambda c, _: step(c), s, None, length=k)

    return jax.jit(run)


def stream_rollout(
    step: Callable[[Any], tuple[Any, Any]],
    state: Any,
    steps: int,
    log: Callable[[int, Any], None],
    *,
    chunk_steps: int = 1000,
    pipelined: bool = True,
    queue_chunks: int = 2,
) -> Any:
    """Runs ``steps`` steps of ``step`` in chunks and logs each chunk; returns the final state.

    Args:
      step: ``state -> (state, out)``, one time step (jax-traceable); ``out`` is any pytree.
      state: the initial state (a pytree of arrays).
      steps: the number of steps.
      log: ``log(k0, outs)``, called once per chunk in order: ``k0`` the index of the chunk's first
        step (0-based, so its outputs are those of steps k0 .. k0 + K - 1) and ``outs`` the pytree
        of NumPy arrays with a leading time axis of K. Typically writes to a ``McapLogWriter``.
      chunk_steps: steps per jitted chunk (the last one may be shorter: compiled separately).
      pipelined: log on a background thread while the next chunk simulates.
      queue_chunks: finished chunks that may wait for the logger before the simulation waits.

    An exception raised by ``log`` stops the run and is raised here.
    """
    import jax

    steps = int(steps)
    chunk_steps = int(chunk_steps)
    if steps < 0 or chunk_steps < 1:
        raise ValueError(f"need steps >= 0 and chunk_steps >= 1, got {steps} and {chunk_steps}")

    def chunk_fn(k: int) -> Callable:
        return _chunk_scan(step, k)

    starts = list(range(0, steps, chunk_steps))
    if not pipelined:
        for k0 in starts:
            state, outs = chunk_fn(min(chunk_steps, steps - k0))(state)
            log(k0, jax.device_get(outs))
        return state

    q: queue.Queue = queue.Queue(maxsize=max(1, int(queue_chunks)))
    failed: list[BaseException] = []

    def consume() -> None:
        while True:
            item = q.get()
            try:
                if item is None:
                    return
                if not failed:
                    log(*item)
            except BaseException as e:  # noqa: BLE001 - re-raised in the caller's thread
                failed.append(e)
            finally:
                q.task_done()

    worker = threading.Thread(target=consume, name="hippojax-log-stream", daemon=True)
    worker.start()
    try:
        pending = None  # (k0, outs on the device) of the chunk dispatched last
        for k0 in starts:
            # dispatch the next chunk first (jax dispatches asynchronously), then fetch the previous one
            state, outs = chunk_fn(min(chunk_steps, steps - k0))(state)
            if pending is not None:
                q.put((pending[0], jax.device_get(pending[1])))
            pending = (k0, outs)
            if failed:
                break
        if pending is not None and not failed:
            q.put((pending[0], jax.device_get(pending[1])))
    finally:
        q.put(None)
        worker.join()
    if failed:
        raise failed[0]
    return state


def world_logger(writer: Any, world: Any, state0: Any, *, internals: bool = True) -> Callable[[int, Any], None]:
    """The ``log`` of ``stream_rollout`` for the swarm world step (``hippojax.sim.world_step``).

    Use as ``stream_rollout(step, state0, steps, world_logger(w, world, state0))`` with
    ``step = lambda s: hippojax.sim.world_step(world, s)`` (one function object, kept for reruns).
    Writes the initial state now, declares the swarm sphere G(t) (moving, radius ``world.swarm.R``)
    and the mission's obstacles (fixed), and then per chunk of outputs (x, eta_d, thrust, tau):
    the vehicles' states x at t_{k+1}, G(t_{k+1}), and with ``internals`` the series
    ``control/eta_d`` (N, 6), ``control/tau`` (N, 6) and ``control/thrust`` (N, n) at t_k, the
    start of the step they act over. t_k = k dt in int ns, k counted from ``state0.k``.
    """
    import numpy as np

    # dt as the shortest decimal of its own precision: float32 0.05 is 0.05 s, not 50000000.7 ns
    dt_ns = int(round(float(np.format_float_positional(np.asarray(world.dt)[()], unique=True)) * 1e9))
    k_start = int(np.asarray(state0.k))
    G0 = np.asarray(world.mission.G0, np.float64)
    G_vel = np.asarray(world.mission.G_vel, np.float64)
    t0 = np.array([k_start * dt_ns], np.int64)
    x0 = np.asarray(state0.x, np.float64)
    writer.add_sphere("swarm", float(world.swarm.R), kind="swarm")
    for i, (c, r) in enumerate(zip(np.asarray(world.mission.obstacles), np.asarray(world.mission.obstacle_radius))):
        writer.add_sphere(f"obstacle{i}", float(r), kind="obstacle", center=np.asarray(c, np.float64),
                          t_ns=int(t0[0]))
    writer.write_states(t0, x0[None, :, :6], x0[None, :, 6:])
    writer.write_sphere("swarm", t0, G0 + G_vel * (t0[:, None] * 1e-9))

    def log(k0: int, outs: Any) -> None:
        x, eta_d, thrust, tau = outs
        t = (k_start + k0 + np.arange(x.shape[0], dtype=np.int64)) * dt_ns
        t1 = t + dt_ns
        writer.write_states(t1, x[..., :6], x[..., 6:])
        writer.write_sphere("swarm", t1, G0 + G_vel * (t1[:, None] * 1e-9))
        if internals:
            writer.write_series("control/eta_d", t, eta_d)
            writer.write_series("control/tau", t, tau)
            writer.write_series("control/thrust", t, thrust)

    return log
