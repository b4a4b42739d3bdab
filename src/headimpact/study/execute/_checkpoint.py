"""A run's checkpoint: solver state and everything recorded so far.

``out/checkpoints/<run key>.npz`` is an archive (:mod:`headimpact.study._archive`)
whose header is the run's identity (planned in its
:class:`~headimpact.study._data.RunSpec`) plus its progress; its arrays are the
solver state at the last cycle boundary (``state/…``), the per-cycle element fields
(``fields/…``) and the histories of the completed cycles (``history/…``).

A checkpoint written inside a cycle (every ``[execution] checkpoint_minutes`` of
wall time, and when a run is stopped) adds the state at the last segment end of
that cycle (``mid/…``) and the cycle's history so far (``mid_history/…``); its
header gives that state's time (``mid_t_s``). The cycle-start state stays in, so a
cycle that diverges after a resume is still rerun from its start. Whoever reads a
checkpoint — a resumed run, a retry after a dead worker, the study's process
collecting an interrupted run — uses these functions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from headimpact.study._archive import load_checkpoint, save_checkpoint
from headimpact.study._data import RunRecord, RunSpec

__all__ = ["checkpoint_path", "save_run", "read_run", "record_from_checkpoint", "MidCycle"]


@dataclass
class MidCycle:
    """A run's progress inside the cycle after its last completed one.

    Attributes
    ----------
    state : dict of str -> array
        Solver state (checkpoint form) at time ``t_s``, a segment end.
    history : dict of str -> array
        The cycle's output records up to ``t_s``.
    t_s : float
    """

    state: dict
    history: dict = field(default_factory=dict)
    t_s: float = 0.0


def checkpoint_path(out: str | Path, key: str) -> Path:
    """``out/checkpoints/<key>.npz``."""
    return Path(out) / "checkpoints" / f"{key}.npz"


def read_run(spec: RunSpec, run: RunRecord, check: bool = True
             ) -> tuple[int, dict, int, MidCycle | None]:  # fmt: skip
    """Fill ``run``'s fields, history, cycles and solver facts from its checkpoint, if any.

    The checkpoint must match the spec's identity (``check``; the study's process
    collecting an interrupted run reads its own session's checkpoints unchecked).

    Returns
    -------
    (cycles done, solver state arrays, refinement level, progress in the next cycle)
        ``(0, {}, 0, None)`` without a checkpoint; the last item is None unless the
        checkpoint was written inside a cycle.
    """
    path = checkpoint_path(spec.out, spec.key)
    if not path.exists():
        return 0, {}, 0, None
    header, arrays = load_checkpoint(path, spec.identity if check else {})
    done = int(header["cycles_done"])
    run.fields = {k[7:]: v for k, v in arrays.items() if k.startswith("fields/")}
    run.history = {k[8:]: v for k, v in arrays.items() if k.startswith("history/")}
    run.cycles = [{"cycle": k + 1} for k in range(done)]
    run.info["steps"] = int(header.get("steps", 0))
    run.info["solve_s"] = float(header.get("solve_s", 0.0))
    run.info["refinements"] = list(header.get("refinements", []))
    run.info["threads"] = header.get("threads", "all cores")  # older checkpoints: sequential
    for key in ("dt_s", "n_deformable"):
        if key in header:
            run.info[key] = header[key]
    state = _prefixed(arrays, "state/")
    mid = None
    if "mid_t_s" in header:
        mid = MidCycle(_prefixed(arrays, "mid/"), _prefixed(arrays, "mid_history/"),
                       float(header["mid_t_s"]))  # fmt: skip
    return done, state, int(header.get("refine", 0)), mid


def _prefixed(arrays: dict, prefix: str) -> dict:
    return {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}


def save_run(spec: RunSpec, run: RunRecord, state_arrays: dict, cycles_done: int,
             mid: MidCycle | None = None) -> None:  # fmt: skip
    """Checkpoint the run (atomic): at a cycle boundary, or with ``mid`` inside the next cycle.

    ``state_arrays`` is the state at the boundary after cycle ``cycles_done``.
    """
    arrays = {f"state/{k}": v for k, v in state_arrays.items()}
    arrays.update({f"fields/{k}": v for k, v in run.fields.items()})
    arrays.update({f"history/{k}": v for k, v in run.history.items()})
    header = {
        **spec.identity,
        "cycles_done": cycles_done,
        "steps": run.info["steps"],
        "solve_s": run.info["solve_s"],
        "refine": run.info.get("refine", 0),
        "refinements": run.info.get("refinements", []),
        "threads": run.info["threads"],
        "dt_s": run.info["dt_s"],
        "n_deformable": run.info["n_deformable"],
    }
    if mid is not None:
        arrays.update({f"mid/{k}": v for k, v in mid.state.items()})
        arrays.update({f"mid_history/{k}": v for k, v in mid.history.items()})
        header["mid_t_s"] = float(mid.t_s)
    save_checkpoint(checkpoint_path(spec.out, spec.key), header, arrays)


def record_from_checkpoint(spec: RunSpec) -> RunRecord:
    """The record of a run that returned nothing (interrupted), from its checkpoint if any."""
    record = spec.record()
    if checkpoint_path(spec.out, spec.key).exists():
        read_run(spec, record, check=False)
        record.status, record.error = "partial", "interrupted"
    return record
