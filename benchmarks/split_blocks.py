"""The step of a resolved-CSF head with its cubes on the uniform path, against all per element.

Builds the built-in head at ``--res`` mm with the CSF layer resolved (``csf_rows``
rows), HE, cap "auto", float32, and times ``Solver.run_steps`` on the same state in
two solvers of one mesh: split into gradient blocks (the default, ``solver._blocks``)
and with every element on the per-element path (how such a mesh ran before). The
two alternate, ``--repeat`` times each; the best of each is kept, as CPU time of this
process (so that other work on the same core does not count) and as wall time.

    XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \\
        taskset -c 0 uv run python benchmarks/split_blocks.py --res 4 --beside "..."

Writes ``benchmarks/step_cost/split_<res>mm.json`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import headimpact.solver._model as model_module  # noqa: E402
from convergence import _commit, cpu_model  # noqa: E402
from headimpact.geometry import build_head  # noqa: E402
from headimpact.loading import single_axis  # noqa: E402
from headimpact.materials import head_variant, region_densities  # noqa: E402
from headimpact.solver import Solver  # noqa: E402

HERE = Path(__file__).resolve().parent


def _per_element(el, Bf, gid):
    return np.arange(len(gid)), 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--res", type=float, default=4.0, help="brain resolution, mm")
    p.add_argument("--rows", type=int, default=4, help="CSF layer rows")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--beside", default="unknown", help="what else ran on the machine")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    mats = head_variant("he")
    head = build_head(resolution_mm=a.res, densities=region_densities(mats), csf_rows=a.rows)
    seq = single_axis("coronal", 1)
    blocks = model_module._blocks
    solvers, states = {}, {}
    for mode in ("split", "per-element"):
        model_module._blocks = blocks if mode == "split" else _per_element
        s = Solver(head.mesh, mats, seq, dtype="float32", wave_speed_cap="auto")
        solvers[mode] = s
        # a strained state: 2 ms into the pulse (the same for both, to float32 rounding)
        states[mode], _ = s.advance(s.init(), 0.002)
    model_module._blocks = blocks
    best = {m: [np.inf, np.inf] for m in solvers}
    for m, s in solvers.items():  # compile
        jax.block_until_ready(s.run_steps(states[m], a.steps, s.dt).u)
    for _ in range(a.repeat):
        for m, s in solvers.items():
            w0, c0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(s.run_steps(states[m], a.steps, s.dt).u)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            best[m] = [min(best[m][0], wall / a.steps), min(best[m][1], cpu / a.steps)]
    n = solvers["split"].n_elements
    out = {
        "resolution_mm": a.res, "csf_rows": a.rows, "elements": n,
        "uniform_elements": solvers["split"].info()["uniform_elements"],
        "steps": a.steps, "repeat": a.repeat,
        "ms_per_step_wall": {m: 1e3 * b[0] for m, b in best.items()},
        "ms_per_step_cpu": {m: 1e3 * b[1] for m, b in best.items()},
        "ns_per_element_step_cpu": {m: 1e9 * b[1] / n for m, b in best.items()},
        "speedup_cpu": best["per-element"][1] / best["split"][1],
        "speedup_wall": best["per-element"][0] / best["split"][0],
        "cpu_model": cpu_model(), "commit": _commit(), "beside": a.beside,
    }  # fmt: skip
    path = Path(a.out) if a.out else HERE / "step_cost" / f"split_{a.res:g}mm.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
