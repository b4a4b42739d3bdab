"""Finalise a study: from the runs' records to the analysed results on disk."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from headimpact.regions import REGION_ID, REGION_NAME
from headimpact.study._data import MAIN, StudyPlan
from headimpact.study.finalise._results import StudyResults

__all__ = ["finalise", "mesh_info"]


def finalise(plan: StudyPlan, records: list, wall0: float, executor,
             backup: Path | None = None) -> StudyResults:  # fmt: skip
    """Analyse the records of ``plan``'s runs and write every output the config asks for.

    ``backup``: where a ``--force`` moved the study this one replaces (named in the
    warnings of an incomplete study, which leaves it there).
    """
    from headimpact.study.finalise._analysis import analyse, maxima_sampling
    from headimpact.study.finalise._output import write_all

    results = StudyResults(config=plan.config, provenance=dict(plan.provenance))
    results.mesh = mesh_info(plan.head)
    results.runs = [r for r in records if r.role == MAIN]
    results.references = [r for r in records if r.role != MAIN]
    volume = next((r.volume for r in records if r.volume is not None), None)
    results.mesh["volume"] = volume if volume is not None else voxel_volumes(plan.head.mesh)
    prov = results.provenance
    prov["execution"] = executor.name
    prov["jobs"] = int(min(executor.jobs, len(records)))
    if executor.scheduler:
        prov["scheduler"] = executor.scheduler
    prov["wall_time_s"] = time.perf_counter() - wall0
    # Summed over runs and over the sessions of a resumed study (checkpointed per run).
    prov["solve_time_s"] = float(sum(r.info.get("solve_s", 0.0) for r in records))
    prov["steps"] = int(sum(r.info.get("steps", 0) for r in records))
    prov["n_elements"] = results.mesh["n_elements"]
    prov["dt_s"] = sorted({r.info["dt_s"] for r in records if "dt_s" in r.info})
    dts = np.concatenate([np.asarray(r.history.get("dt", []), float) for r in records] or [[]])
    if dts.size:  # the steps the adaptive step actually took (one per output interval)
        prov["dt_range_s"] = [float(dts.min()), float(dts.max())]
    first = next((r.info for r in records if "element" in r.info), {})
    for key in ("element", "stabilisation", "adaptive_step", "wave_speed_cap_m_s", "moduli"):
        if key in first:
            prov[key] = first[key]
    prov["maxima_sampling"] = maxima_sampling(results.config)
    records = _measured_records(plan)
    if records:
        prov["records"] = records
    analyse(results, plan)
    results.discretization = _error_bars(results)
    if backup is not None and not results.complete:
        results.warnings.append(
            f"This study replaced (--force) the one that was in {plan.out}: it did not "
            f"complete, so the replaced study is kept in {backup}; move it back or delete it."
        )
    write_all(results, plan.out, plan.head)
    return results


def _error_bars(results: StudyResults) -> dict:
    """Each cycle-1 paper metric against the shipped convergence table (built-in head only)."""
    from headimpact.metrics import error_bars
    from headimpact.study._head import mesh_kind

    c = results.config
    rows = int(c["head"].get("csf_layer_rows", 0))
    if c["head"]["source"] == "phantom":
        return {}
    mesh = mesh_kind(c["head"])
    return error_bars(results.cycles, builtin=c["head"]["source"] == "builtin",
                      mesh=mesh, rows=rows,
                      element=c["solver"]["element"], resolution_mm=c["head"]["resolution_mm"],
                      loading=c["loading"])  # fmt: skip


def _measured_records(plan: StudyPlan) -> dict[str, dict]:
    """Case -> the part of each measured record simulated (window) and how it ended (taper)."""
    out = {}
    for case in plan.cases:
        parts = getattr(case.kinematics, "parts", (case.kinematics,))
        for part in parts:
            info = getattr(part, "info", {})
            if "windows" in info:
                entry = out.setdefault(case.name, {"windows": [], "end_taper": []})
                entry["windows"] += info["windows"]
                entry["end_taper"] += info.get("end_taper", [])
    return out


def voxel_volumes(mesh) -> np.ndarray:
    """Element volumes without a solver, rigid skull 0 (as the solver reports).

    Voxel cubes h³; any other hexahedron (a resolved CSF layer, smoothed
    interfaces) by 2 × 2 × 2 Gauss points, exact for a trilinear one.
    """
    skull = np.asarray(mesh.region) == REGION_ID["skull"]
    if mesh.voxel_size:
        return np.where(skull, 0.0, mesh.voxel_size**3)
    from headimpact.geometry import hex_volumes

    return np.where(skull, 0.0, hex_volumes(np.asarray(mesh.nodes), np.asarray(mesh.elements)))


def mesh_info(head) -> dict[str, Any]:
    """What the analysis and the report need to know about the mesh."""
    mesh = head.mesh
    centroids = np.asarray(mesh.nodes)[np.asarray(mesh.elements)].mean(axis=1)
    return {
        "n_elements": int(mesh.n_elements),
        "n_nodes": int(mesh.n_nodes),
        "voxel_size_m": mesh.voxel_size,
        "centroids": centroids,
        "region": np.asarray(mesh.region, np.int32),
        "pairs": np.asarray(head.pairs, np.int64),
        "elements_per_region": {
            REGION_NAME[int(i)]: int(n)
            for i, n in enumerate(np.bincount(np.asarray(mesh.region)))
            if n and int(i) in REGION_NAME
        },
        "head": {k: v for k, v in head.info.items() if isinstance(v, str | int | float | dict)},
    }
