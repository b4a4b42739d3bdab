"""Solver throughput: element-steps per second on the sphere phantom or the built-in head.

Prints one JSON object: element_steps_per_s, elements, nodes, steps, precision,
device, wall_s, dt, peak_memory_bytes (device memory where the backend reports
it, else the process's peak resident set).

    uv run python benchmarks/throughput.py --resolution 3.5 --precision float32 --steps 500
    uv run python benchmarks/throughput.py --head 6 --variant mullins --element c3d8r

``--head MM`` times the built-in head at MM mm (its deformable elements; the rigid
skull costs nothing). The time is that of the solver's compiled chunk of
``--steps`` steps (``Solver.run_chunk``), best of ``--repeat``, after one warm-up.

``--per-core`` re-launches the script as one single-threaded process per core of its
affinity (``taskset -c K``, ``XLA_FLAGS`` of one thread), all at the same time (as a
``--jobs`` study runs them), and prints one JSON object: each core's rate, their mean and
sum, and the CPU model:

    uv run python benchmarks/throughput.py --head 6 --per-core
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resolution", type=float, default=None, help="voxel size in mm")
    p.add_argument("--elements", type=int, default=50_000, help="approximate element count")
    p.add_argument("--precision", choices=("float32", "float64"), default="float32")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--device", choices=("cpu", "gpu", "default"), default="default")
    p.add_argument("--variant", default="he", help="material variant (he, mullins, lvhe)")
    p.add_argument("--repeat", type=int, default=3, help="timed repetitions (best is reported)")
    p.add_argument("--head", type=float, default=None, metavar="MM",
                   help="time the built-in head at MM mm instead of the phantom")  # fmt: skip
    p.add_argument("--element", default=None, help="element formulation (default: the solver's)")
    p.add_argument("--per-core", action="store_true",
                   help="one single-threaded run per core, side by side")  # fmt: skip
    return p.parse_args(argv)


#: XLA:CPU of one thread (the children of ``--per-core``).
ONE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def per_core(argv) -> int:
    """Run this script once per core at the same time, one thread each; print their rates.

    ``argv`` are the script's arguments (``--per-core`` is dropped from the children's).
    Each child is pinned with ``taskset -c K`` and runs single-threaded; their JSON
    objects are kept under ``runs``. Element-steps/s per core, mean and sum.
    """
    import os
    import subprocess
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from convergence import cpu_model

    child = [a for a in argv if not (a.startswith("--pe") and "--per-core".startswith(a))]
    if hasattr(os, "sched_getaffinity"):
        cores = sorted(os.sched_getaffinity(0))
    else:
        cores = list(range(os.cpu_count() or 1))
    flags = f"{os.environ.get('XLA_FLAGS', '')} {ONE_THREAD_XLA}".strip()
    env = {**os.environ, "XLA_FLAGS": flags}
    cmd = [sys.executable, str(Path(__file__).resolve()), *child]
    procs = [subprocess.Popen(["taskset", "-c", str(k), *cmd], stdout=subprocess.PIPE, text=True,
                              env=env) for k in cores]  # fmt: skip
    runs = []
    for k, proc in zip(cores, procs, strict=True):
        text, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"the run on core {k} failed (exit {proc.returncode})")
        runs.append({"core": k, **json.loads(text.strip().splitlines()[-1])})
    rates = [r["element_steps_per_s"] for r in runs]
    result = {
        "per_core": {str(r["core"]): r["element_steps_per_s"] for r in runs},
        "per_core_ns_per_element_step": {
            str(r["core"]): 1e9 / r["element_steps_per_s"] for r in runs
        },  # fmt: skip
        "mean_element_steps_per_s": sum(rates) / len(rates),
        "sum_element_steps_per_s": sum(rates),
        "cores": cores,
        "cpu_model": cpu_model(),
        "xla_flags": flags,
        "runs": runs,
    }
    json.dump(result, sys.stdout)
    print()
    return 0


def main(argv=None) -> int:
    args = _parse(argv)
    if args.per_core:
        return per_core(sys.argv[1:] if argv is None else list(argv))
    if args.device != "default":
        import os

        os.environ.setdefault("JAX_PLATFORMS", args.device.replace("gpu", "cuda"))
    import jax
    import numpy as np

    from headimpact.geometry import build_head, sphere_phantom
    from headimpact.materials import head_variant, region_densities
    from headimpact.precision import set_precision
    from headimpact.solver import Solver

    set_precision(args.precision)
    radius = 0.075
    if args.head is not None:
        h = args.head * 1e-3
    elif args.resolution is None:
        # total (brain + CSF + skull) ≈ 4/3 π (r/h)³ voxels; deformable ≈ 87 % of them
        h = radius * (4.0 / 3.0 * math.pi / (args.elements / 0.87)) ** (1.0 / 3.0)
    else:
        h = args.resolution * 1e-3
    t0 = time.perf_counter()
    materials = head_variant(args.variant)
    if args.head is not None:
        mesh = build_head(resolution_mm=args.head, densities=region_densities(materials)).mesh
    else:
        mesh = sphere_phantom(h, radius)
    kw = {} if args.element is None else {"element": args.element}
    solver = Solver(mesh, materials, None, dtype=args.precision, **kw)
    # free vibration from a smooth 0.1 mm field on the deformable nodes only: the rigid
    # skull's nodes are held at zero, so a displacement there would be undone in one step
    # (a 16 m/s kick at the skull that sheared the CSF until the fixed step was unstable:
    # the head went non-finite between 1000 and 3000 steps)
    u0 = 1e-4 * np.sin(mesh.nodes / radius * 3.0)
    u0[np.asarray(mesh.skull_nodes, dtype=bool)] = 0.0
    state = solver.init(u0=u0)
    setup = time.perf_counter() - t0
    n, dt = args.steps, solver.dt
    state, rec = solver.run_chunk(state, n, dt)  # compile + warm up
    jax.block_until_ready(state)
    best = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        state, rec = solver.run_chunk(state, n, dt)
        jax.block_until_ready(state)
        best = min(best, time.perf_counter() - t0)
    dev = jax.devices()[0]
    mem = None
    try:
        mem = dev.memory_stats().get("peak_bytes_in_use")
    except Exception:  # noqa: BLE001 - CPU backends have no memory stats
        mem = None
    if mem is None:
        mem = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    out = {
        "element_steps_per_s": solver.n_elements * args.steps / best,
        "ms_per_step": 1e3 * best / args.steps,
        "elements": solver.n_elements,
        "mesh": f"built-in head {args.head:g} mm" if args.head is not None else "sphere phantom",
        "element": solver.info()["element"],
        "elements_total": mesh.n_elements,
        "nodes": mesh.n_nodes,
        "steps": args.steps,
        "precision": args.precision,
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}",
        "wall_s": best,
        "setup_s": setup,
        "dt": solver.dt,
        "voxel_mm": h * 1e3,
        "variant": args.variant,
        "peak_memory_bytes": int(mem),
        "finite": bool(np.isfinite(float(rec["kinetic"]))),
    }
    json.dump(out, sys.stdout)
    print()
    if not out["finite"]:
        print("throughput: the run went non-finite; its rate is not a valid measurement",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
