"""One run of a study, cycle by cycle, with a checkpoint at every cycle boundary.

:func:`run_one` is the only place a run is executed, whichever executor calls
it (in process, a local Dask cluster, any Dask cluster), and it reads no config:
its :class:`~headimpact.study._data.RunSpec` holds the materials, solver options,
device, precision and checkpoint identity that planning resolved. At each cycle
boundary it takes the solver's per-element running maxima (CMPS, CMPSR) and
damage state, settles and lets the material recover where the case asks for
it, resets the cycle window and writes a checkpoint (solver state + everything
recorded so far) atomically. Inside a cycle it checkpoints as well, every
``spec.checkpoint_every_s`` of wall time and when it is stopped (Ctrl-C, a stop
request), at a segment end (:mod:`~headimpact.study.execute._cycle`). A run whose
checkpoint exists continues from where it was saved (a ``--resume``, or a retry
after its worker died: the study refuses stale checkpoints, so any checkpoint
present belongs to this study); the solver state is restored bit for bit, so the
per-cycle results equal those of an uninterrupted run.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from headimpact.errors import InstabilityError
from headimpact.study._data import RunRecord, RunSpec
from headimpact.study.execute._checkpoint import MidCycle, read_run, save_run
from headimpact.study.execute._cycle import MAX_REFINE, after_cycle, concat_history, run_cycle
from headimpact.study.execute._heartbeat import Heartbeat, Interrupted
from headimpact.study.execute._solvers import SolverLadder, start
from headimpact.study.execute._threads import run_process

__all__ = ["run_one", "MAX_REFINE"]


def run_one(spec: RunSpec, on_cycle: Callable[[RunRecord, int], None] | None = None) -> RunRecord:
    """Run (or continue) one run of a study; return its record.

    Progress goes to the run's heartbeat file, which the study's process reads
    for its bars; a stop request there (Ctrl-C) ends the run at its next output
    interval with its completed cycles checkpointed.

    Parameters
    ----------
    spec : RunSpec
    on_cycle : callable, optional
        ``on_cycle(record, k)`` after cycle ``k`` is checkpointed (tests).

    Returns
    -------
    RunRecord
        ``status`` ``"complete"``, or ``"partial"`` with ``error`` saying why
        (an instability, or ``"interrupted"``); completed cycles are kept. Input
        and checkpoint errors are raised.
    """
    from headimpact.study._head import load_head

    run = spec.record()
    beat = Heartbeat(spec.out, spec.key, spec.session, spec.case.n_cycles)
    if beat.attempt > 1:
        run.info["attempts"] = beat.attempt
    try:
        with run_process(spec.threads, spec.solver.precision, spec.solver.device) as threads:
            head = load_head(spec.head_file, spec.head_sha256)
            _cycles(spec, run, head, beat, threads, on_cycle)
    except InstabilityError as exc:
        run.status, run.error = "partial", f"{type(exc).__name__}: {exc}"
    except (KeyboardInterrupt, Interrupted):  # keep what is done
        run.status, run.error = "partial", "interrupted"
    beat.finish(run.status if run.error != "interrupted" else "interrupted")
    return run


def _cycles(spec: RunSpec, run: RunRecord, head, beat: Heartbeat, threads: str, on_cycle):
    """The run's cycles from its checkpoint (if any) to the end."""
    done, arrays, refine, mid = read_run(spec, run)  # checked before the (slow) solver build
    if beat.stopped_before_start:  # the record has what the checkpoint has
        raise Interrupted
    solvers = SolverLadder(spec, head.mesh)
    solver, sampler = start(spec, run, solvers, refine, head)
    state = solver.state_from_dict(arrays) if arrays else solver.init()
    if done and run.info["threads"] != threads:  # rounding differs between the two modes
        run.info["threads"] = "mixed"
    run.info.setdefault("threads", threads)
    seq = spec.case.kinematics
    solve0 = time.perf_counter() - run.info.get("solve_s", 0.0)
    save = _MidSaver(spec, run, solve0, done)
    for k in range(done, seq.n_cycles):
        state, solver, refine = run_cycle(
            run, solvers, solver, refine, state, float(seq.windows[k, 1]), beat, sampler,
            mid=mid, save=save,
        )  # fmt: skip
        mid = None
        state = after_cycle(spec.case, solver, state, k, run)
        state = solver.reset_cycle(state)
        run.info.update(steps=int(state.step), dt_s=float(solver.dt), refine=refine)
        run.info["solve_s"] = time.perf_counter() - solve0
        save_run(spec, run, solver.state_to_dict(state), k + 1)
        save.cycle_done(k + 1)
        if on_cycle is not None:
            on_cycle(run, k + 1)
    run.status = "complete"


class _MidSaver:
    """Checkpoints inside a cycle: every ``spec.checkpoint_every_s`` of wall time, or on a stop.

    Called at segment ends by :func:`~headimpact.study.execute._cycle.run_cycle` with the
    cycle's start state, the current state and the cycle's histories so far.
    """

    def __init__(self, spec: RunSpec, run: RunRecord, solve0: float, done: int) -> None:
        self.spec, self.run, self.solve0, self.done = spec, run, solve0, done
        self.last = time.monotonic()
        self.saved_t = -1.0

    def cycle_done(self, k: int) -> None:
        self.done, self.last, self.saved_t = k, time.monotonic(), -1.0

    def __call__(self, solver, start, state, parts, stopping: bool = False) -> None:
        every = self.spec.checkpoint_every_s
        due = stopping or (every > 0 and time.monotonic() - self.last >= every)
        t = float(state.t())
        if not due or not parts or t <= self.saved_t:  # nothing new since the last save
            return
        run = self.run
        run.info.update(steps=int(state.step), dt_s=float(solver.dt))
        run.info["solve_s"] = time.perf_counter() - self.solve0
        mid = MidCycle(solver.state_to_dict(state), concat_history(parts), t)
        save_run(self.spec, run, solver.state_to_dict(start), self.done, mid)
        self.last, self.saved_t = time.monotonic(), t
