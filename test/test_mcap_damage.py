"""Damaged flight logs (issue 10 items 16-18): CRCs checked, damage named, one line and a distinct exit code.

Each bad file: a real log (three core plans through the real PlannerLog) with one byte flipped or its
tail cut. ``--check`` and ``--summary`` must fail on damage naming it (exit 3), on a cut (exit 4);
``--recover`` must keep what is intact, drop what is damaged and say how much (exit 0), or exit 5 when
nothing is intact; never a traceback.
"""
from __future__ import annotations

import random
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader

from mcap_support import record_core_plans
from uav_cell_planner.cli.replay import (EXIT_DAMAGED, EXIT_DIFFERS, EXIT_NOTHING_RECOVERED, EXIT_OK,
                                         EXIT_TRUNCATED, EXIT_USAGE, main)
from uav_cell_planner.log import topics as T
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.log.recorder import McapRecorder

EXIT_CODES = {EXIT_OK, EXIT_DIFFERS, EXIT_USAGE, EXIT_DAMAGED, EXIT_TRUNCATED, EXIT_NOTHING_RECOVERED}


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("damage") / "run.mcap"
    record_core_plans(path, seeds=(4, 5, 6))
    return path


@dataclass(frozen=True)
class ChunkAt:
    """Where a chunk is (byte offsets in the file) and how many messages it holds, from the file's own index."""

    offset: int  # the chunk record
    records: int  # its records (uncompressed: our logs)
    end: int
    messages: int


@pytest.fixture(scope="module")
def chunks(log) -> list[ChunkAt]:
    with open(log, "rb") as stream:
        summary = make_reader(stream).get_summary()
    data = log.read_bytes()
    out = []
    for index in summary.chunk_indexes:
        # opcode, length, start and end time, size, CRC, compression string, records length; the records
        records = index.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + len(index.compression) + 8
        messages = sum(int.from_bytes(data[o + 11:o + 15], "little") // 16
                       for o in index.message_index_offsets.values())
        out.append(ChunkAt(index.chunk_start_offset, records, index.chunk_start_offset + index.chunk_length,
                           messages))
    assert len(out) >= 2
    return out


def first_message_record(data: bytes, chunk: ChunkAt) -> int:
    """Offset of the first message record (opcode 5) among the chunk's records."""
    pos = chunk.records
    while data[pos] != 5:
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], "little")
    return pos


def exit_code(args: list[str]) -> int:
    """main()'s exit code (fail() raises SystemExit)."""
    try:
        return main(args)
    except SystemExit as stop:
        return int(stop.code)


def flipped(src: Path, dst: Path, offset: int, bit: int = 4) -> Path:
    data = bytearray(src.read_bytes())
    data[offset] ^= 1 << bit
    dst.write_bytes(bytes(data))
    return dst


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.replay", *args], capture_output=True,
                          text=True, timeout=60)


def test_a_byte_flip_inside_a_chunk_fails_check_and_summary_naming_it(log, chunks, tmp_path, capsys):
    """Item 16: 6 of 10 random flips inside a chunk passed --check; --summary called the file complete."""
    rng = random.Random(16)
    assert main([str(log), "--check"]) == EXIT_OK and main([str(log)]) == EXIT_OK
    assert "state: complete" in capsys.readouterr().out
    for k in range(10):
        chunk = chunks[k % len(chunks)]
        offset = rng.randrange(chunk.offset, chunk.end)
        bad = flipped(log, tmp_path / f"flip{k}.mcap", offset, rng.randrange(8))
        assert main([str(bad), "--check"]) == EXIT_DAMAGED, offset
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is damaged: chunk at byte" in err[0] and "CRC mismatch" in err[0], err
        assert main([str(bad), "--summary"]) == EXIT_DAMAGED
        out = capsys.readouterr().out
        assert "state: DAMAGED" in out and "damaged: chunk at byte" in out and "state: complete" not in out


def test_recover_keeps_what_is_intact_drops_the_damaged_chunk_and_says_how_much(log, chunks, tmp_path, capsys):
    """Item 16: --recover wrote the damaged bytes under fresh valid CRCs that every reader then accepted."""
    original = read_log(log)
    chunk = chunks[1]
    bad = flipped(log, tmp_path / "bad.mcap", (chunk.records + chunk.end) // 2)
    fixed = tmp_path / "fixed.mcap"
    assert main([str(bad), "--recover", str(fixed)]) == EXIT_OK
    out = capsys.readouterr().out
    assert f"recovered {len(original.messages) - chunk.messages} messages" in out
    assert f"dropped: chunk at byte {chunk.offset} ({chunk.end - chunk.offset} bytes): CRC mismatch" in out
    assert f"{chunk.messages} messages lost" in out
    kept = read_log(fixed)
    assert kept.complete, kept.state()
    intact = [(m.topic, m.data, m.log_time_ns) for m in original.messages]
    recovered = [(m.topic, m.data, m.log_time_ns) for m in kept.messages]
    assert len(recovered) == len(intact) - chunk.messages and all(m in intact for m in recovered)
    with open(fixed, "rb") as stream:  # and mcap's own reader, validating every CRC, agrees
        messages = [r for r in StreamReader(stream, validate_crcs=True).records if isinstance(r, McapMessage)]
    assert len(messages) == len(recovered)
    assert main([str(fixed), "--summary"]) == EXIT_OK


def test_a_damaged_length_field_and_a_damaged_schema_byte_give_one_line_not_a_traceback(log, chunks, tmp_path):
    """Item 17: a corrupted length field made --summary crash with RMWError; a corrupted schema byte made
    --recover crash with UnicodeDecodeError and leave a 72-byte file without footer."""
    data = log.read_bytes()
    schema = data.index(b"geometry_msgs/Pose", chunks[0].records)  # in the first chunk's schema text
    length = first_message_record(data, chunks[1]) + 1 + 5  # a high byte of a message record's length field
    for offset, what in ((schema, "schema"), (length, "length")):
        bad = flipped(log, tmp_path / f"{what}.mcap", offset, 7)
        for args in ([str(bad), "--summary"], [str(bad), "--check"]):
            run = run_cli(*args)
            assert run.returncode == EXIT_DAMAGED and "Traceback" not in run.stderr, run.stderr
            assert len(run.stderr.strip().splitlines()) == 1 and "is damaged" in run.stderr
        out = tmp_path / f"{what}_fixed.mcap"
        run = run_cli(str(bad), "--recover", str(out))
        assert run.returncode == EXIT_OK and "Traceback" not in run.stderr, run.stderr
        assert "dropped: chunk at byte" in run.stdout and read_log(out).complete


def test_undecodable_messages_are_named_not_a_traceback(tmp_path):
    """Item 17: bytes that pass every CRC but are not the recorded type (a writer's bug) are reported."""
    path = tmp_path / "garbage.mcap"
    recorder = McapRecorder().open(path)
    for topic in (T.PLAN_INPUTS, T.PLANNED_PATH, T.WAYPOINT_PATH, T.DIAGNOSTICS):
        recorder.write(topic, T.TOPICS[topic][0], b"\x00\x01\x00\x00\xff\xff\xff\x7f", 1_000)
    recorder.close()
    for args, code in (([str(path), "--summary"], EXIT_OK), ([str(path), "--check"], EXIT_DIFFERS)):
        run = run_cli(*args)
        assert run.returncode == code and "Traceback" not in run.stdout + run.stderr, run.stdout + run.stderr
    assert "is not a valid rcl_interfaces/msg/ParameterEvent" in run.stdout


@pytest.mark.parametrize("cut", ["magic only", "inside the first chunk"])
def test_recover_of_nothing_exits_non_zero_and_writes_nothing(log, chunks, tmp_path, cut):
    """Item 18: it said "recovered 0 messages" and exited 0."""
    data = log.read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[:8] if cut == "magic only" else data[:chunks[0].records + 100])
    out = tmp_path / "out.mcap"
    run = run_cli(str(bad), "--recover", str(out))
    assert run.returncode == EXIT_NOTHING_RECOVERED and not out.exists() and not list(tmp_path.glob(".out*"))
    assert run.stderr.strip().splitlines() == [run.stderr.strip()] and "nothing to recover" in run.stderr
    assert run_cli(str(bad), "--summary").returncode == EXIT_TRUNCATED


def test_every_bad_file_gets_a_named_outcome_never_a_traceback(log, tmp_path, capsys):
    """Items 16-17, bounded fuzz: 40 random byte flips anywhere, 20 random cuts; every damaged or cut file
    is reported (a complete file is one whose flip no check can see and no reader is affected by)."""
    rng = random.Random(17)
    data = log.read_bytes()
    intact = [(m.topic, m.data) for m in read_log(log).messages]
    outcomes: dict[int, int] = {}
    for k in range(60):
        path = tmp_path / f"fuzz{k}.mcap"
        if k < 40:
            flipped(log, path, rng.randrange(len(data)), rng.randrange(8))
        else:
            path.write_bytes(data[:rng.randrange(9, len(data))])
        for args in ([str(path), "--check"], [str(path), "--summary"], [str(path), "--recover", f"{path}.fixed"]):
            code = exit_code(args)
            assert code in EXIT_CODES, (args, code)
            outcomes[code] = outcomes.get(code, 0) + 1
            lines = len(capsys.readouterr().err.strip().splitlines())  # the file's state, when it is bad
            assert lines <= 1 and (lines == 1 or code in (EXIT_OK, EXIT_DIFFERS)), args
        contents = read_log(path)
        assert all((m.topic, m.data) in intact for m in contents.messages), "a damaged message was read as data"
        if k >= 40:
            assert contents.truncated or contents.damaged
    assert outcomes.get(EXIT_DAMAGED, 0) >= 30 and outcomes.get(EXIT_TRUNCATED, 0) >= 10, outcomes


def test_output_into_a_closed_pipe_ends_quietly(log):
    """Item 17: `uav-cell-replay F | head` ended in BrokenPipeError."""
    proc = subprocess.Popen([sys.executable, "-m", "uav_cell_planner.cli.replay", str(log)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader went away before anything was written
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 141 and err == b"", err.decode()
