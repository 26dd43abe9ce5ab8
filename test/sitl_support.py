"""The shared ArduCopter SITL for tests: find it, start it on free loopback ports, stop it.

The binary comes from ``$ARDUPILOT_SITL`` (path of ``arducopter``, with ``start.sh`` beside it),
default ``<repo>/../shared/ardupilot-sitl/arducopter``; tests that need it skip with one line
where it is absent (:func:`sitl_or_skip`).
"""
from __future__ import annotations

import os
import socket
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SITL = REPO.parent / "shared" / "ardupilot-sitl" / "arducopter"
#: Simulation speed-up of the tests (the flights are timed by the vehicle's clock).
SPEEDUP = 10


def sitl_binary() -> Path:
    return Path(os.environ.get("ARDUPILOT_SITL", str(DEFAULT_SITL)))


def sitl_or_skip() -> Path:
    """The start.sh of the SITL, or pytest.skip with the reason."""
    binary = sitl_binary()
    start = binary.parent / "start.sh"
    if not (binary.is_file() and os.access(binary, os.X_OK) and start.is_file()):
        pytest.skip(f"ArduCopter SITL not found at {binary} (set ARDUPILOT_SITL)")
    return start


def _free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


_next_port = [21000 + (os.getpid() % 200) * 40]


def free_base_port() -> int:
    """A base port P with P .. P+9 free on 127.0.0.1 (SITL uses P, P+2 and P+9)."""
    for _ in range(200):
        base = _next_port[0]
        _next_port[0] += 20
        if all(_free(base + k) for k in range(10)):
            return base
    raise RuntimeError("no free loopback ports for SITL")


@contextmanager
def running_sitl(tmp_path: Path, params: dict[str, float] | None = None, speedup: int = SPEEDUP) -> Iterator[str]:
    """Start the SITL (fresh eeprom, ``params`` on top of its defaults); yields the SERIAL0 URL."""
    start = sitl_or_skip()
    args = [str(start), "start", "--base-port", str(free_base_port()), "--speedup", str(speedup),
            "--dir", str(tmp_path / "sitl")]
    if params:
        parm = tmp_path / "test.parm"
        parm.write_text("".join(f"{k} {v}\n" for k, v in params.items()))
        args += ["--params", str(parm)]
    out = subprocess.run(args, capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        raise RuntimeError(f"SITL did not start: {out.stderr.strip()}")
    fields = dict(kv.split("=", 1) for kv in out.stdout.split())
    try:
        yield fields["serial0"]
    finally:
        subprocess.run([str(start), "stop", fields["pid"]], capture_output=True, timeout=30)
