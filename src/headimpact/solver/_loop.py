"""The host-side time loop and its history: output-interval chunks, their step, checks, progress.

Each chunk runs whole steps from the current time to the next output time
(a multiple of ``output_interval``, or ``t_end``): ``n = ceil(Δ / dt_max)``
steps of ``Δ / n``, where ``dt_max`` is the solver's stable step for the
state at the chunk's end (:meth:`Solver.step_size`; adaptive by default; a chunk
whose elements stiffen fast is shorter, :func:`_bounded_end`). The time is
advanced here in float64 (the state carries it as a two-part sum, so it does not
drift in float32), so output times are exact and a resumed run reproduces an
uninterrupted one bit for bit. The loop reads the solver only through its
public members (``output_interval``, ``dt``, ``dtype``, ``noise_energy``,
``adaptive``, ``stiffening``, ``step_size``, ``run_chunk``, ``set_time``,
``worst_element``, ``stiffest_element``, and for sampled maxima
``maxima_interval``, ``run_steps``, ``sample_maxima``).

With ``maxima_interval`` Δ > 0 the chunks also end at the multiples of Δ (the
frames): there the running maxima take the state's values
(:meth:`Solver.sample_maxima`), and a frame that is not an output time runs its
steps without a record.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import jax
import numpy as np

from headimpact.errors import InstabilityError

__all__ = ["run_chunks", "check_record", "history_to_numpy", "RUNAWAY_FACTOR"]

#: Stored energy above this multiple of the energy supplied counts as runaway.
RUNAWAY_FACTOR = 10.0

#: The history's quantities, one array each (``hourglass``: the element's
#: stabilisation energy, whatever its kind, :attr:`Element.stabilisation`).
HISTORY_KEYS = (
    "time", "dt", "mps95", "mpsr95", "eta_min", "eta_mean", "kinetic", "internal", "hourglass",
    "bulk_viscous", "damage_dissipated", "viscous_dissipated", "external_work", "internal_work",
)  # fmt: skip

#: the energies a run holds (J): kinetic, stored and dissipated (:func:`check_record`)
_HELD_KEYS = ("kinetic", "internal", "hourglass", "viscous_dissipated", "damage_dissipated",
              "bulk_viscous")  # fmt: skip

#: record entries used by the loop's checks, not part of the history
_INTERNAL_KEYS = ("external_work_abs", "e_start")


def history_to_numpy(records: list[dict]) -> dict[str, np.ndarray]:
    """Stack output records into one numpy array per quantity (extra keys kept)."""
    if not records:
        return {k: np.zeros(0) for k in HISTORY_KEYS}
    keys = list(HISTORY_KEYS) + [
        k for k in records[0] if k not in HISTORY_KEYS and k not in _INTERNAL_KEYS
    ]
    return {k: np.array([float(r[k]) for r in records]) for k in keys}


def _rich_progress(t_end: float):
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("solve"),
        BarColumn(),
        TextColumn(
            "{task.fields[t]:.2f}/{task.fields[t_end]:.2f} ms {task.fields[rate]:.0f} steps/s"
        ),
        TimeRemainingColumn(),
    )
    task = bar.add_task("solve", total=t_end, t=0.0, t_end=t_end * 1e3, rate=0.0)
    bar.start()

    def update(info):
        bar.update(task, completed=info["t"], t=info["t"] * 1e3, rate=info["steps_per_s"])
        if info["t"] >= t_end:
            bar.stop()

    return update


def check_record(rec: dict, noise_energy: float) -> str | None:
    """Why a record shows a diverged run (NaN/Inf, runaway energy), or None.

    A stable run holds at most the energy it was given: its initial energy plus
    the absolute work of the external forces, Σ|dW| (not the net work: a frame
    force can put energy in and take it out again, netting to ≈ 0 while the
    brain still moves). What it holds is the kinetic, stored and hourglass energy
    plus what its materials dissipated: their sum is the internal work whatever a
    material's split between stored and dissipated is. (A Prony branch's split is
    an estimate that fails at an extremely distorted point: a hex8-sri Gauss point
    of a sheared CSF element at det F_q = 0.03 showed 1600 J stored and −4 J
    dissipated for 1.3 J of work, and stopped a sound run; benchmarks/NOTES.md.)
    ``noise_energy`` is the stored energy that rounding alone can show (strains of
    a few tens of eps everywhere): a quiet float32 run is not a runaway.
    """
    vals = np.array([float(v) for v in rec.values()])
    if not np.all(np.isfinite(vals)):
        return "NaN or Inf"
    stored = sum(float(rec.get(k, 0.0)) for k in _HELD_KEYS)
    # |e_start|: the initial kinetic energy ½ m v⁻·v⁺ of the leapfrog pair can be < 0
    supplied = float(rec["external_work_abs"]) + abs(float(rec["e_start"]))
    bound = RUNAWAY_FACTOR * supplied + noise_energy
    if stored > bound:
        return f"runaway energy {stored:.3e} J > {RUNAWAY_FACTOR:g} × the {supplied:.3e} J supplied"
    return None


def run_chunks(solver, state, t_end: float, progress: Callable | bool | None,
               on_output: Callable | None = None):  # fmt: skip
    """Advance ``state`` to time ``t_end`` (s) in output-interval chunks.

    After each chunk the output record (with ``time`` and the chunk's ``dt``) is
    appended to the history, checked for NaN/Inf and runaway energy, extended by
    ``on_output(state)`` (a dict of scalars) when given, and ``progress(info)`` is
    called with ``t``, ``t_end`` (s), ``step``, ``steps_per_s`` and ``eta_s``.
    ``progress=True`` shows a rich progress bar.

    An exception that stops the loop from outside (Ctrl-C, or a stop request raised from
    ``progress``) leaves with ``last_output`` = (the state at the last output reached,
    the history up to it): what the caller can keep, e.g. a checkpoint at that output.
    An :class:`~headimpact.errors.InstabilityError` carries its own ``state`` and
    ``history`` instead.
    """
    out = solver.output_interval
    frame = float(getattr(solver, "maxima_interval", 0.0))
    if progress is True:
        progress = _rich_progress(t_end)
    records = []
    t = state.t()
    tol = 1e-6 * solver.dt
    wall0, step0, t_start = time.perf_counter(), int(state.step), t
    # the last checked state (an output time) and how many records reach it, set at once
    last = (state, 0)
    try:
        while t < t_end - tol:
            t_out = _next_multiple(t, out, tol, t_end)
            t_next = min(t_out, _next_multiple(t, frame, tol, t_end)) if frame else t_out
            at_output = t_next >= t_out - tol
            t_to = t_out if at_output else t_next
            if solver.adaptive:  # a chunk short enough that its elements stiffen little in it
                t_to, stiff = _bounded_end(solver, state, t, t_to)
                at_output = at_output and t_to >= t_out - tol
            else:
                stiff = 1.0
            new, rec, t_new, dt = _chunk(solver, state, t, t_to, stiff, at_output)
            if frame and _on_grid(t_new, frame, tol):
                new = solver.sample_maxima(new)
            if not at_output:  # a frame (or a shorter chunk) between two outputs
                state, t = new, t_new
                continue
            rec = jax.device_get(rec)
            rec["time"], rec["dt"] = t_new, float(dt)
            why = check_record(rec, solver.noise_energy)
            if why is not None:
                raise _instability(solver, new, last[0], t_new, history_to_numpy(records), why)
            if on_output is not None:
                rec.update(on_output(new))
            state, t = new, t_new
            records.append(rec)
            last = (state, len(records))
            if progress:
                wall = time.perf_counter() - wall0
                steps = int(state.step)
                progress(
                    {"t": t, "t_end": t_end, "step": steps,
                     "steps_per_s": (steps - step0) / max(wall, 1e-9),
                     "eta_s": wall * (t_end - t) / max(t - t_start, 1e-12)}
                )  # fmt: skip
    except InstabilityError:
        raise
    except BaseException as exc:  # Ctrl-C or a stop request: say what is done
        exc.last_output = (last[0], history_to_numpy(records[: last[1]]))
        raise
    return state, history_to_numpy(records)


#: Largest growth of the stiffening ratio that one chunk may see (:func:`_bounded_end`).
CHUNK_GROWTH = 1.2
#: Shortest chunk that :func:`_bounded_end` makes, in steps.
MIN_CHUNK_STEPS = 8
#: Largest growth of the excess stiffening r − 1 over a chunk that the linear
#: extrapolation is trusted with (:func:`_bounded_end`).
EXCESS_GROWTH = 10.0
#: Stiffening ratio from which a chunk is bounded by the extrapolated one (:func:`_bounded_end`).
BOUNDED_FROM = 10.0


def _bounded_end(solver, state, t: float, t_to: float) -> tuple[float, float]:
    """The end of the next chunk (≤ ``t_to``) and the stiffening ratio its step must allow.

    A chunk's step is fixed while it runs, so it must be stable for the state at the
    chunk's end. The ratio r is taken now and at the displacement extrapolated to the
    chunk's end, u + τ v (:meth:`Solver.stiffening`). Where r grows by more than
    :data:`CHUNK_GROWTH` over τ, τ is halved, down to :data:`MIN_CHUNK_STEPS` steps,
    so the extrapolation is short enough to be right and the step follows the
    stiffening as it happens. A thin sheared CSF row stiffens by 1.3–1.9× in 0.5 ms
    (the resolved 3 mm head under the sagittal pulse, 2–7.5 ms), more than the safety
    factor covers: a step fixed from the chunk's start let that run diverge.

    Only where the deformation sets the step (the largest element ratio max_e r_e ≥
    :data:`BOUNDED_FROM`, :meth:`Solver.largest_ratio`: the sheared thin rows of a
    resolved layer, where the safety
    factor alone let the run diverge) and for motion that does not turn within the
    chunk: the extrapolation is a straight line, and where the excess r − 1 would grow
    by more than :data:`EXCESS_GROWTH` over the chunk it is not believed. Otherwise the
    chunk keeps the step of r now, as every chunk did before. Small blocks ringing
    through several periods of their modes in one output interval
    (``tests/test_solver.py``: r − 1 = 0.005 now, 0.74 "ahead";
    ``tests/test_solver_adaptive.py``, a block released from 30 % compression) lost
    0.8–1.9 % of their energy conservation (0.066 → 0.11 at safety 0.7) to the extra
    step changes when every chunk was bounded; below r = 10 their chunks are as before.
    Everything here depends only on the state, so a resumed run takes the same chunks.
    """
    now = solver.stiffening(state)
    # gated on the largest element ratio, not on the growth bound: where a soft element's
    # own bound sets the step the growth can be 2-8 while that element's r_e grows by
    # 1.3-1.9x a chunk (the faired 4 mm head, sagittal, diverged at 9.5 ms ungated)
    if solver.largest_ratio(state) < BOUNDED_FROM:
        return t_to, now
    shortest = MIN_CHUNK_STEPS * solver.step_size(now)
    tau = t_to - t
    ahead = solver.stiffening(state, ahead=tau)
    if ahead - 1.0 > EXCESS_GROWTH * (now - 1.0):
        return t_to, now
    while ahead > CHUNK_GROWTH * now and tau > shortest:
        tau *= 0.5
        ahead = solver.stiffening(state, ahead=tau)
    return t + tau, max(now, ahead)


def _chunk(solver, state, t: float, t_next: float, stiff: float, record: bool):
    """Whole steps from ``t`` to ``t_next``: the new state (time set), record, time and step.

    ``n = ceil(Δ / dt_max)`` steps of ``Δ / n``; the record (None unless ``record``)
    is the device's, not yet fetched.
    """
    n = max(1, math.ceil((t_next - t) / solver.step_size(stiff) - 1e-9))
    dt = solver.dtype.type((t_next - t) / n)
    if record:
        new, rec = solver.run_chunk(state, n, dt)
    else:
        new, rec = solver.run_steps(state, n, dt), None
    # n steps of the rounded dt land within rounding of t_next: snap the clock to it
    # (≤ ~1e-6 of a step in float32), so output times and resumes are exact
    t_new = t_next if abs(t + n * float(dt) - t_next) < 1e-3 * float(dt) else t + n * float(dt)
    return solver.set_time(new, t_new), rec, t_new, dt


def _next_multiple(t: float, interval: float, tol: float, t_end: float) -> float:
    """The first multiple of ``interval`` after ``t`` (beyond ``tol``), at most ``t_end``."""
    return min((math.floor((t + tol) / interval) + 1) * interval, t_end)


def _on_grid(t: float, interval: float, tol: float) -> bool:
    """Whether ``t`` is a multiple of ``interval`` (within ``tol``)."""
    return abs(t - round(t / interval) * interval) <= tol


def _instability(solver, bad, good, t, history, why) -> InstabilityError:
    """The error of a diverged chunk: where, when, the last good state and the history."""
    element, region = solver.worst_element(bad)
    stiff, stiff_region = solver.stiffest_element(good)
    err = InstabilityError(
        f"the explicit integration diverged ({why}) at t = {t * 1e3:.4f} ms in element "
        f"{element} (region {region}); at the last good output, t = {good.t() * 1e3:.4f} ms, "
        f"element {stiff} (region {stiff_region}) was the stiffest and set the step; try a "
        f"smaller safety factor or time step (last step {float(bad.dt):.3e} s), check units "
        "(Pa, kg/m³, m) and the element quality there"
    )
    err.time, err.element, err.region = t, element, region
    err.stiffest = (stiff, stiff_region)
    err.state, err.history = good, history
    return err
