"""The results of a study in memory, and their layout on disk.

One directory per study (see ARCHITECTURE.md)::

    resolved_config.toml  cycles.csv  histories.csv  regions.csv
    gyral_sulcal.csv  gyral_sulcal_stats.csv  summary.json
    fields/<variant>_<case>.pvd, fields/<variant>_<case>_cNN.vtu, fields/cycle_fields.npz
    figures/*.png  report.html  checkpoints/<variant>_<case>.npz
    checkpoints/<variant>_<case>.heartbeat.json  head.npz (the cached head)
    impacts.csv  athletes.csv  (impact-log studies)

Tables are lists of row dicts with fixed column orders (the ``*_COLUMNS``
constants), so the CSV headers are stable and documented here.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from headimpact.study._archive import atomic_write_text
from headimpact.study._data import RunRecord

__all__ = [
    "CYCLE_COLUMNS",
    "REGION_COLUMNS",
    "GS_COLUMNS",
    "GS_STATS_COLUMNS",
    "IMPACT_COLUMNS",
    "ATHLETE_COLUMNS",
    "StudyResults",
]

#: cycles.csv, one row per (variant, case, cycle). Angular velocity rad/s,
#: angular acceleration rad/s², strain dimensionless (log strain), strain
#: rate 1/s, volume fractions and probabilities in [0, 1].
CYCLE_COLUMNS = (
    "variant", "case", "cycle", "t_start_s", "t_end_s",
    "peak_wx", "peak_wy", "peak_wz", "peak_ax", "peak_ay", "peak_az",
    "ubric", "bric", "mps95_peak", "cmps95", "csdm15", "cmpsr95", "csrdm40", "csrdm50",
    "p_cmps95", "p_csdm15", "p_ubric", "p_atleast1_cmps95", "p_atleast1_csdm15",
)  # fmt: skip
#: regions.csv: per-region CMPS95 per cycle (rows with cycle >= 1) and the fit
#: CMPS95(n) = A (b - exp(-k (n - d))) (one row per region, cycle = 0).
REGION_COLUMNS = (
    "variant", "case", "region", "cycle", "cmps95", "k", "k_se", "A", "b", "d", "fit_ok",
)  # fmt: skip
#: gyral_sulcal.csv: per pair and cycle, CMPS of the gyral and the sulcal element.
GS_COLUMNS = (
    "variant", "case", "pair", "gyral_element", "sulcal_element", "cycle",
    "cmps_gyral", "cmps_sulcal", "ratio_gyral", "ratio_sulcal",
)  # fmt: skip
#: gyral_sulcal_stats.csv: paired t-tests gyral vs sulcal.
GS_STATS_COLUMNS = (
    "variant", "case", "quantity", "cycle", "n", "mean_gyral", "mean_sulcal",
    "t", "p", "effect_size",
)  # fmt: skip
HISTORY_FIXED = ("variant", "case", "time_s", "mps95", "mpsr95")
#: impacts.csv (impact-log studies), one row per (variant, athlete, impact); the log's
#: extra columns follow. time_s: since the athlete's first impact; interval_s: since the
#: previous one (empty for the first); eta_mean/eta_min: softening η over the brain bulk
#: at rest after the impact (volume-weighted mean, minimum; 1 = intact); cmps95_intact:
#: the same impact on an intact brain; amplification = cmps95 / cmps95_intact.
IMPACT_COLUMNS = (
    "variant", "athlete", "impact", "time_s", "interval_s", "timestamp", "pulse_ms", "source",
    "peak_wx", "peak_wy", "peak_wz", "peak_ax", "peak_ay", "peak_az", "ubric", "bric",
    "mps95_peak", "cmps95", "csdm15", "cmpsr95", "csrdm40", "csrdm50",
    "p_cmps95", "p_csdm15", "p_ubric", "p_atleast1_cmps95", "p_atleast1_csdm15",
    "p_atleast1_ubric", "eta_mean", "eta_min", "cmps95_intact", "amplification",
)  # fmt: skip
#: athletes.csv: per (variant, athlete), P≥1 over all the athlete's impacts, strain-based
#: (CMPS95, CSDM15) and kinematics-only (UBrIC).
ATHLETE_COLUMNS = (
    "variant", "athlete", "n_impacts", "span_s", "max_cmps95", "max_amplification", "min_eta",
    "p_atleast1_cmps95", "p_atleast1_csdm15", "p_atleast1_ubric",
)  # fmt: skip


@dataclass
class StudyResults:
    """A study's results: runs, tables derived from them, mesh facts and provenance.

    Attributes
    ----------
    config : dict
        The resolved config.
    runs : list of RunRecord
    mesh : dict
        ``n_elements``, ``n_nodes``, ``voxel_size_m``, and arrays ``centroids``
        (n, 3) m, ``region`` (n,), ``volume`` (n,) m³, ``pairs`` (p, 2).
    cycles, regions, gyral_sulcal, gyral_sulcal_stats : list of dict
        The tables written as CSV (see the ``*_COLUMNS`` constants).
    references : list of RunRecord
        Impact-log studies: the intact-brain reference runs (amplification).
    impacts, athletes : list of dict
        Impact-log studies: ``impacts.csv`` and ``athletes.csv`` rows
        (:data:`IMPACT_COLUMNS`, :data:`ATHLETE_COLUMNS`; extra log columns appended).
    population : dict
        Impact-log studies: the recovery law per variant and other report facts.
    discretization : dict
        The expected discretization error of cycle 1's paper metrics
        (:func:`headimpact.metrics.error_bars`: statement, source, entries).
    strain_rate : list of dict
        CMPSR95 and CSRDM40/50 of cycle 1 and the last cycle per run.
    validation : dict
        Validation-study histories and CORA ratings (empty otherwise).
    provenance : dict
        Version, git revision, device, precision, wall time of this session
        (``wall_time_s``), solver time summed over runs and resumed sessions
        (``solve_time_s``), element count...
    warnings : list of str
        Shown at the top of the report.
    """

    config: dict
    runs: list[RunRecord] = field(default_factory=list)
    mesh: dict[str, Any] = field(default_factory=dict)
    cycles: list[dict] = field(default_factory=list)
    regions: list[dict] = field(default_factory=list)
    gyral_sulcal: list[dict] = field(default_factory=list)
    gyral_sulcal_stats: list[dict] = field(default_factory=list)
    strain_rate: list[dict] = field(default_factory=list)
    validation: dict[str, Any] = field(default_factory=dict)
    risk_curves: list[dict] = field(default_factory=list)
    provenance: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    references: list[RunRecord] = field(default_factory=list)
    impacts: list[dict] = field(default_factory=list)
    athletes: list[dict] = field(default_factory=list)
    population: dict[str, Any] = field(default_factory=dict)
    discretization: dict[str, Any] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """True when every run finished all its cycles."""
        return bool(self.runs) and all(r.status == "complete" for r in self.runs)

    def run(self, variant: str, case: str) -> RunRecord:
        """The run of ``variant`` under loading ``case``."""
        for r in self.runs:
            if (r.variant, r.case) == (variant, case):
                return r
        raise KeyError((variant, case))

    @property
    def variants(self) -> list[str]:
        """Variant names in config order."""
        return list(dict.fromkeys(r.variant for r in self.runs))

    @property
    def cases(self) -> list[str]:
        """Loading-case names in config order."""
        return list(dict.fromkeys(r.case for r in self.runs))

    def describe(self) -> str:
        """A short plain-text summary: CMPS95 per cycle per run and where files are."""
        lines = [
            f"study {self.config['study']['name']!r}: "
            + ("complete" if self.complete else "INCOMPLETE")
        ]
        for r in self.runs:
            values = " ".join(f"{row['cmps95']:.4f}" for row in r.cycles)
            status = "" if r.status == "complete" else f"  [{r.status}: {r.error}]"
            lines.append(f"  {r.variant:>8s} {r.case:<10s} CMPS95 by cycle: {values}{status}")
        if "out_dir" in self.provenance:
            lines.append(f"results in {self.provenance['out_dir']}")
            if not self.complete:
                lines.append(
                    "after fixing the cause, continue from the last complete cycles "
                    "with --resume, or start over with --force"
                )
        return "\n".join(lines)

    def histories_rows(self) -> list[dict]:
        """histories.csv rows: one per (run, output sample)."""
        rows = []
        for r in self.runs:
            h = r.history
            if not h:
                continue
            extra = [k for k in h if k not in HISTORY_FIXED]
            for i in range(len(h["time_s"])):
                row = {"variant": r.variant, "case": r.case}
                row.update({k: float(h[k][i]) for k in ("time_s", "mps95", "mpsr95", *extra)})
                rows.append(row)
        return rows

    # ------------------------------------------------------------------ disk
    def write(self, out: str | Path) -> None:
        """Write every table, summary.json and fields/cycle_fields.npz to ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "cycles.csv", self.cycles, CYCLE_COLUMNS)
        hist = self.histories_rows()
        hist_cols = list(HISTORY_FIXED) + sorted(
            {k for row in hist for k in row} - set(HISTORY_FIXED)
        )
        write_csv(out / "histories.csv", hist, hist_cols)
        write_csv(out / "regions.csv", self.regions, REGION_COLUMNS)
        write_csv(out / "gyral_sulcal.csv", self.gyral_sulcal, GS_COLUMNS)
        write_csv(out / "gyral_sulcal_stats.csv", self.gyral_sulcal_stats, GS_STATS_COLUMNS)
        if self.impacts:
            extra = self.population.get("extra_columns", [])
            write_csv(out / "impacts.csv", self.impacts, IMPACT_COLUMNS + tuple(extra))
            write_csv(out / "athletes.csv", self.athletes, ATHLETE_COLUMNS)
        atomic_write_text(
            out / "summary.json", json.dumps(self.summary(), indent=1, default=_json_default)
        )
        arrays = {f"{r.key}/{k}": v for r in self.runs for k, v in r.fields.items()}
        arrays.update(
            {f"mesh/{k}": np.asarray(v) for k, v in self.mesh.items() if isinstance(v, np.ndarray)}
        )
        (out / "fields").mkdir(exist_ok=True)
        _atomic_savez(out / "fields" / "cycle_fields.npz", arrays)

    def summary(self) -> dict:
        """Everything in one JSON-ready document (tables, runs, provenance, config)."""
        return {
            "study": self.config["study"]["name"],
            "complete": self.complete,
            "provenance": self.provenance,
            "config": self.config,
            "mesh": {k: v for k, v in self.mesh.items() if not isinstance(v, np.ndarray)},
            "runs": [
                {
                    "variant": r.variant,
                    "case": r.case,
                    "n_cycles": r.n_cycles,
                    "cycles_done": r.n_done,
                    "status": r.status,
                    "error": r.error,
                    **r.info,
                }
                for r in self.runs
            ],
            "warnings": self.warnings,
            "discretization": self.discretization,
            "risk_curves": self.risk_curves,
            "cycles": self.cycles,
            "regions": self.regions,
            "gyral_sulcal_stats": self.gyral_sulcal_stats,
            "strain_rate": self.strain_rate,
            "validation": self.validation,
            "histories": [
                {
                    "variant": r.variant,
                    "case": r.case,
                    **{k: np.asarray(v).tolist() for k, v in r.history.items()},
                }
                for r in self.runs
            ],
            "gyral_sulcal": self.gyral_sulcal,
            "references": [
                {
                    "variant": r.variant,
                    "case": r.case,
                    "role": r.role,
                    "n_cycles": r.n_cycles,
                    "cycles_done": r.n_done,
                    "status": r.status,
                    "error": r.error,
                    **r.info,
                }
                for r in self.references
            ],
            "impacts": self.impacts,
            "athletes": self.athletes,
            "population": self.population,
        }

    @classmethod
    def load(cls, out: str | Path) -> StudyResults:
        """Read a results directory written by :meth:`write` (e.g. to redraw figures)."""
        out = Path(out)
        doc = json.loads((out / "summary.json").read_text())
        res = cls(
            config=doc["config"],
            provenance=doc["provenance"],
            warnings=doc["warnings"],
            cycles=doc["cycles"],
            regions=doc["regions"],
            gyral_sulcal=doc["gyral_sulcal"],
            gyral_sulcal_stats=doc["gyral_sulcal_stats"],
            strain_rate=doc["strain_rate"],
            validation=doc["validation"],
            risk_curves=doc["risk_curves"],
            mesh=dict(doc["mesh"]),
            impacts=doc.get("impacts", []),
            athletes=doc.get("athletes", []),
            population=doc.get("population", {}),
            discretization=doc.get("discretization", {}),
        )
        with np.load(out / "fields" / "cycle_fields.npz") as data:
            arrays = {k: data[k] for k in data.files}
        for k, v in arrays.items():
            if k.startswith("mesh/"):
                res.mesh[k[5:]] = v
        hist = {(h["variant"], h["case"]): h for h in doc["histories"]}
        for info in doc["runs"]:
            r = RunRecord(
                info["variant"],
                info["case"],
                info["n_cycles"],
                status=info["status"],
                error=info["error"],
            )
            r.info = {
                k: v
                for k, v in info.items()
                if k not in ("variant", "case", "n_cycles", "cycles_done", "status", "error")
            }
            r.cycles = [
                c for c in doc["cycles"] if (c["variant"], c["case"]) == (r.variant, r.case)
            ]
            prefix = r.key + "/"
            r.fields = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
            h = hist.get((r.variant, r.case), {})
            r.history = {k: np.asarray(v) for k, v in h.items() if k not in ("variant", "case")}
            res.runs.append(r)
        return res


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj)}")


def _fmt(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        v = float(v)
        return "nan" if math.isnan(v) else repr(v)
    return v


def write_csv(path: Path, rows: list[dict], columns) -> None:
    """Write ``rows`` with exactly ``columns`` (missing values empty), atomically."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for row in rows:
            w.writerow([_fmt(row.get(c, "")) for c in columns])
    os.replace(tmp, path)


def _atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)
