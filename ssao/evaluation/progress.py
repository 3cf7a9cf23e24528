"""How big long work is and how far it got: the line said up front (what, how much, about how
long) and a progress bar with an ETA: tqdm on a terminal; elsewhere (logs, pipes) a line at
each tenth once the work has run a few seconds, so a log shows how far it got, and a last line."""
from __future__ import annotations

import sys
import time

QUIET_FOR_S = 2.0   # off a terminal, no tenth-lines for work shorter than this


def duration(seconds: float) -> str:
    """A rough duration for an estimate: '40 s', '3 min', '1.5 h'."""
    if seconds < 90:
        return f"{max(1, round(seconds))} s"
    if seconds < 90 * 60:
        return f"{round(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h"


def count(n: float) -> str:
    """A large count readably: 950, 12.3 k, 4.1 M, 1.97 G."""
    for div, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if n >= div:
            return f"{n / div:.3g}{suffix}"
    return f"{int(n)}"


class Progress:
    """Progress of `total` units of work, on stderr. `enabled=False` shows nothing."""

    def __init__(self, total: float, label: str, *, unit: str = "it", enabled: bool = True, stream=None,
                 tty: bool | None = None):
        self.total, self.label, self.unit, self.enabled = max(float(total), 1.0), label, unit, enabled
        self.stream = stream or sys.stderr
        self.live = enabled and (tty if tty is not None else bool(getattr(self.stream, "isatty", lambda: False)()))
        self.done = 0.0
        self.t0 = time.perf_counter()
        self.tenth = 0
        self.bar = None
        if self.live:
            from tqdm import tqdm

            whole = float(total).is_integer()
            self.bar = tqdm(total=int(total) if whole else total, desc=label, unit=unit,
                            unit_scale=total >= 1e4, file=self.stream, dynamic_ncols=True, smoothing=0.1,
                            mininterval=0.2)

    def update(self, n: float = 1) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
            return
        if not self.enabled:
            return
        tenth = int(10 * min(self.done / self.total, 1.0))
        elapsed = time.perf_counter() - self.t0
        if tenth > self.tenth and tenth < 10 and elapsed >= QUIET_FOR_S:
            eta = elapsed * (self.total - self.done) / max(self.done, 1e-9)
            self.stream.write(f"{self.label}: {self._amount(str(tenth * 10))}, {duration(elapsed)}, about "
                              f"{duration(eta)} to go\n")
            self.stream.flush()
        self.tenth = max(self.tenth, tenth)

    def _amount(self, percent: str) -> str:
        """'2 of 3 models' for a few whole things, else '40% of 1.97 G rays'."""
        if self.total <= 100 and float(self.done).is_integer():
            return f"{int(self.done)} of {int(self.total)} {self.unit}"
        return f"{percent}% of {count(self.total)} {self.unit}"

    def write(self, text: str, file=None) -> None:
        """A line that leaves the bar intact."""
        file = file or sys.stdout
        if self.bar is not None:
            self.bar.write(text, file=file)
        else:
            print(text, file=file, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        elif self.enabled:
            percent = f"{min(self.done / self.total, 1.0) * 100:.1f}"
            self.stream.write(f"{self.label}: {self._amount(percent)} in {time.perf_counter() - self.t0:.1f} s\n")
            self.stream.flush()
        self.enabled = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
