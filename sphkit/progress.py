"""Progress display of a run: a rich progress bar on a terminal, else a log line every few
seconds."""

from __future__ import annotations

import time as _time


class Progress:
    """A rich progress bar on a terminal, else a log line every few seconds."""

    def __init__(self, t_end, rich_bar: bool, log, every_seconds: float = 5.0):
        self.t_end, self.rich_bar, self.log, self.every = t_end, rich_bar, log, every_seconds
        self._last = _time.perf_counter()
        self._start = self._last
        self._steps0 = 0

    def __enter__(self):
        if self.rich_bar:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self._p = Progress(TextColumn("t = {task.completed:.4g} / {task.total:.4g} s"), BarColumn(),
                               TextColumn("{task.fields[rate]}"), TimeRemainingColumn(), transient=False)
            self._p.__enter__()
            self._task = self._p.add_task("run", total=self.t_end, rate="")
        return self

    def update(self, t, steps, st):
        self._t = t
        now = _time.perf_counter()
        if self.rich_bar:
            if now - self._last > 0.2:
                rate = steps / max(now - self._start, 1e-9)
                self._p.update(self._task, completed=t, rate=f"{rate:.0f} steps/s  vmax {st.vmax:.3g} m/s")
                self._last = now
        elif now - self._last > self.every:
            rate = steps / (now - self._start)
            eta = (self.t_end - t) / max(t, 1e-30) * (now - self._start)
            self.log(f"t = {t:.5g} / {self.t_end:g} s, step {steps}, {rate:.0f} steps/s, "
                     f"vmax {st.vmax:.3g} m/s, ETA {eta:.0f} s")
            self._last = now

    def __exit__(self, *exc):
        if self.rich_bar:
            self._p.update(self._task, completed=getattr(self, "_t", 0.0))
            self._p.__exit__(*exc)
        return False
