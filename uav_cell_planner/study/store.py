"""The sweep's results on disk, written as they arrive, so that a rerun resumes.

``results_per_layout.csv`` is append-only: one row per (MBS count, layout, T,
method), a finished layout's rows written and flushed together (``flush`` after
each layout: a killed run loses at most the layouts in flight; not fsync'd, so a
power cut may lose the last few). Values are written with ``repr`` (shortest
round-trip form), so numbers read back are bit-identical to the computed ones
and a resumed sweep's results equal an uninterrupted one's.

``sweep.json`` next to it holds the sweep's key (:meth:`SweepConfig.key`: all
arguments but the layout count). A rerun with the same key skips the layouts in
the file (a larger ``networks`` extends it); a different key is refused with the
differences named. CSV rather than Parquet: appending a row group per layout
needs no dependency (pyarrow is 100+ MB), survives a kill mid-write (a torn last
line is dropped on resume), and stays readable; 1,000 layouts x 3 MBS counts x
31 T x 4 methods is 372,000 rows, about 30 MB.
"""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..core import ScenarioError
from .sweep import SweepConfig

#: Columns of ``results_per_layout.csv``.
PER_LAYOUT_COLUMNS = ("n_mbs", "network", "seed", "duration_s", "method", "capacity", "outage")
#: File names in the output directory.
RESULTS_FILE, KEY_FILE = "results_per_layout.csv", "sweep.json"
#: Version of the file layout, part of the key.
STORE_FORMAT = 2


def _diff(stored: dict[str, Any], wanted: dict[str, Any]) -> str:
    names = sorted(set(stored) | set(wanted))
    parts = [f"{n}: {stored.get(n)!r} in the file, {wanted.get(n)!r} now" for n in names if stored.get(n) != wanted.get(n)]
    return "; ".join(parts)


class ResultStore:
    """The per-layout results of one sweep in ``directory``.

    :param directory: output directory (created by the caller).
    :param config: the sweep; its key must match a key already in ``directory``.
    :param fresh: discard results already in ``directory`` instead of resuming.
    :raises ScenarioError: ``directory`` holds another sweep's results, or results without a key.
    """

    def __init__(self, directory: str | Path, config: SweepConfig, fresh: bool = False) -> None:
        self.directory = Path(directory)
        self.path, self.key_path = self.directory / RESULTS_FILE, self.directory / KEY_FILE
        self.config = config
        self._key = {"format": STORE_FORMAT, **config.key()}
        self._durations = [f"{t:g}" for t in config.durations()]
        self._file: Any = None
        self._done: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] | None = None
        if fresh:
            for path in (self.path, self.key_path):
                path.unlink(missing_ok=True)
        self._check_key()

    def _check_key(self) -> None:
        if self.key_path.exists():
            try:
                stored = json.loads(self.key_path.read_text())
            except (OSError, ValueError) as err:
                raise ScenarioError(f"{self.key_path} is not a sweep key ({err}); remove it or use --fresh") from None
            if stored != self._key:
                raise ScenarioError(
                    f"{self.directory} holds the results of another sweep ({_diff(stored, self._key)}); "
                    "use another --out, or --fresh to discard them"
                )
        elif self.path.exists() and self.path.stat().st_size:
            raise ScenarioError(
                f"{self.path} exists without {KEY_FILE}, so its sweep is unknown; remove it, use another --out, "
                "or --fresh to discard it"
            )

    def load(self) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]:
        """Complete layouts in the file, ``(n_mbs, network) -> (capacity, outage)`` of shape (n_T, n_methods).

        Rows of unfinished layouts (a run killed mid-write) are dropped and the file rewritten without them.
        Opens the file for appending. Read once; later calls return the layouts read plus those appended since.
        """
        if self._done is not None:
            return dict(self._done)
        n_t, methods = len(self._durations), self.config.methods
        t_index = {t: i for i, t in enumerate(self._durations)}
        m_index = {m: i for i, m in enumerate(methods)}
        rows: dict[tuple[int, int], list[list[str]]] = {}
        clean = True
        if self.path.exists():
            with open(self.path, newline="") as f:
                lines = f.read().splitlines(keepends=True)
            if lines and not lines[-1].endswith("\n"):
                lines, clean = lines[:-1], False  # torn last line
            reader = csv.reader(lines)
            header = next(reader, None)
            if header is not None and tuple(header) != PER_LAYOUT_COLUMNS:
                raise ScenarioError(f"{self.path}: columns {header} are not {list(PER_LAYOUT_COLUMNS)}")
            for record in reader:
                if len(record) != len(PER_LAYOUT_COLUMNS):
                    clean = False
                    continue
                rows.setdefault((int(record[0]), int(record[1])), []).append(record)
        done: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        for layout, records in rows.items():
            cells = {(r[3], r[4]) for r in records}
            if len(records) != n_t * len(methods) or len(cells) != len(records):
                clean = False
                continue
            cap, out = np.empty((n_t, len(methods))), np.empty((n_t, len(methods)))
            for r in records:
                t, m = t_index[r[3]], m_index[r[4]]
                cap[t, m], out[t, m] = float(r[5]), float(r[6])
            done[layout] = (cap, out)
        if not clean:
            self._rewrite({k: v for k, v in rows.items() if k in done})
        self._open()
        self._done = done
        return dict(done)

    def _rewrite(self, rows: dict[tuple[int, int], list[list[str]]]) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(PER_LAYOUT_COLUMNS)
            for records in rows.values():
                writer.writerows(records)
        os.replace(tmp, self.path)

    def _open(self) -> None:
        if self._file is not None:
            return
        self.key_path.write_text(json.dumps(self._key, indent=1) + "\n")
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file = open(self.path, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(PER_LAYOUT_COLUMNS)
            self._file.flush()

    def append(self, n_mbs: int, network: int, capacity: np.ndarray, outage: np.ndarray) -> None:
        """Write one finished layout's rows and flush them.

        :raises ValueError: ``capacity`` or ``outage`` not of shape (n_T, n_methods).
        """
        shape = (len(self._durations), len(self.config.methods))
        if np.shape(capacity) != shape or np.shape(outage) != shape:
            raise ValueError(f"layout ({n_mbs} MBSs, {network}): results of shape {np.shape(capacity)} and "
                             f"{np.shape(outage)}, expected {shape} (T, methods)")
        self._open()
        seed = self.config.seed(n_mbs, network)
        self._writer.writerows(
            [n_mbs, network, seed, t, method, repr(float(capacity[i, m])), repr(float(outage[i, m]))]
            for i, t in enumerate(self._durations) for m, method in enumerate(self.config.methods)
        )
        self._file.flush()
        if self._done is not None:
            self._done[(n_mbs, network)] = (np.array(capacity, dtype=np.float64), np.array(outage, dtype=np.float64))

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
