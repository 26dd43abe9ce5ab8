"""The real autopilots for tests: find them, start them on free loopback ports, stop them.

Both are built on the machine that runs the tests, outside every repository (never shipped
with this project):

- ArduCopter SITL: the binary ``$ARDUPILOT_SITL``, default ``/opt/sitl/arducopter``, started by
  the ``start.sh`` of the ardupilot-sitl folder (``$ARDUPILOT_SITL_START``, default
  ``<repo>/../shared/ardupilot-sitl/start.sh``, with its parameter files beside it);
- PX4 SITL (SIH): the build directory ``$PX4_SITL``, default ``/opt/sitl/px4`` (``bin/px4`` and
  ``etc/`` in it), see :mod:`px4_support`.

A test that needs one skips with one line naming what is missing (:func:`sitl_or_skip`).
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
DEFAULT_SITL = Path("/opt/sitl/arducopter")
DEFAULT_START = REPO.parent / "shared" / "ardupilot-sitl" / "start.sh"
#: Simulation speed-up of the tests (the flights are timed by the vehicle's clock).
SPEEDUP = 10


def sitl_binary() -> Path:
    """The ArduCopter SITL binary: ``$ARDUPILOT_SITL`` or /opt/sitl/arducopter."""
    return Path(os.environ.get("ARDUPILOT_SITL", str(DEFAULT_SITL)))


def sitl_start_script() -> Path:
    """The ardupilot-sitl ``start.sh``: ``$ARDUPILOT_SITL_START`` or ../shared/ardupilot-sitl/start.sh."""
    return Path(os.environ.get("ARDUPILOT_SITL_START", str(DEFAULT_START)))


def sitl_missing() -> str | None:
    """Why the ArduCopter SITL cannot run here (one line), or None when it can."""
    binary, start = sitl_binary(), sitl_start_script()
    if not (binary.is_file() and os.access(binary, os.X_OK)):
        return f"ArduCopter SITL binary not found at {binary} (build it there or set ARDUPILOT_SITL)"
    if not start.is_file():
        return f"ArduCopter SITL start.sh not found at {start} (set ARDUPILOT_SITL_START)"
    return None


def sitl_environment() -> dict[str, str]:
    """os.environ with ``ARDUPILOT_SITL`` set for start.sh (which defaults to /opt/sitl/arducopter)."""
    return {**os.environ, "ARDUPILOT_SITL": str(sitl_binary())}


def sitl_or_skip() -> Path:
    """The start.sh of the SITL, or pytest.skip with the reason."""
    missing = sitl_missing()
    if missing:
        pytest.skip(missing)
    return sitl_start_script()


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
    out = subprocess.run(args, capture_output=True, text=True, timeout=60, env=sitl_environment())
    if out.returncode != 0:
        raise RuntimeError(f"SITL did not start: {out.stderr.strip()}")
    fields = dict(kv.split("=", 1) for kv in out.stdout.split())
    try:
        yield fields["serial0"]
    finally:
        subprocess.run([str(start), "stop", fields["pid"]], capture_output=True, timeout=30, env=sitl_environment())
