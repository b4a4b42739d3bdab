"""How the sampling of the per-element maxima moves CMPS95, CMPSR95 and CSRDM (issue 17 §5).

CMPS and CMPSR are per-element maxima over a cycle. Taken over every step (our
default, ``solver.maxima_interval_ms = 0``) they see peaks that a solver's field
output every 0.1–5 ms (Abaqus) misses. One cycle per (variant, axis) gives every
sampling at once: an every-step run whose output interval is the finest frame
interval, with a hook that keeps the maxima over the frames of each coarser
interval (the frames of 1 and 5 ms are a subset of those of 0.1 ms). What the hook
computes is what ``maxima_interval_ms`` does inside a study
(``tests/test_solver_sampling.py`` checks the two agree).

    uv run python benchmarks/sampling.py --res 6 [--csf-rows 4] [--variants he,mullins]
    uv run python benchmarks/sampling.py --table

One JSON row per (mesh, mm, variant, axis) in ``benchmarks/sampling/``; rows already
there are skipped (a later session resumes).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from convergence import _config, cpu_model  # noqa: E402

ROWS = Path(__file__).parent / "sampling"
METRICS = ("cmps95", "csdm15", "cmpsr95", "csrdm40", "csrdm50")


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--res", type=float, default=6.0)
    p.add_argument("--csf-rows", type=int, default=0, help="0 voxels, N a resolved CSF layer")
    p.add_argument("--variants", default="he,mullins")
    p.add_argument("--axes", default="coronal,sagittal")
    p.add_argument("--intervals", default="0.1,1,5", help="frame intervals, ms (0 is always in)")
    p.add_argument("--rows", default=str(ROWS))
    p.add_argument("--scratch", default="/tmp/headimpact-sampling")
    p.add_argument("--beside", default="", help="what else ran on the machine")
    p.add_argument("--table", action="store_true", help="print the NOTES table of the rows")
    return p.parse_args(argv)


class Frames:
    """``on_output`` hook: per-element maxima of MPS and MPSR over the frames of each interval."""

    def __init__(self, solver, intervals_s):
        self.solver, self.intervals = solver, intervals_s
        self.cmps = {dt: None for dt in intervals_s}
        self.cmpsr = {dt: None for dt in intervals_s}

    def __call__(self, state):
        t = state.t()
        f = None
        for dt in self.intervals:
            if abs(t - round(t / dt) * dt) > 1e-3 * self.solver.output_interval:
                continue
            f = f or self.solver.strain_fields(state)
            for store, key in ((self.cmps, "mps"), (self.cmpsr, "mpsr")):
                store[dt] = f[key] if store[dt] is None else np.fmax(store[dt], f[key])
        return {}


def _metrics(cmps, cmpsr, brain, volume) -> dict:
    import headimpact.metrics as mt

    c, r, v = cmps[brain], cmpsr[brain], volume[brain]
    return {
        "cmps95": float(mt.cmps95(c, v)), "csdm15": float(mt.csdm(c, v, 0.15)),
        "cmpsr95": float(mt.cmpsr95(r, v)), "csrdm40": float(mt.csrdm(r, v, 40.0)),
        "csrdm50": float(mt.csrdm(r, v, 50.0)),
    }  # fmt: skip


def run_case(args, variant: str, axis: str, intervals_ms: list[float]) -> dict:
    """One 215 ms cycle of the built-in study's case, every-step maxima and each frame interval."""
    from headimpact.study.execute._solvers import make_solver
    from headimpact.study.plan import plan_study

    mesh = "resolved" if args.csf_rows else "voxels"
    config = _config(mesh, "c3d8r", args.res, variant, axis, cap=True)
    config["head"]["csf_layer_rows"] = args.csf_rows
    plan = plan_study(config, Path(args.scratch) / f"{mesh}_{args.res:g}_{variant}_{axis}",
                      resume=False, threads="one core", device="cpu")  # fmt: skip
    spec = plan.specs[0]
    finest = min(intervals_ms) * 1e-3
    options = dataclasses.replace(spec.solver, output_interval=finest)
    solver = make_solver(plan.head.mesh, spec.materials, spec.case.kinematics, options)
    frames = Frames(solver, [dt * 1e-3 for dt in intervals_ms])
    t0 = time.perf_counter()
    state = solver.reset_cycle(solver.init())
    state, hist = solver.advance(state, float(spec.case.kinematics.windows[0, 1]), on_output=frames)
    solve_s = time.perf_counter() - t0
    brain, volume = plan.head.mesh.brain_mask(), solver.element_volumes()
    every = solver.cycle_fields(state)
    out = {"0": _metrics(every["cmps"], every["cmpsr"], brain, volume)}
    for dt in intervals_ms:
        # the last state is a frame of every interval dividing the cycle (cycle_fields adds it)
        out[f"{dt:g}"] = _metrics(frames.cmps[dt * 1e-3], frames.cmpsr[dt * 1e-3], brain, volume)
    return {
        "mesh": mesh, "csf_rows": args.csf_rows, "resolution_mm": args.res, "variant": variant,
        "axis": axis, "wave_speed_cap": "auto", "output_interval_ms": min(intervals_ms),
        "by_interval_ms": out, "max_mpsr95_t": float(np.max(hist["mpsr95"])),
        "max_mps95_t": float(np.max(hist["mps95"])), "steps": int(state.step),
        "solve_s": solve_s, "elements": int(solver.n_elements), "cpu_model": cpu_model(),
        "beside": args.beside, "load_average": os.getloadavg()[0],
        "command": "uv run python benchmarks/sampling.py " + " ".join(sys.argv[1:]),
    }  # fmt: skip


def table(rows: list[dict]) -> str:
    """Markdown: each case's metrics by frame interval (0 = every step)."""
    lines = ["| mesh | mm | variant | axis | frames (ms) | CMPS95 | CSDM15 | CMPSR95 (1/s) | "
             "CSRDM40 | CSRDM50 | max MPSR95(t) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        for key, m in sorted(r["by_interval_ms"].items(), key=lambda kv: float(kv[0])):
            lines.append(
                f"| {r['mesh']} | {r['resolution_mm']:g} | {r['variant']} | {r['axis']} | "
                f"{'every step' if key == '0' else key} | {m['cmps95']:.4f} | {m['csdm15']:.3f} | "
                f"{m['cmpsr95']:.1f} | {m['csrdm40']:.3f} | {m['csrdm50']:.3f} | "
                f"{r['max_mpsr95_t']:.1f} |"
            )
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse(argv)
    rows = Path(args.rows)
    if args.table:
        print(table([json.loads(p.read_text()) for p in sorted(rows.glob("*.json"))]))
        return 0
    rows.mkdir(parents=True, exist_ok=True)
    intervals = [float(x) for x in args.intervals.split(",")]
    mesh = f"resolved{args.csf_rows}" if args.csf_rows else "voxels"
    for axis in args.axes.split(","):
        for variant in args.variants.split(","):
            path = rows / f"{mesh}_{args.res:g}_{variant}_{axis}.json"
            if path.exists():
                print(f"{path.name}: done, skipped")
                continue
            row = run_case(args, variant, axis, intervals)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(row, indent=1) + "\n")
            tmp.replace(path)
            print(f"{path.name}: {row['by_interval_ms']} ({row['solve_s']:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
