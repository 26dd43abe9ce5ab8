"""Progress of a sweep: a tqdm bar on a terminal, a few plain lines otherwise.

The bar shows layouts done (resumed ones included, as its initial count), the
rate and the time left. Without a terminal (CI logs, a pipe) it prints at most
about :data:`MAX_LINES` lines, plus the last one, each with the same figures; so it does on a terminal narrower than
:data:`MIN_BAR_COLUMNS` (some report 0 columns, where tqdm draws nothing).
tqdm is imported only when a bar is asked for, and is optional.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Any, Callable

#: Most progress lines printed without a terminal (plus the final one).
MAX_LINES = 20
#: Fewest terminal columns the bar is drawn in, characters (narrower: the plain lines).
MIN_BAR_COLUMNS = 20


def _too_narrow_for_a_bar() -> bool:
    """stderr is a terminal narrower than :data:`MIN_BAR_COLUMNS` (e.g. one that reports 0 columns)."""
    try:
        fd = sys.stderr.fileno()
        return os.isatty(fd) and os.get_terminal_size(fd).columns < MIN_BAR_COLUMNS
    except (OSError, ValueError, AttributeError):  # no file descriptor (captured): tqdm draws unlimited
        return False


def _duration(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m{rest % 60:02d}s" if hours else f"{rest // 60}m{rest % 60:02d}s"


class Progress:
    """Counts finished layouts.

    :param total: layouts of the sweep.
    :param initial: layouts already done (resumed from the store).
    :param sink: where the plain lines go (None: nowhere).
    :param bar: a tqdm bar on stderr instead of the lines (falls back to lines without tqdm, or on a
        terminal narrower than :data:`MIN_BAR_COLUMNS`).
    """

    def __init__(self, total: int, initial: int = 0, sink: Callable[[str], None] | None = None,
                 bar: bool = False) -> None:
        self.total, self.done, self._initial = total, initial, initial
        self._sink = sink
        self._every = max(1, -(-(total - initial) // MAX_LINES))
        self._began = time.perf_counter()
        self._bar: Any = None
        if bar and sink is not None and not _too_narrow_for_a_bar():
            try:
                from tqdm import tqdm  # lazy: tqdm is the optional study extra
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self._bar = tqdm(total=total, initial=initial, unit="layout", file=sys.stderr,
                                 dynamic_ncols=True, smoothing=0.1)
        if initial and sink is not None and self._bar is None:
            sink(f"resuming: {initial}/{total} layouts already in the results file")

    def update(self, what: str = "") -> None:
        """One more layout done; ``what`` names it in the plain lines."""
        self.done += 1
        if self._bar is not None:
            self._bar.update(1)
            return
        computed = self.done - self._initial
        if self._sink is None or (computed % self._every and self.done != self.total):
            return
        elapsed = time.perf_counter() - self._began
        rate = computed / elapsed if elapsed > 0 else float("inf")
        left = (self.total - self.done) / rate if rate > 0 else 0.0
        where = f" ({what})" if what else ""
        self._sink(f"layout {self.done}/{self.total} done{where}; {rate:.2f} layouts/s, {_duration(left)} left")

    def close(self) -> None:
        """Close the bar (if any)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
