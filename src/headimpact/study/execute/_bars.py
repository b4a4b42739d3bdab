"""A progress bar per run: cycle k/N, simulated time, steps/s, ETA (rich, on stderr).

Wherever a run executes, the study's process draws its bar from the run's
heartbeat file (:mod:`headimpact.study.execute._heartbeat`).
"""

from __future__ import annotations

import time

from headimpact.study.execute._heartbeat import read_heartbeat

__all__ = ["Bar", "Bars", "columns"]


class Bar:
    """Handle updated by the runner (``cycle``) and by the solver's callback (``update``)."""

    def __init__(self, progress, task, n_cycles: int) -> None:
        self._p, self._task, self._n = progress, task, n_cycles
        self._t0, self._steps0 = time.perf_counter(), None

    def cycle(self, k: int, refinements: int = 0) -> None:
        """Show that cycle ``k`` (1-based) is running, and at which step after reruns.

        ``refinements``: how often a diverged cycle of the run was rerun with the
        step halved (the bar then reads e.g. "2/5, step ÷4").
        """
        if self._p is not None:
            rerun = f", step ÷{2**refinements}" if refinements else ""
            self._p.update(self._task, cycle=f"{k}/{self._n}{rerun}")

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


class Bars:
    """One rich progress bar per run in the study's process, fed by heartbeat files."""

    def __init__(self, plan) -> None:
        from rich.console import Console
        from rich.progress import Progress

        self._out = plan.out
        self._p = Progress(*columns(), console=Console(stderr=True), refresh_per_second=2)
        self._bars = {}
        for spec in plan.specs:
            seq = spec.case.kinematics
            task = self._p.add_task(spec.label, total=seq.duration * 1e3,
                                    cycle=f"0/{seq.n_cycles}", rate=0.0)  # fmt: skip
            self._bars[spec.key] = (Bar(self._p, task, seq.n_cycles), spec.session)
        self._seen: dict[str, float] = {}
        self._p.start()

    def poll(self) -> None:
        for key, (bar, session) in self._bars.items():
            beat = read_heartbeat(self._out, key)
            if not beat or beat.get("session") != session or self._seen.get(key) == beat["wall"]:
                continue
            self._seen[key] = beat["wall"]
            if beat["status"] == "running":
                bar.cycle(beat["cycle"], len(beat.get("refinements", ())))
                bar.update(beat["t_s"], beat["steps"])
            else:
                bar.finish(beat["status"])

    def close(self) -> None:
        try:
            self.poll()
        finally:
            self._p.stop()
