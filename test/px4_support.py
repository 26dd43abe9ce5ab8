"""PX4 SITL with its SIH quadrotor for tests: find it, start an instance on loopback, stop it.

The build directory comes from ``$PX4_SITL`` (it holds ``bin/px4`` and ``etc/``), default
``/opt/sitl/px4``; it is built on the machine that runs the tests and never shipped with this
project. A test that needs it skips with one line naming what is missing (:func:`px4_or_skip`).

Instance ``N`` (``px4 -i N``) is MAVLink system N + 1 (PX4's start-up script sets MAV_SYS_ID so),
component 1, on two UDP links:

- the GCS link binds 127.0.0.1:18570+N; the first peer that sends to it is the one it answers
  (``udpout:127.0.0.1:18570+N``), :func:`running_px4` yields that URL;
- the onboard link binds 127.0.0.1:14580+N and answers its first peer too: a second client, e.g. a
  ground station that starts the mission (:attr:`Px4Instance.second_url`).

Time runs ``speedup`` times faster than the wall clock (lockstep); measure flights with the
vehicle's ``time_boot_ms``. The ULog logger is stopped after start (it writes about 13 MB per
simulated minute otherwise).
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pytest

DEFAULT_PX4 = Path("/opt/sitl/px4")
#: Simulation speed-up of the PX4 tests (10x is reliable on 2 cores; 20x failed EKF pre-arm checks).
PX4_SPEEDUP = 10
#: Where the SIH quadrotor starts (its SIH_LOC_LAT0 / SIH_LOC_LON0 / SIH_LOC_H0 defaults): lat, lon
#: (deg), WGS-84 height (m); missions are anchored there (``--origin-lat`` ...).
PX4_HOME = (45.467116, -73.757837, 32.34)
#: The parameters under which the SIH quadrotor can fly the paper's 17.7 m/s plan, as vehicle.parm
#: makes ArduCopter's: MPC_XY_VEL_MAX 20 (default 12), and SIH_KDV 0.3 N/(m/s): its default linear
#: drag of 1 N/(m/s) on 1 kg caps it at g tan(45 deg) / 1 = 9.8 m/s (measured: 9.98 m/s at most).
FAST_PARAMS = {"MPC_XY_VEL_MAX": 20, "SIH_KDV": 0.3}
#: Wall seconds to wait for "Startup script returned successfully".
START_TIMEOUT_S = 60.0
READY_LINE = "Startup script returned successfully"


def px4_build() -> Path:
    """The PX4 build directory: ``$PX4_SITL`` or /opt/sitl/px4."""
    return Path(os.environ.get("PX4_SITL", str(DEFAULT_PX4)))


def px4_missing() -> str | None:
    """Why PX4 SITL cannot run here (one line), or None when it can."""
    build = px4_build()
    binary = build / "bin" / "px4"
    if not (binary.is_file() and os.access(binary, os.X_OK)):
        return f"PX4 SITL not found at {binary} (set PX4_SITL to its build directory)"
    if not (build / "etc" / "init.d-posix" / "rcS").is_file():
        return f"PX4 SITL start-up scripts not found in {build / 'etc'} (set PX4_SITL to the build directory)"
    return None


def px4_or_skip() -> Path:
    """The PX4 build directory, or pytest.skip with the reason."""
    missing = px4_missing()
    if missing:
        pytest.skip(missing)
    return px4_build()


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _socket_in_use(path: Path) -> bool:
    """A PX4 daemon listens on the Unix socket ``path`` (a file left by a stopped one does not count)."""
    if not path.exists():
        return False
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        try:
            s.connect(str(path))
        except OSError:
            return False
    return True


def free_instance() -> int:
    """A PX4 instance number whose UDP ports (18570+N, 14580+N, 14540+N) and daemon socket are free."""
    first = os.getpid() % 9 + 1
    for k in range(9):
        n = (first + k) % 9 + 1
        if _socket_in_use(Path(f"/tmp/px4-sock-{n}")):
            continue
        if all(_udp_free(p) for p in (18570 + n, 14580 + n, 14540 + n)):
            return n
    raise RuntimeError("no free PX4 SITL instance (1..9) on 127.0.0.1")


@dataclass(frozen=True)
class Px4Instance:
    """A running PX4 SITL: its instance number, the GCS and the second client's URL, its run folder."""

    instance: int
    url: str
    second_url: str
    run_dir: Path
    process: subprocess.Popen

    @property
    def system_id(self) -> int:
        """The vehicle's MAVLink system id (PX4 SITL sets MAV_SYS_ID to the instance + 1)."""
        return self.instance + 1

    @property
    def log(self) -> str:
        return (self.run_dir / "px4.log").read_text(errors="replace")


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is not None:
        return
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=10)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait(timeout=10)


@contextmanager
def running_px4(tmp_path: Path, params: dict[str, float] | None = None,
                speedup: int = PX4_SPEEDUP) -> Iterator[Px4Instance]:
    """Start PX4 SITL (SIH quadrotor, airframe 10040) with a fresh parameter file; yields the instance.

    :param params: parameters set once PX4 has started (``param set NAME VALUE`` through the px4
        shell), e.g. ``{"MPC_XY_VEL_MAX": 20}``.
    """
    build = px4_or_skip()
    n = free_instance()
    run_dir = tmp_path / f"px4-{n}"
    run_dir.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PX4_SYS_AUTOSTART": "10040", "PX4_SIMULATOR": "sihsim", "PX4_SIM_MODEL": "sihsim_quadx",
           "PX4_SIM_SPEED_FACTOR": str(speedup)}
    log = open(run_dir / "px4.log", "w")
    process = subprocess.Popen([str(build / "bin" / "px4"), "-d", "-i", str(n), "-w", str(run_dir), str(build / "etc")],
                               stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                               start_new_session=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while READY_LINE not in (run_dir / "px4.log").read_text(errors="replace"):
            if process.poll() is not None or time.monotonic() > deadline:
                tail = (run_dir / "px4.log").read_text(errors="replace")[-600:]
                raise RuntimeError(f"PX4 SITL did not start (instance {n}): {tail}")
            time.sleep(0.2)
        shell = [str(build / "bin" / "px4-logger"), "--instance", str(n), "stop"]
        subprocess.run(shell, cwd=run_dir, capture_output=True, timeout=20)
        for name, value in (params or {}).items():
            subprocess.run([str(build / "bin" / "px4-param"), "--instance", str(n), "set", name, str(value)],
                           cwd=run_dir, capture_output=True, timeout=20, check=True)
        yield Px4Instance(n, f"udpout:127.0.0.1:{18570 + n}", f"udpout:127.0.0.1:{14580 + n}", run_dir, process)
    finally:
        _stop(process)
        log.close()
        Path(f"/tmp/px4-sock-{n}").unlink(missing_ok=True)  # PX4 leaves its daemon socket behind
