"""One cycle of a run: advance to the cycle's end, and what happens after it.

A cycle is advanced in segments of :data:`SEGMENT_OUTPUTS` output intervals, and a
timed checkpoint inside the cycle is written at a segment end (a long cycle then
survives the end of a session); a stop keeps the cycle up to its last output. A cycle
that diverges is rerun from its start with the time step halved (at most
:data:`MAX_REFINE` times); after the cycle the run records the per-element cycle
fields, and for a settled case brings the brain to rest (impact logs: the material then
recovers over the real interval).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from headimpact.errors import InstabilityError
from headimpact.study._data import RunRecord
from headimpact.study.execute._checkpoint import MidCycle
from headimpact.study.execute._heartbeat import Interrupted

__all__ = ["run_cycle", "after_cycle", "MAX_REFINE", "SEGMENT_OUTPUTS"]

_FIELD_KEYS = ("cmps", "cmpsr", "eta", "wdev_max")
#: How often a diverged cycle is rerun with the time step halved.
MAX_REFINE = 2
#: Output intervals per segment of a cycle (5 ms at the default 0.5 ms): the timed
#: checkpoints fall at segment ends. A stop (Ctrl-C, a stop request) keeps the cycle
#: up to its last output. A run resumed inside a cycle takes the same steps as an
#: uninterrupted one: each chunk starts from the stiffening of its own first state,
#: which the resumed run computes alike.
SEGMENT_OUTPUTS = 10

#: ``save(solver, cycle_start, state, parts, stopping)``: checkpoint inside a cycle
#: (the saver decides whether one is due; ``stopping`` forces one).
Saver = Callable[..., None]


def run_cycle(run, solvers, solver, refine, state, t_end, bar, sampler,
              mid: MidCycle | None = None, save: Saver | None = None):  # fmt: skip
    """One cycle window to ``t_end``; on divergence rerun it with a halved step.

    A cycle that diverges is run again from its start with the time step halved,
    up to :data:`MAX_REFINE` times (explicit steps shrink with the elements: a
    brain sheared to MPS ≈ 0.4 needs ≈ 2/3 of the undeformed stable step); the
    finer step is kept for the rest of the run and recorded.

    ``state`` is the state at the cycle's start; ``mid``, the progress inside the
    cycle that a checkpoint kept, is where it continues from. ``save`` is offered
    each segment end, and called with ``stopping=True`` on a stop request or
    Ctrl-C before it is passed on.
    """
    cycle = len(run.cycles) + 1

    def update(info):
        bar.update(info["t"], info["step"], cycle)

    while True:
        if mid is not None:  # continue inside the cycle from the checkpoint
            now, parts, mid = solver.state_from_dict(mid.state), [mid.history], None
        else:
            now, parts = state, []
        try:
            new = _segments(solver, state, now, t_end, parts, update, sampler, save)
            hist = concat_history(parts)
        except InstabilityError as exc:
            if refine >= MAX_REFINE:
                partial = getattr(exc, "history", None)
                if partial is not None and len(partial.get("time", [])):
                    parts.append(partial)
                if parts:
                    _append_history(run, concat_history(parts))
                raise
            finer = solvers.get(refine + 1)
            refinement = {
                "cycle": len(run.cycles) + 1,
                "t_s": getattr(exc, "time", float("nan")),
                "dt_s": float(finer.dt),
                "where": _where(exc),
            }
            run.info.setdefault("refinements", []).append(refinement)
            bar.refined(refinement)  # the run's Heartbeat: the rerun shows at once
            state, solver, refine = finer.adopt(state), finer, refine + 1
            run.info["refine"] = refine  # a checkpoint inside the cycle names the finer step
            if sampler is not None:
                sampler.use(solver)
            continue
        if len(hist.get("time", [])):
            _append_history(run, hist)
        fields = solver.cycle_fields(new)
        for name in _FIELD_KEYS:
            if name in fields:
                _append_field(run, name, fields[name])
        run.cycles.append({"cycle": len(run.cycles) + 1})
        return new, solver, refine


def _where(exc: InstabilityError) -> str:
    """Where a diverged cycle blew up, and which element set the step before it."""
    where = f"element {getattr(exc, 'element', '?')} ({getattr(exc, 'region', '?')})"
    stiffest = getattr(exc, "stiffest", None)
    if stiffest is not None:
        where += f"; the step was set by element {stiffest[0]} ({stiffest[1]})"
    return where


def _segments(solver, start, state, t_end: float, parts: list, update, sampler, save):
    """Advance ``state`` to ``t_end`` segment by segment; each segment's history to ``parts``."""
    out = float(solver.output_interval)
    tol = 1e-6 * float(solver.dt)
    while state.t() < t_end - tol:
        k = math.floor((state.t() + tol) / out) // SEGMENT_OUTPUTS + 1
        t_next = min(k * SEGMENT_OUTPUTS * out, t_end)
        try:
            state, hist = solver.advance(state, t_next, progress=update, on_output=sampler)
        except (KeyboardInterrupt, Interrupted) as exc:
            if save is not None:  # keep the cycle up to the last output reached
                state, parts = _with_last_output(state, parts, exc)
                save(solver, start, state, parts, stopping=True)
            raise
        parts.append(hist)
        if save is not None and state.t() < t_end - tol:
            save(solver, start, state, parts, stopping=False)
    return state


def _with_last_output(state, parts: list, exc: BaseException) -> tuple:
    """The state and histories to keep when a segment stops: up to its last output.

    The loop leaves the state of the last output it reached on the exception
    (``last_output``, :func:`~headimpact.solver._loop.run_chunks`); a stop inside a
    segment then keeps its outputs so far instead of going back to the segment's start
    (at 3 mm a 5 ms segment of the sagittal pulse is ≈ 35 k steps). A resumed run takes
    the same steps from there: every chunk starts from the stiffening of its own first
    state, a segment's first or not.
    """
    got = getattr(exc, "last_output", None)
    if got is None or not len(got[1].get("time", [])):
        return state, parts
    return got[0], [*parts, got[1]]


def concat_history(parts: list) -> dict:
    """One history from the histories of consecutive segments."""
    parts = [p for p in parts if p and len(p.get("time", []))]
    if not parts:
        return {}
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}


def after_cycle(case, solver, state, k: int, run: RunRecord):
    """What happens after cycle ``k``: settle; impact logs also recover and record η at rest."""
    if not case.settle:
        return state
    state = solver.settle(state)
    if case.recovery_s is None:
        return state
    _append_field(run, "eta_rest", solver.cycle_fields(state)["eta"])
    if k + 1 < case.n_cycles:
        state = solver.recover(state, float(case.recovery_s[k]), complete=case.intact)
    return state


def _append_field(run: RunRecord, name: str, values) -> None:
    row = np.asarray(values)[None]
    run.fields[name] = row if name not in run.fields else np.concatenate([run.fields[name], row])


def _append_history(run: RunRecord, hist: dict) -> None:
    hist = {("time_s" if k == "time" else k): np.asarray(v, float) for k, v in hist.items()}
    if not run.history:
        run.history = hist
    else:
        run.history = {k: np.concatenate([run.history[k], hist[k]]) for k in run.history}
