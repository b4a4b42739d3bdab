"""A study's runs in parallel worker processes, one CPU core each (``--jobs N``).

On a CPU a small mesh does not keep two cores busy: XLA:CPU splits each
element loop across threads and waits for them at every one of the step's
many small loops. On the 6 mm head (12k deformable elements, 2 cores) one run
on both cores made 427 steps/s, one run on one core 383, and two runs side by
side on one core each 395 + 395: running independent (variant, case) runs at
once is 1.85x the throughput (``benchmarks/NOTES.md``).

Each worker builds the same head (checked through the mesh digest in every
checkpoint), pins itself to one core, runs whole runs with
:func:`~headimpact.study._runner._run_one` (checkpoint at every cycle
boundary, exactly as in a sequential study) and sends its progress to the
parent, which draws one bar per run. The results agree with a sequential
study to floating-point rounding only: XLA:CPU rounds some of the step's small
matrix products differently on one thread than on several (each mode is
deterministic). Rounding differences grow through a rest's ringing: at 6 mm
CMPS95 agrees to 4 digits in cycle 1 and to ≈ 1 % by cycle 5; on the tiny
study the two modes are identical. The checkpoint header records the mode.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

__all__ = ["run_in_workers"]

#: Seconds between progress messages of one run.
_PROGRESS_EVERY_S = 1.0

#: How this process runs XLA: "all cores" (a sequential study) or "one core" (a worker).
THREADS = "all cores"


def _init_worker(counter, lock) -> None:
    """Give this worker one core (Linux) and single-threaded XLA (before JAX starts)."""
    global THREADS
    THREADS = "one core"
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = (
        flags + " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    ).strip()
    if hasattr(os, "sched_getaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        with lock:
            index = counter.value
            counter.value += 1
        os.sched_setaffinity(0, {cpus[index % len(cpus)]})


class _QueueBar:
    """The runner's bar interface (``cycle``, ``update``), sent to the parent via a queue."""

    def __init__(self, queue, label: str) -> None:
        self._q, self._label, self._last = queue, label, 0.0

    def cycle(self, k: int) -> None:
        self._q.put((self._label, "cycle", k, None))

    def update(self, t_s: float, steps: int | None = None) -> None:
        now = time.perf_counter()
        if now - self._last >= _PROGRESS_EVERY_S:
            self._last = now
            self._q.put((self._label, "time", t_s, steps))


def _work(config: dict, out: str, resume: bool, variant: str, case: str, queue):
    """Run one (variant, case) in this worker; return its RunRecord and the element volumes."""
    import jax

    from headimpact.errors import InstabilityError
    from headimpact.precision import set_precision
    from headimpact.study import _engine
    from headimpact.study._results import RunRecord
    from headimpact.study._runner import _mesh_info, _run_one

    set_precision(config["solver"]["precision"])
    with jax.default_device(_engine.select_device(config["solver"]["device"])):
        cases = dict(_engine.loading_cases(config["loading"]))
        head = _engine.build_head_for(config["head"])
        mesh_info = _mesh_info(head)
        run = RunRecord(variant, case, cases[case].n_cycles)
        bar = _QueueBar(queue, run.key) if queue is not None else False
        try:
            _run_one(run, head, mesh_info, _engine.materials_for(variant, config["variants"]),
                     cases[case], config, Path(out), resume, bar, None)  # fmt: skip
        except InstabilityError as exc:
            run.status, run.error = "partial", f"{type(exc).__name__}: {exc}"
        except KeyboardInterrupt:
            run.status, run.error = "partial", "interrupted"
        if queue is not None:
            queue.put((run.key, "done", run.status, None))
    return run, mesh_info.get("volume")


def run_in_workers(config: dict, out: Path, resume: bool, runs: list, seqs: dict, jobs: int,
                   progress: bool):  # fmt: skip
    """Run ``runs`` (RunRecords, filled in place) with ``jobs`` worker processes.

    Returns the element volumes (from the first run that has them) and whether
    the study was interrupted (Ctrl-C): the workers stop at their next step,
    their completed cycles are checkpointed and kept, runs not yet started stay
    pending.
    """
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")  # no JAX state is inherited (fork after JAX is unsafe)
    manager = ctx.Manager() if progress else None
    queue = manager.Queue() if manager is not None else None
    counter, lock = ctx.Value("i", 0), ctx.Lock()
    by_key = {r.key: r for r in runs}
    volume, interrupted = None, False
    bars = _Bars(runs, seqs) if progress else None
    try:
        with ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_worker,
                                 initargs=(counter, lock)) as pool:  # fmt: skip
            futures = {
                pool.submit(_work, config, str(out), resume, r.variant, r.case, queue): r.key
                for r in runs
            }
            pending = set(futures)
            while pending:
                try:
                    done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                    if bars is not None:
                        bars.drain(queue)
                except KeyboardInterrupt:  # stop the workers at their next step
                    interrupted = True
                    _stop(pool, pending)
                    continue
                for f in done:
                    run = by_key[futures[f]]
                    if f.cancelled():
                        continue  # never started: stays pending
                    try:
                        record, vol = f.result()
                    except BaseException:
                        if not interrupted:  # a bad input or a dead worker: stop the others
                            _stop(pool, pending)
                            raise
                        # Interrupted (the pool may have broken): the checkpoint has the cycles.
                        _from_checkpoint(run, out)
                        continue
                    _copy_into(run, record)
                    if volume is None and vol is not None:
                        volume = vol
                    interrupted |= record.error == "interrupted"
    finally:
        if bars is not None:
            bars.close(queue)
        if manager is not None:
            manager.shutdown()
    return volume, interrupted


def _stop(pool, pending) -> None:
    """Cancel runs not yet started and interrupt the running workers (they checkpoint)."""
    import signal

    for f in pending:
        f.cancel()
    for proc in list(getattr(pool, "_processes", {}).values()):
        try:
            os.kill(proc.pid, signal.SIGINT)
        except (OSError, ProcessLookupError):
            pass


def _from_checkpoint(run, out: Path) -> None:
    """Completed cycles of an interrupted run whose worker returned nothing, from disk."""
    from headimpact.study._checkpoint import load_checkpoint
    from headimpact.study._runner import records_from_checkpoint

    run.status, run.error = "partial", "interrupted"
    path = Path(out) / "checkpoints" / f"{run.key}.npz"
    if path.exists():
        records_from_checkpoint(run, *load_checkpoint(path, {}))


def _copy_into(run, record) -> None:
    for name in ("cycles", "fields", "history", "status", "error", "info"):
        setattr(run, name, getattr(record, name))


class _Bars:
    """One rich progress bar per run in the parent, fed by the workers' messages."""

    def __init__(self, runs, seqs) -> None:
        from rich.console import Console
        from rich.progress import Progress

        from headimpact.study._progress import Bar, columns

        self._p = Progress(
            *columns(),
            console=Console(stderr=True),
            refresh_per_second=2,  # the parent shares a core with a worker: stay light
        )
        self._bars = {}
        for r in runs:
            seq = seqs[r.case]
            task = self._p.add_task(
                f"{r.variant}/{r.case}", total=seq.duration * 1e3, cycle=f"0/{seq.n_cycles}",
                rate=0.0,
            )  # fmt: skip
            self._bars[r.key] = Bar(self._p, task, seq.n_cycles)
        self._p.start()

    def drain(self, queue) -> None:
        while not queue.empty():
            key, kind, a, b = queue.get()
            bar = self._bars[key]
            if kind == "cycle":
                bar.cycle(a)
            elif kind == "time":
                bar.update(a, b)
            elif kind == "done":
                bar.finish(a)

    def close(self, queue) -> None:
        try:
            if queue is not None:
                self.drain(queue)
        except (OSError, EOFError):
            pass
        self._p.stop()
