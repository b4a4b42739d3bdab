"""Validation-study outputs (SPEC §6): strain-component percentile and SVF histories, CORA.

For a measured-kinematics study the runner samples the brain's logarithmic
strain tensor at every output interval and records, per component ij (head
frame), the 95th and 75th volume-weighted percentiles (``e<ij>_p95``,
``e<ij>_p75``), MPS95/MPS50 (``mps95_field``, ``mps50``) and the strained
volume fractions (``svf_<ij>``, thresholds of SPEC §6). Given an experimental
CSV with a ``time_s`` column (s) and columns named like these, every common
signal is rated with CORA.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from headimpact.errors import InputError

__all__ = ["StrainSampler", "cora_table"]


class StrainSampler:
    """Strain statistics of the brain-bulk elements at a solver state.

    Uses the solver's per-element deformation gradient
    (:meth:`headimpact.solver.Solver.deformation_gradient`) and the metrics
    package for every statistic.
    """

    def __init__(self, solver, brain_mask: np.ndarray, volume: np.ndarray) -> None:
        self._solver = solver
        self._idx = np.flatnonzero(np.asarray(brain_mask))
        self._vol = np.asarray(volume)[self._idx]

    def use(self, solver) -> None:
        """Sample the states of ``solver`` from now on (same mesh, e.g. a finer step)."""
        self._solver = solver

    def __call__(self, state) -> dict[str, float]:
        """Record of the strain statistics at ``state``."""
        from headimpact import metrics as mt

        F = self._solver.deformation_gradient(state)[self._idx].astype(float)
        strain = mt.log_strain(F)
        mps = mt.max_principal_strain(F)
        out = {
            "mps95_field": float(mt.weighted_percentile(mps, self._vol, 95.0)),
            "mps50": float(mt.weighted_percentile(mps, self._vol, 50.0)),
        }
        for name, values in mt.strain_components(strain).items():
            out[f"e{name}_p95"] = float(mt.weighted_percentile(values, self._vol, 95.0))
            out[f"e{name}_p75"] = float(mt.weighted_percentile(values, self._vol, 75.0))
            out[f"svf_{name}"] = float(mt.strained_volume_fraction(strain, self._vol, name))
        return out


def _read_experiment(path: str) -> dict[str, np.ndarray]:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"validation.experimental: file not found: {p}")
    with open(p, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or "time_s" not in rows[0]:
        raise InputError(f"{p}: needs a header with a 'time_s' column (s) and signal columns")
    try:
        return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    except ValueError as exc:
        raise InputError(f"{p}: non-numeric value ({exc})") from None


def cora_table(results, path: str) -> list[dict]:
    """CORA rating of every simulated history that the experimental CSV also has."""
    from headimpact import metrics as mt

    exp = _read_experiment(path)
    rows = []
    for run in results.runs:
        h = run.history
        common = [k for k in exp if k != "time_s" and k in h]
        for signal in common:
            r = mt.cora(exp["time_s"], exp[signal], h["time_s"], h[signal])
            rows.append(
                {
                    "variant": run.variant,
                    "case": run.case,
                    "signal": signal,
                    "cora": r.total,
                    "corridor": r.corridor,
                    "phase": r.phase,
                    "size": r.size,
                    "progression": r.progression,
                    "rating": mt.iso_rating(r.total),
                }
            )
    if not rows:
        raise InputError(
            f"{path}: no column matches a simulated history; use names such as "
            "mps95_field, mps50, exx_p95, svf_xx"
        )
    return rows
