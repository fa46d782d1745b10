"""Simulate and log at once: a chunked rollout whose finished chunks are logged while the next one runs.

``stream_rollout(step, state, steps, log)`` runs ``steps`` applications of ``step`` as jitted
``lax.scan`` chunks of ``chunk_steps``, carrying the state between chunks, and hands each
finished chunk's outputs (NumPy, time first) to ``log``. With ``pipelined=True`` (the default)
``log`` runs on a background thread while the next chunk simulates: XLA runs without the GIL,
the writer's NumPy encoding mostly does too, and zstd and file writes run on the writer's own
I/O thread. A bounded queue of ``queue_chunks`` chunks holds the simulation back if logging
falls behind, so memory stays bounded. ``log`` is called in chunk order, exactly as with
``pipelined=False``; a file written either way is the same run.

This module imports jax only inside the function (hippojax.log imports no jax).
"""

from __future__ import annotations

import functools
import queue
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["stream_rollout"]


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
