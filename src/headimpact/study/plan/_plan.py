"""Plan a study: read and check its inputs, resolve everything each run needs, list its runs.

Planning writes nothing: a missing or malformed input, variants that disagree on
a density or an element option that does not exist fail here, before execution
claims the output directory (:mod:`headimpact.study.execute`). Materials are
built once per variant, the ``[solver]`` section is translated once into
:class:`~headimpact.study._data.SolverOptions`, and each
:class:`~headimpact.study._data.RunSpec` carries its checkpoint identity, so a
run reads no config.
"""

from __future__ import annotations

import subprocess
import uuid
from pathlib import Path

from headimpact import __version__
from headimpact.study._data import INTACT, MAIN, LoadingCase, RunSpec, StudyPlan
from headimpact.study._head import HEAD_FILE
from headimpact.study.plan._cases import loading_cases
from headimpact.study.plan._head import study_head
from headimpact.study.plan._impact_log import intact_cases
from headimpact.study.plan._layer import layer_variants
from headimpact.study.plan._membranes import membrane_variants
from headimpact.study.plan._solver import cap_by_budget, solver_options
from headimpact.study.plan._variants import head_densities, study_variants

__all__ = ["plan_study", "physics_config", "git_revision"]


def plan_study(config: dict, out: str | Path, *, resume: bool, threads: str,
               device: str) -> StudyPlan:  # fmt: skip
    """The study's plan: head, variants, cases and one resolved run spec per run.

    Parameters
    ----------
    config : dict
        Resolved config.
    out : path
        The study's output directory (read only: a matching ``head.npz`` is reused).
    resume : bool
        Recorded in the provenance.
    threads : str
        Thread mode of the runs (``"all cores"`` in process, ``"one core"`` on CPU
        workers, ``"gpu"``).
    device : str
        The JAX device the study runs on, for the provenance.
    """
    out = Path(out).resolve()
    cases = loading_cases(config)  # bad input files fail first
    variants = study_variants(config)
    densities = head_densities(config, variants)  # variants disagreeing on a density fail
    cap, cap_record = cap_by_budget(config["solver"], config["head"])
    options = solver_options({**config["solver"], "wave_speed_cap_m_s": cap})
    head, digest, head_expect = study_head(config["head"], out, densities)
    variants, membranes = membrane_variants(
        variants, head.mesh, config["head"]["membrane_stiffness"]
    )
    variants, layer = layer_variants(
        variants, head.info.get("csf_layer"), config["head"]["resolution_mm"], options
    )
    common = {
        "solver": options,
        "out": str(out),
        "head_file": str(out / HEAD_FILE),
        "head_sha256": digest,
        "session": uuid.uuid4().hex,
        "threads": threads,
        "sample_strains": config["loading"]["type"] == "measured",
        "checkpoint_every_s": 60.0 * float(config["execution"]["checkpoint_minutes"]),
    }
    # the resolved cap: a budget table that changes between sessions must not change a
    # study's physics on resume (the checkpoints then name the differing key)
    physics = physics_config({**config, "solver": {**config["solver"],
                                                   "wave_speed_cap_m_s": cap}})  # fmt: skip
    n_elements = int(head.mesh.n_elements)

    def spec(variant: str, case: LoadingCase, role: str = MAIN) -> RunSpec:
        identity = {"config": physics, "variant": variant, "case": case.name,
                    "n_elements": n_elements, "mesh_sha256": digest,
                    "version": __version__}  # fmt: skip
        if case.digest:
            identity["case_sha256"] = case.digest
        if role != MAIN:
            identity["role"] = role
        materials = variants[variant].materials
        return RunSpec(variant, materials, case, identity=identity, role=role, **common)

    specs = [spec(v, case) for v in variants for case in cases]
    if config["loading"]["type"] == "impact-log":  # intact-brain references
        refs = intact_cases(cases)
        specs += [spec(v, case, INTACT) for v in variants if variants[v].memory for case in refs]
    provenance = {
        "version": __version__,
        "git_revision": git_revision(),
        "device": device,
        "precision": config["solver"]["precision"],
        "out_dir": str(out),
        "resumed": bool(resume),
    }
    if cap_record is not None:
        provenance["wave_speed_cap_budget"] = cap_record
    if membranes:
        provenance["membranes"] = membranes
    if layer:
        provenance["csf_layer"] = {**head.info["csf_layer"], "materials": layer}
    if "smoothing" in head.info:
        provenance["smoothing"] = head.info["smoothing"]
    return StudyPlan(config, out, head, variants, cases, specs, provenance, head_expect)


def physics_config(config: dict) -> dict:
    """The part of a resolved config that determines the numbers a run produces.

    Output choices (figures, report, which fields to write) may change between
    a killed run and its resume; everything else must match.
    """
    keep = ("head", "variants", "loading", "solver")
    out = {k: config[k] for k in keep}
    if config.get("materials"):
        out["materials"] = config["materials"]
    # Keys added after checkpoints existed are left out while at their defaults, so those
    # checkpoints still resume.
    for section, later in _LATER_DEFAULTS.items():
        out[section] = {k: v for k, v in out[section].items() if later.get(k, _NO_DEFAULT) != v}
    if not out["head"].get("csf_layer_rows"):  # a voxel CSF has no resolved layer to thin
        out["head"].pop("csf_layer_thickness", None)
        out["head"].pop("csf_layer_shape", None)
    return out


_NO_DEFAULT = object()
#: [loading] keys that postdate the first checkpoints, with their defaults.
_LOADING_LATER = {
    "rest_mode": "dynamic",
    "linear_acceleration_unit": "m/s^2",
    "log": "",
    "athlete_column": "athlete",
    "time_column": "time",
    "layout": {},
    "window": {},
    "plausibility_checks": True,
    "end_taper_ms": 15.0,
}
#: Keys (by section) that postdate the first checkpoints, with their defaults.
_LATER_DEFAULTS = {
    "head": {
        "csf_layer_rows": 0,
        "csf_layer_thickness": "extruded",  # the default before 2026-12-24 (now anatomical)
        "csf_layer_shape": "offset",
        "membrane_stiffness": "as-meshed",
        "smooth_interfaces": False,
    },  # fmt: skip
    "solver": {"maxima_interval_ms": 0.0},
    "loading": _LOADING_LATER,
}


def git_revision() -> str | None:
    """The package's git revision (``-dirty`` with uncommitted changes), or None."""
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5,
            check=False,
        )  # fmt: skip
        if out.returncode == 0:
            dirty = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                capture_output=True, text=True, timeout=5, check=False,
            ).stdout.strip()  # fmt: skip
            return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return None
