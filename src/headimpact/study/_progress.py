"""A progress bar per run: cycle k/N, simulated time, steps/s, ETA (rich, on stderr)."""

from __future__ import annotations

import time
from contextlib import contextmanager

__all__ = ["Bar", "columns", "run_progress"]


class Bar:
    """Handle updated by the runner (``cycle``) and by the solver's callback (``update``)."""

    def __init__(self, progress, task, n_cycles: int) -> None:
        self._p, self._task, self._n = progress, task, n_cycles
        self._t0, self._steps0 = time.perf_counter(), None

    def cycle(self, k: int) -> None:
        """Show that cycle ``k`` (1-based) is running."""
        if self._p is not None:
            self._p.update(self._task, cycle=f"{k}/{self._n}")

    def update(self, t_s: float, steps: int | None = None) -> None:
        """Simulated time ``t_s`` (s) reached after ``steps`` total steps."""
        if self._p is None:
            return
        rate = 0.0
        if steps is not None:
            if self._steps0 is None:
                self._steps0, self._t0 = steps, time.perf_counter()
            dt = time.perf_counter() - self._t0
            rate = (steps - self._steps0) / dt if dt > 0 else 0.0
        self._p.update(self._task, completed=t_s * 1e3, rate=rate)

    def finish(self, status: str) -> None:
        """Show the run's final status (a complete run's bar is full)."""
        if self._p is not None:
            total = self._p.tasks[self._task].total if status == "complete" else None
            self._p.update(self._task, cycle=status, completed=total)


def columns() -> tuple:
    """The bar's columns: run, cycle k/N, bar, simulated time, steps/s, elapsed, ETA."""
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return (
        TextColumn("[bold]{task.description}"),
        TextColumn("cycle {task.fields[cycle]}"),
        BarColumn(bar_width=20),
        TextColumn("{task.completed:.1f}/{task.total:.1f} ms"),
        TextColumn("{task.fields[rate]:.3g} steps/s"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )


@contextmanager
def run_progress(
    label: str, duration_s: float, n_cycles: int, start_s: float = 0.0, enabled: bool = True
):
    """Context yielding a bar handle for one (variant, case) run."""
    if not enabled:
        yield Bar(None, None, n_cycles)
        return
    from rich.console import Console
    from rich.progress import Progress

    with Progress(*columns(), console=Console(stderr=True), transient=False) as progress:
        task = progress.add_task(
            label, total=duration_s * 1e3, completed=start_s * 1e3, cycle=f"0/{n_cycles}", rate=0.0
        )
        yield Bar(progress, task, n_cycles)
