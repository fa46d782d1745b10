"""Benchmark: the cost of logging a run to MCAP against the cost of simulating it.

The issue-5 target: logging a 5-vehicle, 10-minute run at 50 Hz (30000 steps) costs < 10 % of the
simulation's wall time.

The simulation is the real 5-vehicle run of hippojax: the §7.1 swarm closed loop
(``hippojax.swarm.scenarios.swarm_7_1``: comms, potentials, PID + allocation, thruster lag, RK4
Fossen dynamics) at dt = 0.02 s for 30000 steps, float32 on the host CPU, compile excluded.

* ``sim`` (the baseline): ``hippojax.sim.rollout`` of all 30000 steps in one jitted scan, the
  trajectory copied to the host; what a user runs without logging.
* ``sim_chunked``: the same run as ``hippojax.log.stream_rollout`` runs it (jitted scans of
  ``chunk_steps``, the state carried), with a logger that does nothing: the cost of chunking alone.
* ``log/<variant>_pipelined``: ``stream_rollout`` writing an MCAP (``McapLogWriter``) on a background
  thread while the next chunk simulates, with ``hippojax.log.world_logger``: eta and nu of every
  vehicle (lossless, and the viewing topics /tf, /<vehicle>/pose, or ROS 2 pose/odom/imu), the
  §7.1 swarm sphere G(t) (moving, on /tf and in /scene), and the controller internals eta_d, tau
  and thrust as typed series.
* ``log/<variant>_inline``: the same file with the logging done between chunks (no overlap).

Variants: ``foxglove_json`` (50 Hz), ``ros2`` (50 Hz) and ``foxglove_json_viz10hz`` (the viewing
topics at 10 Hz, the lossless topics at 50 Hz). ``overhead_s`` = wall(simulate + log) - wall(sim);
``fraction`` = overhead_s / wall(sim), on medians; ``fraction_min`` the same on the fastest run of
each case. Repeats are interleaved (sim, then each variant) and the
medians reported, because this host is shared; CPU seconds (process, all threads) are less
sensitive to load than wall time. The open-loop row (``open_loop/...``: FeelHippo under
``jax.vmap`` with a constant wrench, then ``write_run`` of the finished trajectory) is kept for
comparison with the first measurements.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time

import numpy as np

__all__ = ["run"]

_DT = 0.02  # 50 Hz
_VARIANTS = (("foxglove_json", False, None), ("ros2", True, None), ("foxglove_json_viz10hz", False, 10.0))


def _open_loop(n_vehicles: int, steps: int):
    import jax
    import jax.numpy as jnp

    import hippojax as hj

    p = hj.vehicles.feelhippo()
    dtype = p.mass.dtype if hasattr(p, "mass") else jnp.result_type(float)
    x0 = jnp.zeros((n_vehicles, 12), dtype).at[:, 0].set(jnp.arange(n_vehicles, dtype=dtype) * 2.0)
    tau = jnp.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.3], dtype)  # each vehicle turns in a circle
    taus = jnp.broadcast_to(tau, (n_vehicles, steps, 6))
    fn = jax.jit(jax.vmap(lambda x, u: hj.dynamics.rollout(p, x, u, _DT, check=False)))
    return fn, x0, taus


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def _file_stats(path) -> tuple[int, int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count, os.path.getsize(path)


def _closed_loop_rows(steps: int, repeats: int, chunk_steps: int) -> list[dict]:
    import jax
    import jax.numpy as jnp

    from hippojax import sim
    from hippojax.log import McapLogWriter, stream_rollout, world_logger
    from hippojax.swarm import scenarios as sc

    spec = sc.swarm_7_1(dt=_DT, duration=steps * _DT, dtype=jnp.float32)
    world = spec.world
    names = [f"auv{i}" for i in range(spec.eta0.shape[0])]
    s0 = sim.init_state(world, spec.eta0, spec.key)
    whole = jax.jit(lambda s: sim.rollout(world, s, steps))

    def step(s):
        return sim.world_step(world, s)

    def baseline():
        final, traj = whole(s0)
        return jax.device_get(traj)

    def chunked_only():
        return stream_rollout(step, s0, steps, lambda k0, outs: None, chunk_steps=chunk_steps, pipelined=False)

    def logged(path, ros2, viz_hz, pipelined):
        def go():
            with McapLogWriter(path, names, ros2=ros2, viz_rate_hz=viz_hz,
                               metadata={"benchmark": "hippojax._bench.log", "scenario": spec.name}) as w:
                final = stream_rollout(step, s0, steps, world_logger(w, world, s0), chunk_steps=chunk_steps,
                                       pipelined=pipelined)
                jax.block_until_ready(final)
            return final
        return go

    traj = baseline()  # compile and first runs, excluded from the times
    if not np.isfinite(np.asarray(traj.x)).all():
        raise FloatingPointError("the benchmark rollout went non-finite")
    chunked_only()
    cases = [("sim", None, baseline), ("sim_chunked", None, chunked_only)]
    times: dict[str, list[tuple[float, float]]] = {}
    stats: dict[str, tuple[int, int]] = {}
    with tempfile.TemporaryDirectory() as d:
        for label, ros2, viz_hz in _VARIANTS:
            for pipelined in (True, False):
                name = f"{label}_{'pipelined' if pipelined else 'inline'}"
                path = os.path.join(d, f"{name}.mcap")
                cases.append((name, path, logged(path, ros2, viz_hz, pipelined)))
        # warm the writer paths (compiles the chunk scans) once
        cases[2][2]()
        for _ in range(repeats):
            for name, path, fn in cases:
                _, wall, cpu = _timed(fn)
                times.setdefault(name, []).append((wall, cpu))
                if path is not None:
                    stats[name] = _file_stats(path)
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
    sim_wall, sim_cpu = med["sim"]
    # the least-disturbed run of each case: on a shared host the minimum is the most repeatable wall time
    best = {k: min(w for w, _ in v) for k, v in times.items()}
    rows = []
    for name, (wall, cpu) in med.items():
        row = {"name": f"closed_loop_7_1/{name}" if name.startswith("sim") else f"closed_loop_7_1/log/{name}",
               "batch": 5, "steps": steps, "chunk_steps": chunk_steps, "wall_s": wall, "cpu_s": cpu,
               "sim_wall_s": sim_wall, "sim_cpu_s": sim_cpu, "overhead_s": wall - sim_wall,
               "fraction": (wall - sim_wall) / sim_wall, "cpu_overhead_s": cpu - sim_cpu,
               "cpu_fraction": (cpu - sim_cpu) / sim_cpu, "wall_min_s": best[name], "sim_wall_min_s": best["sim"],
               "fraction_min": (best[name] - best["sim"]) / best["sim"], "walls": [round(w, 3) for w, _ in times[name]],
               "device": str(jax.devices()[0].platform)}
        if name in stats:
            row["messages"], row["bytes"] = stats[name]
        rows.append(row)
    return rows


def _open_loop_rows(steps: int, repeats: int) -> list[dict]:
    import jax

    from hippojax.log import RunRecord, write_run

    n = 5
    fn, x0, taus = _open_loop(n, steps)
    xs = jax.block_until_ready(fn(x0, taus))
    sim = []
    for _ in range(repeats):
        _, wall, cpu = _timed(lambda: jax.block_until_ready(fn(x0, taus)))
        sim.append((wall, cpu))
    sim_wall, sim_cpu = statistics.median(w for w, _ in sim), statistics.median(c for _, c in sim)
    t_ns = np.arange(steps + 1, dtype=np.int64) * int(_DT * 1e9)
    rows = []
    for label, ros2, viz_hz in _VARIANTS:
        res = []
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "bench.mcap")

            def write(path=path, ros2=ros2, viz_hz=viz_hz):
                x = np.asarray(xs).transpose(1, 0, 2)  # (T+1, N, 12) on the host
                rec = RunRecord(t_ns=t_ns, vehicle_names=[f"auv{i}" for i in range(n)], eta=x[..., :6],
                                nu=x[..., 6:], metadata={"benchmark": "hippojax._bench.log"})
                write_run(path, rec, ros2=ros2, viz_rate_hz=viz_hz)

            for _ in range(repeats):
                _, wall, cpu = _timed(write)
                res.append((wall, cpu))
            n_msgs, size = _file_stats(path)
        wall, cpu = statistics.median(w for w, _ in res), statistics.median(c for _, c in res)
        rows.append({"name": f"open_loop/write_run_{label}", "batch": n, "steps": steps, "wall_s": wall,
                     "sim_wall_s": sim_wall, "fraction": wall / sim_wall, "cpu_s": cpu, "sim_cpu_s": sim_cpu,
                     "cpu_fraction": cpu / sim_cpu, "messages": n_msgs, "bytes": size,
                     "device": str(jax.devices()[0].platform)})
    return rows


def run(sizes: list[int] | None = None, *, steps: int = 30000, repeats: int = 3, chunk_steps: int = 1000,
        open_loop: bool = True) -> list[dict]:
    """Rows of the closed-loop §7.1 benchmark (and the open-loop one): see the module docstring.

    ``sizes`` is accepted for the bench driver's signature; the run is the §7.1 swarm of 5 vehicles.
    """
    rows = _closed_loop_rows(steps, repeats, chunk_steps)
    if open_loop:
        rows += _open_loop_rows(steps, repeats)
    return rows


if __name__ == "__main__":
    import json
    import sys

    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    print(json.dumps({"uptime": os.getloadavg()}))
    for row in run([5], steps=30000, repeats=reps):
        print(json.dumps(row))
