"""Timing helpers shared by the benchmark modules: compile excluded, results blocked."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import jax

__all__ = ["time_call", "device_info", "card_ceilings"]

# Datasheet ceilings (dense FP32 on the CUDA cores, not tensor cores; HBM bandwidth).
# H100 SXM5: 67 TFLOP/s, 3.35 TB/s; H200 SXM: 67 TFLOP/s, 4.8 TB/s (NVIDIA datasheets).
_CEILINGS = {
    "H100": {"fp32_flops": 67e12, "hbm_bytes_per_s": 3.35e12, "source": "NVIDIA H100 SXM5 datasheet"},
    "H200": {"fp32_flops": 67e12, "hbm_bytes_per_s": 4.8e12, "source": "NVIDIA H200 SXM datasheet"},
}


def time_call(fn: Callable[..., Any], *args: Any, repeats: int = 3) -> tuple[float, float]:
    """(compile+first-run seconds, median seconds of ``repeats`` further runs), blocked."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def device_info() -> dict[str, Any]:
    d = jax.devices()[0]
    return {"platform": d.platform, "device_kind": getattr(d, "device_kind", "cpu"), "count": jax.device_count(),
            "jax": jax.__version__}


def card_ceilings() -> dict[str, Any] | None:
    kind = device_info()["device_kind"]
    for key, value in _CEILINGS.items():
        if key in kind:
            return value
    return None
