"""Crash safety: a SIGKILLed recorder loses at most the last second; recover() rewrites what is left."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from mcap_support import record_core_plans
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.flight_log.codec import deserialize
from uav_cell_planner.ros.flight_log import codec
from uav_cell_planner.log.reader import LogReadError, read_log
from uav_cell_planner.log.recorder import McapRecorder, RecorderError
from uav_cell_planner.log.recover import recover

SCRIPT = Path(__file__).with_name("mcap_record_forever.py")


def _sequence_numbers(contents):
    return [int(deserialize(m).status[0].values[0].value) for m in contents.on(T.DIAGNOSTICS)]


def test_sigkill_loses_at_most_the_last_second(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, str(SCRIPT), str(out)], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "recording"
        time.sleep(2.0)
        killed_ns = time.time_ns()
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    contents = read_log(out)
    assert contents.truncated  # never closed: no summary, no footer
    seqs = _sequence_numbers(contents)
    times = [m.log_time_ns for m in contents.on(T.DIAGNOSTICS)]
    assert seqs == list(range(1, len(seqs) + 1))  # nothing missing in between
    assert killed_ns - max(times) < 1_000_000_000, f"last message {(killed_ns - max(times)) / 1e9:.3f} s before kill"
    assert len(seqs) > 100  # ~2 s at 100 Hz

    fixed = tmp_path / "fixed.mcap"
    recover(out, fixed)
    with open(fixed, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count == len(seqs)
    with AnyReader([fixed]) as reader:
        assert sum(1 for _ in reader.messages()) == len(seqs)
        assert {c.topic for c in reader.connections} == set(T.TOPICS)


@pytest.fixture(scope="module")
def complete_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("crash") / "full.mcap"
    rec = McapRecorder(chunk_size=2048, flush_period_s=0)
    rec.open(path)
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    for i in range(1, 201):
        status = DiagnosticStatus(name="n", values=[KeyValue(key="seq", value=str(i))])
        codec.write_message(rec, T.DIAGNOSTICS, DiagnosticArray(status=[status]), 1_000 + i)
    rec.close()
    return path


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.5, 0.77, 0.99])
def test_recover_keeps_every_complete_message_of_a_cut_file(complete_log, tmp_path, fraction):
    data = complete_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    kept = read_log(cut)
    seqs = _sequence_numbers(kept)
    assert kept.truncated and seqs == list(range(1, len(seqs) + 1))
    # one chunk per message: exactly the messages whose chunk lies wholly before the cut survive
    with open(complete_log, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) == 200
    assert len(seqs) == sum(c.chunk_start_offset + c.chunk_length <= len(data) * fraction for c in chunks)
    fixed = tmp_path / "fixed.mcap"
    recover(cut, fixed)
    again = read_log(fixed)
    assert not again.truncated and _sequence_numbers(again) == seqs
    assert [m.log_time_ns for m in again.messages] == [m.log_time_ns for m in kept.messages]


def test_recover_of_a_complete_file_keeps_everything(complete_log, tmp_path):
    fixed = tmp_path / "copy.mcap"
    recover(complete_log, fixed)
    assert _sequence_numbers(read_log(fixed)) == list(range(1, 201))


def test_recover_refuses_non_mcap_input_and_overwriting(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(LogReadError, match="not an MCAP file"):
        recover(junk, tmp_path / "out.mcap")
    good = tmp_path / "good.mcap"
    record_core_plans(good, seeds=(1,))
    with pytest.raises(RecorderError, match="overwrite its input"):
        recover(good, good)
