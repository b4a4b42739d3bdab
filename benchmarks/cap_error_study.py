"""Error study of the wave-speed cap (issue #11 §1): capped vs uncapped on the built-in head.

Each case is one (resolution, variant, axis, option set) run of the paper's single-axis
loading (peak ω = MMA mean of the axis, 15 ms half-sine, 200 ms dynamic rest) for
``--cycles`` cycles, solved exactly as a study solves it (skull frame, float32, adaptive
step, cycle windows, running maxima). Per cycle: CMPS95, CSDM15, CMPSR95 over the brain
bulk; per output time: MPS95. Results go to ``OUT/<case>.json`` (a case already there is
not rerun) and the comparison table to stdout (``--table``).

Option sets (``--sets``):

- ``ref``: uncapped (the product's physics);
- ``cap``: wave speed capped at the membranes' c_d ('auto', 325 m/s);
- ``ref_half``: uncapped with half the step (safety 0.4): the step-size error of ``ref``;
- ``cap_refdt``: capped, but run with the uncapped run's step (fixed, adaptive off), so it
  differs from ``ref`` by the bulk modulus alone and from ``cap`` by the step alone;
- ``cap_bv``: capped, with the linear bulk viscosity of the uncapped material (its c_d),
  so the cap does not change the bulk-viscous damping;
- ``ref_nobv`` / ``cap_nobv``: no bulk viscosity at all, both.

    uv run python benchmarks/cap_error_study.py --out /work/runs/caperr --res 10,8,6 \\
        --variants he,mullins --axes coronal,sagittal,axial --sets ref,cap --jobs 2
    uv run python benchmarks/cap_error_study.py --out /work/runs/caperr --table
    uv run python benchmarks/cap_error_study.py --out benchmarks/cap_error --budget \\
        src/headimpact/materials/data/wave_speed_cap_budget.toml

``--budget`` writes the error budget the built-in studies' default cap follows (issue 18
§4): per resolution and table case (variant, axis of the shipped discretization table),
the cap's largest change of CMPS95, CSDM15 and CMPSR95 over the cycles against a third of
that mesh's distance to the extrapolated limit (``metrics/data/discretization.toml``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from convergence import _commit, cpu_model  # noqa: E402

AXIS = {"coronal": ("x", 15.0), "sagittal": ("y", 36.0), "axial": ("z", 19.8)}


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--res", default="10,8,6")
    p.add_argument("--variants", default="he,mullins")
    p.add_argument("--axes", default="coronal,sagittal,axial")
    p.add_argument("--sets", default="ref,cap")
    p.add_argument("--cycles", type=int, default=2)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--table", action="store_true", help="print the comparison table only")
    p.add_argument("--beside", default="not stated", help="what else ran on the machine")
    p.add_argument("--budget", help="write the cap's error budget (TOML) to this path")
    p.add_argument("--budget-set", default="cap", help="the capped set the budget is for")
    return p.parse_args(argv)


def _case_name(res, variant, axis, opt):
    return f"{res:g}mm_{variant}_{axis}_{opt}"


def _solver_kwargs(opt: str, ref_dt: float | None):
    kw = {}
    if opt.startswith("cap"):
        kw["wave_speed_cap"] = "auto"
    if opt == "ref_half":
        kw["safety"] = 0.4
    if opt == "cap_refdt":
        kw["dt"] = ref_dt
    if opt.endswith("nobv"):
        kw["bulk_viscosity"] = (0.0, 0.0)
    return kw


def run_case(args):
    """One run in this (single-core) process; writes OUT/<case>.json."""
    out, res, variant, axis, opt, cycles, ref_dt, beside = args
    import numpy as np

    from headimpact.geometry import BRAIN_BULK, REGION_ID, build_head
    from headimpact.loading import single_axis
    from headimpact.materials import head_variant, region_densities
    from headimpact.metrics import cmps95, cmpsr95, csdm
    from headimpact.precision import set_precision
    from headimpact.solver import Solver

    set_precision("float32")
    head = build_head(None, resolution_mm=res, densities=region_densities(head_variant(variant)))
    ax, peak = AXIS[axis]
    seq = single_axis(ax, n_cycles=cycles, peak=peak, duration=0.015, rest=0.2)
    kw = _solver_kwargs(opt, ref_dt)
    if opt == "cap_bv":
        kw["safety"] = 0.8 * 0.8  # ξ = 0.06 c_orig/c_cap ≈ 0.27 lowers the stable step (×0.82)
    t0 = time.perf_counter()
    solver = Solver(head.mesh, head_variant(variant), seq, dtype="float32", **kw)
    if opt == "cap_bv":  # bulk viscosity with the uncapped materials' wave speeds
        plain = Solver(head.mesh, head_variant(variant), seq, dtype="float32")
        solver.arrays = solver.arrays._replace(rho_c=plain.arrays.rho_c)
    state = solver.init()
    build = time.perf_counter() - t0
    brain = np.isin(head.mesh.region, [REGION_ID[n] for n in BRAIN_BULK])
    vol = solver.element_volumes()[brain]
    rows, hist = [], []
    status = "ok"
    t1 = time.perf_counter()
    try:
        for k in range(cycles):
            state, h = solver.advance(state, float(seq.windows[k, 1]))
            hist.append(h)
            f = solver.cycle_fields(state)
            cm, cr = f["cmps"][brain][None], f["cmpsr"][brain][None]
            rows.append({
                "cycle": k + 1,
                "cmps95": float(cmps95(cm, vol)[0]),
                "csdm15": float(csdm(cm, vol, 0.15)[0]),
                "cmpsr95": float(cmpsr95(cr, vol)[0]),
            })  # fmt: skip
            state = solver.reset_cycle(state)
    except Exception as exc:  # noqa: BLE001 - a diverged case is a result too
        status = f"{type(exc).__name__}: {str(exc)[:300]}"
    solve = time.perf_counter() - t1
    H = {key: np.concatenate([h[key] for h in hist]).tolist() for key in hist[0]} if hist else {}
    info = solver.info()
    result = {
        "case": _case_name(res, variant, axis, opt), "res_mm": res, "variant": variant,
        "axis": axis, "set": opt, "status": status, "cycles": rows, "steps": int(state.step),
        "n_elements": solver.n_elements, "dt_stable": solver.dt_stable, "build_s": build,
        "solve_s": solve, "wave_speed_cap": info["wave_speed_cap"], "materials":
        info["materials"], "time_s": H.get("time", []), "mps95": H.get("mps95", []),
        "dt": H.get("dt", []), "threads": os.environ.get("HI_THREADS", "?"),
        "energy_balance": _balance(H), "cpu_model": cpu_model(), "commit": _commit(),
        "affinity": sorted(os.sched_getaffinity(0)), "beside": beside,
        "load_average": round(os.getloadavg()[0], 2),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }  # fmt: skip
    path = Path(out) / f"{result['case']}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result))
    os.replace(tmp, path)
    return result["case"], status, solve


def _balance(H):
    import numpy as np

    if not H:
        return None
    stored = np.add(np.add(H["kinetic"], H["internal"]), H["hourglass"])
    spent = np.add(np.add(H["bulk_viscous"], H["damage_dissipated"]), H["viscous_dissipated"])
    W = np.asarray(H["external_work"])
    return float(np.abs(stored + spent - W).max() / max(np.abs(W).max(), 1e-30))


def _init_worker(counter, lock):
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ["HI_THREADS"] = "one core"
    cpus = sorted(os.sched_getaffinity(0))
    with lock:
        i = counter.value
        counter.value += 1
    os.sched_setaffinity(0, {cpus[i % len(cpus)]})


def main(argv=None) -> int:
    args = _parse(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.table:
        print(table(out))
        return 0
    if args.budget:
        text = budget(out, args.budget_set)
        Path(args.budget).write_text(text)
        print(text)
        return 0
    todo = []
    for res in (float(r) for r in args.res.split(",")):
        for variant in args.variants.split(","):
            for axis in args.axes.split(","):
                for opt in args.sets.split(","):
                    name = _case_name(res, variant, axis, opt)
                    if (out / f"{name}.json").exists():
                        continue
                    ref_dt = None
                    if opt == "cap_refdt":
                        ref = out / f"{_case_name(res, variant, axis, 'ref')}.json"
                        if not ref.exists():
                            print(f"{name}: needs the ref case first", file=sys.stderr)
                            continue
                        dts = json.loads(ref.read_text())["dt"]
                        ref_dt = float(sorted(dts)[len(dts) // 2])  # the ref's median step
                    case = (str(out), res, variant, axis, opt, args.cycles, ref_dt, args.beside)
                    todo.append(case)
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    counter, lock = ctx.Value("i", 0), ctx.Lock()
    t0 = time.perf_counter()
    with ctx.Pool(args.jobs, initializer=_init_worker, initargs=(counter, lock)) as pool:
        for name, status, solve in pool.imap_unordered(run_case, todo):
            print(f"{name}: {status} ({solve:.0f} s), {time.perf_counter() - t0:.0f} s so far",
                  flush=True)  # fmt: skip
    return 0


def table(out: Path) -> str:
    """Markdown table: every set against ``ref`` per (resolution, variant, axis, cycle)."""
    import numpy as np

    cases = {}
    for p in sorted(out.glob("*.json")):
        r = json.loads(p.read_text())
        cases[(r["res_mm"], r["variant"], r["axis"], r["set"])] = r
    lines = [
        "| res mm | variant | axis | set | cycle | CMPS95 ref → set (Δ %) "
        "| CSDM15 ref → set (Δ) | CMPSR95 ref → set (Δ %) | max abs ΔMPS95(t) ÷ peak "
        "| steps ref / set | solve s ref / set |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    worst = {}
    for (res, var, axis, opt), r in sorted(cases.items(), key=lambda kv: (-kv[0][0], *kv[0][1:])):
        if opt == "ref":
            continue
        ref = cases.get((res, var, axis, "ref"))
        if ref is None or r["status"] != "ok" or ref["status"] != "ok":
            lines.append(f"| {res:g} | {var} | {axis} | {opt} | – | {r['status'][:40]} | | | | | |")
            continue
        t = np.asarray(ref["time_s"])
        a, b = np.asarray(ref["mps95"]), np.interp(t, r["time_s"], r["mps95"])
        dmps = float(np.abs(a - b).max() / a.max())
        for c0, c1 in zip(ref["cycles"], r["cycles"], strict=True):
            d_cm = 100 * (c1["cmps95"] / c0["cmps95"] - 1)
            d_cs = c1["csdm15"] - c0["csdm15"]
            d_cr = 100 * (c1["cmpsr95"] / c0["cmpsr95"] - 1)
            w = worst.setdefault(opt, [0.0, 0.0, 0.0, 0.0])
            w[:] = [max(w[0], abs(d_cm)), max(w[1], abs(d_cs)), max(w[2], abs(d_cr)),
                    max(w[3], dmps)]  # fmt: skip
            lines.append(
                f"| {res:g} | {var} | {axis} | {opt} | {c0['cycle']} | {c0['cmps95']:.4f} → "
                f"{c1['cmps95']:.4f} ({d_cm:+.2f}) | {c0['csdm15']:.3f} → {c1['csdm15']:.3f} "
                f"({d_cs:+.3f}) | {c0['cmpsr95']:.1f} → {c1['cmpsr95']:.1f} ({d_cr:+.2f}) | "
                f"{dmps:.3f} | {ref['steps']} / {r['steps']} | {ref['solve_s']:.0f} / "
                f"{r['solve_s']:.0f} |"
            )
    lines.append("")
    for opt, w in worst.items():
        lines.append(
            f"- `{opt}` vs `ref`, worst over all cases: |ΔCMPS95| {w[0]:.2f} %, |ΔCSDM15| "
            f"{w[1]:.3f}, |ΔCMPSR95| {w[2]:.2f} %, max |ΔMPS95(t)| {100 * w[3]:.1f} % of the peak"
        )
    return "\n".join(lines)


#: cycles.csv-style metric -> (table metric, relative?)
_BUDGET_METRICS = {"cmps95": True, "csdm15": False, "cmpsr95": True}


def budget(out: Path, capped: str = "cap") -> str:
    """The cap's error budget as TOML: every (resolution, table case, metric) measured."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    from headimpact.metrics._discretization import discretization_table

    cases = {}
    for p in sorted(out.glob("*.json")):
        r = json.loads(p.read_text())
        if r["status"] == "ok":
            cases[(r["res_mm"], r["variant"], r["axis"], r["set"])] = r
    table_rows = discretization_table()["row"]
    lines = [
        "# The wave-speed cap's error budget (issue 18 §4), written by",
        "# `benchmarks/cap_error_study.py --budget` from the case files in benchmarks/cap_error/",
        "# and the shipped discretization table (metrics/data/discretization.toml).",
        "#",
        "# Built-in head (voxel CSF, c3d8r, membranes as meshed), the paper's single-axis",
        "# loading (MMA mean peaks, 15 ms half-sine, 200 ms rest), 2 cycles, float32, adaptive",
        "# step. change = the largest |capped - uncapped| over the cycles (percent of the",
        "# uncapped value for CMPS95 and CMPSR95, absolute for CSDM15); distance = |deviation",
        "# from the limit| of that mesh in the table (cycle 1, the capped model). The built-in",
        "# studies cap the wave speed (wave_speed_cap_m_s = -2) at a resolution where every",
        "# table case has every metric within change <= distance / 3.",
        "",
        "[meta]",
        f'set = "{capped}"',
        'rule = "change <= distance / 3 for CMPS95, CSDM15 and CMPSR95 on every table case"',
        'source = "benchmarks/cap_error/*.json; benchmarks/NOTES.md, wave-speed cap by an error '
        'budget"',
        "",
    ]
    for (res, var, axis, opt), r in sorted(cases.items()):
        if opt != capped or (res, var, axis, "ref") not in cases:
            continue
        ref = cases[(res, var, axis, "ref")]
        for metric, relative in _BUDGET_METRICS.items():
            found = [t for t in table_rows if t["mesh"] == "voxels" and t["element"] == "c3d8r"
                     and abs(t["resolution_mm"] - res) < 1e-9 and t["variant"] == var
                     and t["axis"] == axis and t["metric"] == metric]  # fmt: skip
            if not found:
                continue
            changes = []
            for c0, c1 in zip(ref["cycles"], r["cycles"], strict=True):
                d = c1[metric] - c0[metric]
                changes.append(abs(100 * d / c0[metric]) if relative else abs(d))
            dist = abs(found[0]["deviation"]) * (100 if relative else 1)
            lines += [
                "[[row]]",
                f"resolution_mm = {res:g}",
                f'variant = "{var}"',
                f'axis = "{axis}"',
                f'metric = "{metric}"',
                f'unit = "{"percent" if relative else "volume fraction"}"',
                f"change = {max(changes):.4g}",
                f"change_per_cycle = [{', '.join(f'{c:.4g}' for c in changes)}]",
                f"distance = {dist:.4g}",
                f"ok = {'true' if max(changes) <= dist / 3 else 'false'}",
                "",
            ]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
