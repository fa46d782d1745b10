"""The command line: help, the demo's closed loop, and the bench table."""

import json
import subprocess
import sys

import numpy as np
import pytest

from hippojax import cli
from hippojax._demo import simulate


def test_help_lists_commands():
    out = subprocess.run([sys.executable, "-m", "hippojax.cli", "--help"], capture_output=True, text=True, check=True)
    for name in ("demo", "bench"):
        assert name in out.stdout


def test_demo_reaches_depth_and_heading():
    t, xs, thrusts, wall, steps = simulate(duration=40.0, dt=0.05)
    xs = np.asarray(xs)
    assert steps == 800 and xs.shape == (801, 12)
    assert abs(xs[-1, 2] - 2.0) < 0.02  # depth within 2 cm after 40 s
    assert abs(np.degrees(xs[-1, 5]) - 90.0) < 1.0
    assert np.abs(np.asarray(thrusts)).max() <= 6.0 + 1e-9  # thrusters saturate, never exceed


def test_demo_command_writes_run(tmp_path, capsys):
    assert cli.main(["demo", "--duration", "5", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "final depth" in out and "steps/s" in out
    from hippojax.log import read_run

    rec = read_run(tmp_path / "demo.mcap")
    assert rec.eta.shape == (101, 1, 6)
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def test_bench_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert cli.main(["bench", "--sizes", "4", "--steps", "3", "--repeats", "1", "--no-grad", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    names = {r["name"] for r in data["rows"]}
    assert {"generic_vmap", "structured_xla", "numpy_feelhippo_rk4_loop"} <= names
    assert all(r["vehicle_steps_per_s"] > 0 for r in data["rows"] if "vehicle_steps_per_s" in r)
    assert "vehicle_steps_per_s" not in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["bench", "--suite", "nope"]])
def test_bad_suite(argv, capsys):
    assert cli.main(argv) == 2
    assert "unknown suite" in capsys.readouterr().err
