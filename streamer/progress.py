"""Progress on every wait: the tqdm bar of a counted loop, and a live status line for a wait that
has no count (meshing, a steady Newton solve). A leaf module (it imports nothing of the package),
so that solvers and physics can show their progress without depending on the observers above them.
"""

from __future__ import annotations

import math

from tqdm.auto import tqdm

__all__ = ["format_duration", "newton_monitor", "progress_bar", "waiting"]


def progress_bar(total: int, desc: str, quiet: bool = False):
    """A tqdm progress bar (a no-op bar when ``quiet``)."""
    return tqdm(total=total, desc=desc, disable=quiet, leave=False, dynamic_ncols=True)


def format_duration(seconds: float) -> str:
    """A wall time for people: "40 s", "12 min", "3.1 h", "2.5 days"."""
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


class waiting:
    """A live status line for a wait of unknown length (a steady solve, meshing): ``desc`` and
    the elapsed wall time, redrawn every second by a background thread, with what the solver
    reports (``postfix``, e.g. Newton's iteration and residual); shown only once the wait has
    lasted ``delay`` seconds. A no-op when ``quiet``.

    ``with waiting("steady flow", quiet) as w: ... w.postfix("Newton 3, residual 1.2e-08")``
    """

    def __init__(self, desc: str, quiet: bool = False, every: float = 1.0, delay: float = 2.0):
        self.desc, self.quiet, self.every, self.delay = desc, quiet, every, delay
        self.bar = None
        self._stop = None
        self._thread = None

    def __enter__(self):
        if self.quiet:
            return self
        import threading

        self.bar = tqdm(total=None, desc=self.desc, leave=False, dynamic_ncols=True,
                        delay=self.delay, bar_format="{desc} [{elapsed} elapsed{postfix}]")
        self._stop = threading.Event()
        import time

        t0 = time.monotonic()

        def tick():  # the only place the line is drawn: from ``delay`` on, every ``every`` s
            while not self._stop.wait(self.every):
                if time.monotonic() - t0 >= self.delay:
                    self.bar.refresh()

        self._thread = threading.Thread(target=tick, daemon=True)
        self._thread.start()
        return self

    def postfix(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=False)

    def describe(self, desc: str) -> None:
        if self.bar is not None:
            self.bar.set_description_str(desc, refresh=False)

    def __exit__(self, *exc):
        if self.bar is not None:
            self._stop.set()
            self._thread.join()
            self.bar.close()
            self.bar = None
        return False


def newton_monitor(w: "waiting", what: str = "Newton"):
    """A ``monitor(iteration, residual[, step])`` for the Newton solvers showing on ``w``."""

    def monitor(it, residual, step=None):
        text = f"{what} iteration {it}, residual {residual:.2e}"
        if step is not None:
            text += f", step {step:.1e}"
        w.postfix(text)

    return monitor
