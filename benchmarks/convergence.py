"""Mesh convergence of the paper's metrics (issues #12 §3, #17 §2): one small JSON file per run.

One run = the built-in head at one brain resolution, one mesh kind, one element,
one variant (HE or Mullins), one axis (coronal 15 rad/s or sagittal 36 rad/s), one
15 ms half-sine and the 200 ms rest (215 ms), float32, adaptive step, run with
``headimpact.study.run_study`` exactly as a user runs it (one study of one run,
checkpoints, the study's analysis). Each finished run leaves
``benchmarks/convergence/<mesh>_<element>_<mm>_<variant>_<axis>.json`` (metrics,
steps, solve seconds, commit, CPU model, what else ran beside it); a run whose file
exists is skipped, so the reference survives a session's end or a machine change
(scratch studies go to ``--scratch``, resumable with their checkpoints).

Mesh kinds: ``voxels`` (today's uniform voxel head) and ``resolved`` (the CSF layer
resolved across its anatomical thickness, ``[head] csf_rows``); ``resolved-anatomical``:
the layer's rows thinned at tight folds at the compliance of its full thickness
(``[head] csf_layer_thickness = "anatomical"``); ``-faired``: the layer between faired
brain and skull surfaces (``[head] csf_layer_shape = "faired"``).

    uv run python benchmarks/convergence.py --mesh voxels --elements c3d8r --res 6,4,3 \\
        --beside "nothing"                       # runs what is missing, one at a time
    uv run python benchmarks/convergence.py --table     # the NOTES table and the limit
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROWS = HERE / "convergence"
PACKAGE_TABLE = HERE.parent / "src" / "headimpact" / "metrics" / "data" / "discretization.toml"
PEAK = {"coronal": 15.0, "sagittal": 36.0}
#: Rows of the resolved CSF layer (its 3 mm in 0.75 mm rows, the slab's 8-row size).
RESOLVED_ROWS = 4
#: The metrics a row keeps and the limit table extrapolates.
METRICS = ("cmps95", "csdm15", "cmpsr95", "peak_mps95")


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", default=str(ROWS), help="folder of the per-run JSON files")
    p.add_argument("--scratch", default="/tmp/headimpact-convergence",
                   help="folder of the runs' studies (checkpoints, resumable)")  # fmt: skip
    p.add_argument("--mesh", default="voxels",
                   help="voxels, resolved, resolved-anatomical; "
                        "+'-faired': the layer between faired surfaces, "
                        "+'-tc': thickness-consistent membranes, "
                        "+'-smooth': faired interfaces")  # fmt: skip
    p.add_argument("--elements", default="c3d8r")
    p.add_argument("--res", default="6,4,3")
    p.add_argument("--variants", default="he,mullins")
    p.add_argument("--axes", default="coronal,sagittal")
    p.add_argument(
        "--no-cap",
        action="store_true",
        help="uncapped (default: the wave-speed cap 'auto', as the rows in NOTES)",
    )
    p.add_argument("--beside", default="unknown",
                   help="what else ran on the machine (recorded in each row)")  # fmt: skip
    p.add_argument("--table", action="store_true", help="print the NOTES tables and the limit")
    p.add_argument("--dry-run", action="store_true", help="list the runs that are missing")
    p.add_argument(
        "--package",
        action="store_true",
        help="write the error table the product ships (metrics/data/discretization.toml)",
    )
    return p.parse_args(argv)


def row_name(mesh: str, element: str, res: float, variant: str, axis: str) -> str:
    """File stem of one run: ``<mesh>_<element>_<mm>_<variant>_<axis>``."""
    return f"{mesh}_{element}_{res:g}_{variant}_{axis}"


def _config(mesh: str, element: str, res: float, variant: str, axis: str, cap: bool) -> dict:
    from headimpact.study import load_config
    from headimpact.study.plan import mesh_kind

    config = load_config("paper-single-axis")
    config["study"]["name"] = f"convergence {row_name(mesh, element, res, variant, axis)}"
    config["head"]["resolution_mm"] = float(res)
    config["head"]["gyral_sulcal_pairs"] = 0
    if mesh.startswith("resolved"):
        config["head"]["csf_layer_rows"] = RESOLVED_ROWS
    # the thinned rows at the full layer's compliance, or as extruded (the study default is
    # "anatomical" since 2026-12-24: a "resolved" row must say "extruded")
    config["head"]["csf_layer_thickness"] = "anatomical" if "-anatomical" in mesh else "extruded"
    if "-faired" in mesh:  # the layer between faired brain and skull surfaces
        config["head"]["csf_layer_shape"] = "faired"
    if "-tc" in mesh:  # thickness-consistent membranes (E·t of the 1 mm mesh)
        config["head"]["membrane_stiffness"] = "thickness-consistent"
    if "-smooth" in mesh:  # the brain-CSF and CSF-dura staircases faired
        config["head"]["smooth_interfaces"] = True
    config["variants"]["names"] = [variant]
    config["loading"]["axes"] = [axis]
    config["loading"]["cycles"] = 1
    config["solver"]["element"] = element
    config["solver"]["wave_speed_cap_m_s"] = -1.0 if cap else 0.0
    for key in ("vtu", "figures", "report"):
        config["output"][key] = False
    if mesh_kind(config["head"]) != mesh:
        raise SystemExit(f"--mesh {mesh}: not a mesh name (the config builds "
                         f"{mesh_kind(config['head'])!r}; suffixes in this order: "
                         "-anatomical, -faired, -tc, -smooth)")  # fmt: skip
    return config


def cpu_model() -> str:
    """``lscpu``'s model name, with its family, model and widest vector ISA.

    The name alone can hide two CPUs: "AMD EPYC" was a Zen 1 with AVX2 on 2026-12-18 and a
    family-26 (Zen 5) with AVX-512 on 2026-12-25, 2.5× apart on the minimal step.
    """
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown"
    field = dict(line.split(":", 1) for line in out.splitlines() if ":" in line)
    field = {k.strip(): v.strip() for k, v in field.items()}
    name = field.get("Model name", platform.processor() or "unknown")
    flags = set(field.get("Flags", "").split())
    isa = next((f for f in ("avx512f", "avx2", "sse4_2") if f in flags), None)
    extra = [f"family {field['CPU family']}" if "CPU family" in field else None,
             f"model {field['Model']}" if "Model" in field else None,
             {"avx512f": "AVX-512", "avx2": "AVX2", "sse4_2": "SSE4.2"}.get(isa)]  # fmt: skip
    extra = [e for e in extra if e]
    return f"{name} ({', '.join(extra)})" if extra else name


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                             capture_output=True, text=True, check=True)  # fmt: skip
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def study_metrics(path: Path) -> dict:
    """The one run of a finished study directory: its metrics, steps and cost."""
    summary = json.loads((path / "summary.json").read_text())
    (cycle,) = list(csv.DictReader(open(path / "cycles.csv")))
    (hist,) = summary["histories"]
    (info,) = summary["runs"]
    col = {k: np.asarray(v, float) for k, v in hist.items() if k not in ("variant", "case")}
    internal, hg = col["internal"], col["hourglass"]
    loaded = internal > 0.1 * internal.max()
    took = internal + col["damage_dissipated"] + col["viscous_dissipated"]  # the materials'
    took_loaded = took > 0.1 * took.max()
    stored = col["kinetic"] + internal + hg
    spent = col["bulk_viscous"] + took - internal
    work = col["external_work"]
    return {
        **{k: float(cycle[k]) for k in ("cmps95", "csdm15", "cmpsr95")},
        "peak_mps95": float(col["mps95"].max()),
        "residual": float(col["mps95"][-1] / col["mps95"].max()),
        "hg_ratio": float(np.max(hg[loaded] / internal[loaded])),
        # against what the materials took of the work (stored + dissipated), the report's
        # divisor (loaded: above a tenth of its peak, as hg_ratio): the stored energy alone
        # is inflated where the CSF's branch energy outgrows the work (resolved sagittal rows)
        "hg_ratio_work": float(np.max(hg[took_loaded] / took[took_loaded])),
        # the materials' split of the work into stored and dissipated energy (the CSF's
        # Prony branches keep a small-strain ψ, off where a CSF point is sheared far)
        "balance": float(np.abs(stored + spent - work).max() / np.abs(work).max()),
        # the integrator's own balance: kinetic energy + work of the internal forces
        # against the work of the frame forces (independent of the materials' split)
        "work_balance": float(
            np.abs(col["kinetic"] + col["internal_work"] - work).max() / np.abs(work).max()
        ),
        "steps": int(info.get("steps", 0)),
        "solve_s": float(info.get("solve_s", 0.0)),
        "elements": int(info.get("n_deformable", 0)),
        "cap_m_s": info.get("wave_speed_cap_m_s") or 0.0,
    }


def run(args) -> None:
    from headimpact.study import run_study

    rows = Path(args.rows)
    rows.mkdir(parents=True, exist_ok=True)
    for mesh in args.mesh.split(","):
        for element in args.elements.split(","):
            for res in (float(r) for r in args.res.split(",")):
                for axis in args.axes.split(","):
                    for variant in args.variants.split(","):
                        name = row_name(mesh, element, res, variant, axis)
                        if (rows / f"{name}.json").exists():
                            continue
                        if args.dry_run:
                            print("missing:", name)
                            continue
                        _run_one(run_study, rows, Path(args.scratch), name,
                                 (mesh, element, res, variant, axis), args)  # fmt: skip


def _run_one(run_study, rows: Path, scratch: Path, name: str, key: tuple, args) -> None:
    mesh, element, res, variant, axis = key
    config = _config(mesh, element, res, variant, axis, not args.no_cap)
    load0 = os.getloadavg()[0]
    commit = _commit()  # the code that runs, not what HEAD is when the run ends
    t0 = time.perf_counter()
    run_study(config, scratch / name, jobs=1, progress=False, resume=True)
    wall = time.perf_counter() - t0
    row = {
        "mesh": mesh, "element": element, "resolution_mm": res, "variant": variant,
        "axis": axis, "peak_rad_s": PEAK[axis],
        "csf_layer_rows": RESOLVED_ROWS if mesh.startswith("resolved") else 0,
        "membranes": "thickness-consistent" if mesh.endswith("-tc") else "as-meshed",
        "duration_ms": 215.0, "precision": "float32",
        **study_metrics(scratch / name),
        "wall_s": round(wall, 1), "commit": commit, "cpu_model": cpu_model(),
        "beside": args.beside, "load_average": [round(load0, 2), round(os.getloadavg()[0], 2)],
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "command": f"benchmarks/convergence.py --mesh {mesh} --elements {element} "
                   f"--res {res:g} --variants {variant} --axes {axis}"
                   + (" --no-cap" if args.no_cap else ""),
    }  # fmt: skip
    tmp = rows / f".{name}.json.tmp"
    tmp.write_text(json.dumps(row, indent=1) + "\n")
    tmp.replace(rows / f"{name}.json")
    print(f"{name}: CMPS95 {row['cmps95']:.4f}, {row['steps']} steps, {wall:.0f} s", flush=True)


def read_rows(rows: Path) -> list[dict]:
    """Every finished run in ``rows``."""
    return [json.loads(p.read_text()) for p in sorted(Path(rows).glob("*.json"))]


def main(argv=None) -> int:
    args = _parse(argv)
    if args.table or args.package:
        from convergence_table import limits, package_table, table  # benchmarks/

        rows = read_rows(Path(args.rows))
        if not rows:
            print(f"no rows in {args.rows}", file=sys.stderr)
            return 1
        if args.package:
            kinds = {(v, a): L["mesh"] for (v, a, m), L in limits(rows).items() if m == "cmps95"}
            if len(set(kinds.values())) > 1:  # one table, one reference: no mix of the two
                print("the cases' limits come from different meshes ("
                      + ", ".join(f"{v} {a}: {k}" for (v, a), k in sorted(kinds.items()))
                      + "); run the missing reference rows first", file=sys.stderr)  # fmt: skip
                return 1
            PACKAGE_TABLE.write_text(package_table(rows))
            print(f"wrote {PACKAGE_TABLE}")
        else:
            print(table(rows))
        return 0
    run(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
