"""Benchmarks behind ``hippojax bench``: one module per subsystem.

Each module provides ``run(sizes: list[int], *, steps: int, repeats: int) -> list[dict]``;
every dict is one table row (JSON-able) with at least ``name``, ``batch``, ``steps``,
``wall_s`` and a throughput field. Compile time is excluded; results are blocked on.
"""
