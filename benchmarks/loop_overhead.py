"""What the time loop does beside the steps: the chunk's start and the strain sampler's F.

The built-in head at ``--head`` mm (HE, sagittal 36 rad/s half-sine of 15 ms, cap
"auto", float32), advanced into the pulse (``--at`` ms), then ``--rounds`` interleaved
rounds of, each timed by wall clock (median):

- ``run_steps``: one output interval of steps (``Solver.steps_per_output``), the work
  the loop's other costs are compared with;
- ``chunk start``: what ``_loop._bounded_end`` asks of a chunk's first state,
  ``Solver.stiffening`` and ``Solver.largest_ratio`` (one pass over the elements since
  the last answer is kept with its array; two before);
- ``deformation_gradient``: ``Solver.deformation_gradient``, which the strain sampler
  of measured-kinematics runs calls at every output (jitted; op by op before).

Run it with ``PYTHONPATH=<older checkout>/src`` for the code before a change, on the same
core in the same minutes (``taskset -c N``, single-threaded XLA flags), and compare the
ratios: benchmarks/NOTES.md, "What a chunk costs beside its steps".
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--head", type=float, default=6.0, help="resolution, mm")
    ap.add_argument("--at", type=float, default=8.0, help="state in the pulse, ms")
    ap.add_argument("--rounds", type=int, default=15)
    args = ap.parse_args(argv)

    import jax

    from convergence import cpu_model  # benchmarks/
    from headimpact.geometry import build_head
    from headimpact.loading import single_axis
    from headimpact.materials import head_variant, region_densities
    from headimpact.solver import Solver

    mats = head_variant("he")
    mesh = build_head(resolution_mm=args.head, densities=region_densities(mats)).mesh
    pulse = single_axis("sagittal", n_cycles=1, peak=36.0, duration=0.015, rest=0.2)
    s = Solver(mesh, mats, pulse, dtype="float32", wave_speed_cap="auto")
    state, _ = s.advance(s.init(), args.at * 1e-3)
    n, dt = s.steps_per_output, state.dt
    # one copy of the state per round (equal values, new arrays): the memo of the last
    # state asked cannot answer a round from the one before
    fresh = [state._replace(u=jax.numpy.array(state.u, copy=True)) for _ in range(args.rounds)]

    def timed(fn):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        return time.perf_counter() - t

    got = {"run_steps": [], "chunk start": [], "deformation_gradient": []}
    s.run_steps(state, n, dt), s.stiffening(state), s.deformation_gradient(state)  # compile
    for st in fresh:
        got["run_steps"].append(timed(lambda st=st: s.run_steps(st, n, dt).u))
        got["chunk start"].append(timed(lambda st=st: (s.stiffening(st), s.largest_ratio(st))))
        got["deformation_gradient"].append(timed(lambda st=st: s.deformation_gradient(st)))
    ms = {k: 1e3 * float(np.median(v)) for k, v in got.items()}
    print(json.dumps({"cpu_model": cpu_model(), "elements": s.n_elements, "steps": n,
                      "ms": {k: round(v, 3) for k, v in ms.items()}}, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
