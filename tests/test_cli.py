"""The command line: help, the §7.3 demo, and the bench table."""

import json
import subprocess
import sys

import pytest

from hippojax import cli


def test_help_lists_commands():
    out = subprocess.run([sys.executable, "-m", "hippojax.cli", "--help"], capture_output=True, text=True, check=True)
    for name in ("demo", "bench"):
        assert name in out.stdout


def test_demo_command_writes_run(tmp_path, capsys):
    # 4 s of §7.3 (the physics is tested in tests/swarm/test_transport.py): the command runs,
    # prints the metrics and writes the vehicles, arm links, object and spheres
    assert cli.main(["demo", "--duration", "4", "--dt", "0.02", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for key in ("object error", "obstacle clearance", "end-effector dist.", "constraint drift", "I-AUV-steps/s"):
        assert key in out
    from hippojax.log import read_run

    rec = read_run(tmp_path / "demo.mcap")
    assert rec.eta.shape == (41, 4, 6)
    names = {b.name for b in rec.bodies}
    assert "object" in names and "iauv1/link7" in names and len(names) == 4 * 7 + 1
    kinds = {s.kind for s in rec.spheres}
    assert {"obstacle", "object_influence", "vehicle_influence"} <= kinds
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
