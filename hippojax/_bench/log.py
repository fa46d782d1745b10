"""Benchmark: the cost of logging a run to MCAP against the cost of simulating it.

The issue-5 target: logging a 5-vehicle, 10-minute run at 50 Hz (30000 steps) costs < 10 % of the
simulation's wall time. The simulation is ``hippojax.dynamics.rollout`` (RK4, dt = 0.02 s) of
FeelHippo under ``jax.vmap`` over the vehicles with a constant wrench, compiled once, timed blocked.
Logging is ``hippojax.log.write_run`` of the resulting trajectory (eta and nu of every vehicle and
step, device-to-host copy included) in the foxglove JSON variant, the ROS 2 variant, and the JSON
variant with its viewing topics at 10 Hz. Each row
gives both wall times (medians of ``repeats``), the fraction, message count and file size.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time

import numpy as np

__all__ = ["run"]

_DT = 0.02  # 50 Hz


def _simulate(n_vehicles: int, steps: int):
    import jax
    import jax.numpy as jnp

    import hippojax as hj

    p = hj.vehicles.feelhippo()
    dtype = p.mass.dtype if hasattr(p, "mass") else jnp.result_type(float)
    x0 = jnp.zeros((n_vehicles, 12), dtype).at[:, 0].set(jnp.arange(n_vehicles, dtype=dtype) * 2.0)
    # a constant surge force and yaw moment: each vehicle turns in a circle
    tau = jnp.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.3], dtype)
    taus = jnp.broadcast_to(tau, (n_vehicles, steps, 6))
    fn = jax.jit(jax.vmap(lambda x, u: hj.dynamics.rollout(p, x, u, _DT, check=False)))
    return fn, x0, taus


def run(sizes: list[int] | None = None, *, steps: int = 30000, repeats: int = 3) -> list[dict]:
    """One row per (vehicle count, variant): ``name``, ``batch`` (vehicles), ``steps``, ``wall_s`` (logging),
    ``sim_wall_s``, ``fraction`` (= wall_s / sim_wall_s), the same in process CPU seconds (``cpu_s``,
    ``sim_cpu_s``, ``cpu_fraction``), ``messages``, ``bytes``, ``messages_per_s``."""
    import jax

    from hippojax.log import RunRecord, write_run

    rows: list[dict] = []
    for n in sizes or [5]:
        fn, x0, taus = _simulate(n, steps)
        xs = jax.block_until_ready(fn(x0, taus))  # compile and first run, excluded
        sim_times, sim_cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            xs = jax.block_until_ready(fn(x0, taus))
            sim_times.append(time.perf_counter() - t0)
            sim_cpu.append(time.process_time() - c0)
        sim = statistics.median(sim_times)
        if not np.isfinite(np.asarray(xs)).all():
            raise FloatingPointError("the benchmark rollout went non-finite")
        t_ns = np.arange(steps + 1, dtype=np.int64) * int(_DT * 1e9)
        # full rate in both variants, and the foxglove topics thinned to 10 Hz (lossless topics at 50 Hz)
        for label, ros2, viz_hz in (("foxglove_json", False, None), ("ros2", True, None),
                                    ("foxglove_json_viz10hz", False, 10.0)):
            times, cpu, size, n_msgs = [], [], 0, 0
            with tempfile.TemporaryDirectory() as d:
                path = os.path.join(d, "bench.mcap")
                for _ in range(repeats):
                    t0, c0 = time.perf_counter(), time.process_time()
                    x = np.asarray(xs).transpose(1, 0, 2)  # (T+1, N, 12) on the host
                    rec = RunRecord(t_ns=t_ns, vehicle_names=[f"auv{i}" for i in range(n)], eta=x[..., :6],
                                    nu=x[..., 6:], metadata={"benchmark": "hippojax._bench.log"})
                    write_run(path, rec, ros2=ros2, viz_rate_hz=viz_hz)
                    times.append(time.perf_counter() - t0)
                    cpu.append(time.process_time() - c0)
                    size = os.path.getsize(path)
                from mcap.reader import make_reader

                with open(path, "rb") as f:
                    n_msgs = make_reader(f).get_summary().statistics.message_count
            wall = statistics.median(times)
            rows.append({
                "name": f"log/write_run_{label}",
                "batch": n,
                "steps": steps,
                "wall_s": wall,
                "sim_wall_s": sim,
                "fraction": wall / sim,
                # CPU seconds of the process (all threads): less sensitive than wall time to a loaded host
                "cpu_s": statistics.median(cpu),
                "sim_cpu_s": statistics.median(sim_cpu),
                "cpu_fraction": statistics.median(cpu) / statistics.median(sim_cpu),
                "messages": n_msgs,
                "bytes": size,
                "messages_per_s": n_msgs / wall,
                "vehicle_steps_per_s": n * steps / wall,
                "device": str(jax.devices()[0].platform),
            })
    return rows


if __name__ == "__main__":
    import json

    for row in run([5], steps=30000, repeats=3):
        print(json.dumps(row))
