"""Crash safety (SIGKILL loses <= 1 s, salvage gives an indexed file) and the CLI's one-line errors."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from hippojax.log import McapReadError, read_run, read_topics, salvage, write_run
from hippojax.log import cli as log_cli
from hippojax.log._record import RunRecord

_REPO = Path(__file__).resolve().parents[2]
# the promise to the runtime: a killed writer loses at most this much log time
_MAX_LOSS_S = 1.0

_CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from hippojax.log import McapLogWriter
    w = McapLogWriter(sys.argv[1], ["auv0", "auv1"], flush_interval_s=1.0)
    t0 = time.monotonic_ns()
    k = 0
    while True:
        t = time.monotonic_ns() - t0  # log time follows the wall clock, as on the vehicle
        eta = np.full((2, 6), 1e-3 * k)
        w.write_state(t, eta, np.zeros((2, 6)))
        w.write_series("control/u", t, np.array([k, 2.0 * k]))
        print(t, flush=True)
        k += 1
        time.sleep(0.02)
    """
)


def test_sigkill_loses_at_most_one_second_and_salvage_gives_an_indexed_file(tmp_path):
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(_REPO)}
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE, env=env, text=True)
    try:
        first = proc.stdout.readline()  # the writer is up and logging
        assert first.strip().isdigit()
        time.sleep(2.7)
    finally:
        proc.send_signal(signal.SIGKILL)
        rest, _ = proc.communicate(timeout=10)
    lines = [first] + rest.splitlines()
    last_written = int(lines[-1])
    assert last_written > 2 * 10**9  # > 2 s of log, so more than one flush happened

    # a cut-short file: indexed readers fail on it, our reader reads its complete chunks
    with open(path, "rb") as f, pytest.raises(Exception):  # noqa: B017 - any mcap error will do
        list(make_reader(f).iter_messages())
    live = read_run(path)

    out = tmp_path / "salvaged.mcap"
    counts = salvage(path, out)
    assert not counts["complete"] and counts["messages"] > 0
    lost_s = (last_written - counts["last_log_time_ns"]) * 1e-9
    assert 0 <= lost_s <= _MAX_LOSS_S, f"lost {lost_s:.3f} s of log"

    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == ""
        stats = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        read_back = {}
        for _, channel, _ in reader.iter_messages():
            read_back[channel.topic] = read_back.get(channel.topic, 0) + 1
    assert {k: v for k, v in stats.items() if v} == counts["per_topic"] == read_back
    assert summary.statistics.message_count == counts["messages"]
    assert counts["metadata"] >= 1 and counts["attachments"] == 0
    # the run itself: every vehicle step that was salvaged comes back in order, and matches the live read
    rec = read_run(out)
    assert rec.n_steps == counts["per_topic"]["/hippojax/eta"] == live.n_steps
    np.testing.assert_array_equal(rec.eta[:, 0, 0], 1e-3 * np.arange(rec.n_steps))
    assert np.all(np.diff(rec.t_ns) > 0)


def test_salvage_of_a_truncated_and_a_damaged_file(tmp_path):
    T = 4000
    rng = np.random.default_rng(0)
    rec = RunRecord(np.arange(T, dtype=np.int64) * 10**7, ["a"], rng.normal(size=(T, 1, 6)))
    full = write_run(tmp_path / "full.mcap", rec, chunk_size=64 << 10)
    data = full.read_bytes()
    with open(full, "rb") as f:
        total = make_reader(f).get_summary().statistics.message_count
    # a complete file salvages completely
    c = salvage(full, tmp_path / "copy.mcap")
    assert c["complete"] and c["messages"] == total and c["error"] is None
    # cut in the middle: some but not all messages, and an error naming the tail
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    c = salvage(cut, tmp_path / "cut_out.mcap")
    assert 0 < c["messages"] < total and not c["complete"] and c["error"]
    with open(tmp_path / "cut_out.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == c["messages"]
    # a flipped byte inside a chunk: the chunk CRC stops the read there, what came before is kept
    bad = bytearray(data)
    bad[len(data) // 2] ^= 0xFF
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(bad))
    c = salvage(damaged, tmp_path / "damaged_out.mcap")
    assert 0 < c["messages"] < total and c["error"]
    eta = read_run(tmp_path / "damaged_out.mcap").eta
    np.testing.assert_array_equal(eta, rec.eta[: eta.shape[0]])


def _run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hippojax log")
    log_cli.add_arguments(parser)
    return log_cli.run(parser.parse_args(argv))


def _bad_inputs(tmp_path: Path) -> dict[str, Path]:
    text = tmp_path / "notes.txt"
    text.write_text("not an mcap\n")
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    return {"missing": tmp_path / "nope.mcap", "not mcap": text, "corrupt": corrupt, "directory": tmp_path}


@pytest.mark.parametrize("action", ["info", "salvage"])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, action):
    for what, path in _bad_inputs(tmp_path).items():
        argv = [action, str(path)] + ([str(tmp_path / "out.mcap")] if action == "salvage" else [])
        assert _run_cli(argv) == 2, what
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and err.startswith("hippojax log: error:"), (what, err)
        assert "Traceback" not in err
    with pytest.raises(McapReadError, match="not an MCAP"):
        read_topics(_bad_inputs(tmp_path)["not mcap"])


def test_cli_info_and_salvage_on_good_files(tmp_path, capsys):
    T = 100
    rec = RunRecord(np.arange(T, dtype=np.int64) * 20_000_000, ["auv0"], np.zeros((T, 1, 6)))
    path = write_run(tmp_path / "run.mcap", rec)
    assert _run_cli(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "complete" in out and "1.980 s" in out
    assert any(line.split()[:2] == ["/auv0/pose", "100"] for line in out.splitlines())
    assert _run_cli(["salvage", str(path), str(tmp_path / "s.mcap")]) == 0
    assert "salvaged" in capsys.readouterr().out
    np.testing.assert_array_equal(read_run(tmp_path / "s.mcap").t_ns, rec.t_ns)
