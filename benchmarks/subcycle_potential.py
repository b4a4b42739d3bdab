"""What a multi-rate step could save: each element's own stable step along a run (issue 18 §4).

The solver steps every element at one step, ``dt_stable / √r_max``, where r_max is the
largest element stiffening ratio (``Solver.stiffening``). This script follows one run of a
``convergence.py`` mesh and, at a few times, gives each element its own step
τ_e = (h_e / c_e) / √r_e (its characteristic length over its dilatational speed, the cap
applied, divided by the root of its own stiffening ratio). From those it prints

- ``weighted``: the step min_e τ_e against the solver's rule (an element-weighted bound),
  both normalised to the undeformed mesh: how much longer one global step could be;
- ``levels <= k``: the ideal speed-up of a power-of-two multi-rate step (sub-cycling) with
  at most k + 1 levels, each element stepping at the longest level step ≤ its τ_e,
  counted in element evaluations (no interface or bookkeeping cost);
- the region that sets the step, and the share of elements on the finest level.

It runs no new physics: the run is the study's solver (``convergence.py``'s config), and
the per-element quantities are the solver's own. Usage::

    uv run python benchmarks/subcycle_potential.py --mesh resolved-anatomical-faired \\
        --res 6 --axis sagittal --times 5,10,15,20,30,45

One JSON file per run in ``benchmarks/subcycle/`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mesh", default="resolved-anatomical-faired", help="a convergence.py mesh")
    p.add_argument("--res", type=float, default=6.0, help="brain resolution, mm")
    p.add_argument("--axis", default="sagittal")
    p.add_argument("--variant", default="he")
    p.add_argument("--times", default="5,10,15,20,30,45", help="ms, comma-separated")
    p.add_argument("--beside", default="", help="what else ran on the machine")
    p.add_argument("--out", type=Path, default=HERE / "subcycle")
    return p.parse_args(argv)


def potential(tau: np.ndarray, levels=(1, 2, 3)) -> dict:
    """Ideal multi-rate speed-ups of per-element steps ``tau`` (any unit), by level count."""
    k = np.floor(np.log2(tau / tau.min()))
    out = {}
    for n in levels:
        evaluations = np.sum(2.0 ** -np.minimum(k, n)) / tau.size
        out[f"levels_le_{n}"] = float(1.0 / evaluations)
    out["finest_share"] = float(np.mean(k == 0))
    return out


def main(argv=None) -> int:
    import jax

    sys.path.insert(0, str(HERE))
    from convergence import _config, cpu_model
    from headimpact.precision import set_precision
    from headimpact.regions import REGION_NAME
    from headimpact.solver._step import element_state
    from headimpact.study.execute._solvers import make_solver
    from headimpact.study.plan import plan_study

    a = _parse(argv)
    set_precision("float32")
    config = _config(a.mesh, "c3d8r", a.res, a.variant, a.axis, True)
    scratch = Path("/tmp") / f"subcycle_{a.mesh}_{a.res:g}_{a.axis}"
    plan = plan_study(config, scratch, resume=False, threads="1", device="cpu")
    spec = plan.specs[0]
    solver = make_solver(plan.head.mesh, spec.materials, spec.case.kinematics, spec.solver)
    el = solver.model.element

    def ratios(arr, u):
        return el.stiffening(arr.element, arr.B, element_state(arr, u, u, 0.0)[1], arr.tension)

    ratios = jax.jit(ratios)
    h = np.asarray(solver.model.characteristic_length)
    c = np.asarray(solver.model.arrays.rho_c)[:, 1]
    tau0 = h / c
    region = np.asarray(solver.model.region)

    def name(i):
        return REGION_NAME.get(int(region[i]), "?")

    rows = [{"t_ms": 0.0, "r_max": 1.0, "weighted": 1.0, "sets_step": name(np.argmin(tau0)),
             **potential(tau0)}]  # fmt: skip
    state, t0 = solver.init(), time.time()
    for t_ms in (float(x) for x in a.times.split(",")):
        state, _ = solver.advance(state, t_ms * 1e-3)
        r = np.maximum(np.asarray(ratios(solver.arrays, state.u), float), 1.0)
        tau = tau0 / np.sqrt(r)
        row = {"t_ms": t_ms, "r_max": float(r.max()), "r_max_in": name(np.argmax(r)),
               "weighted": float(np.sqrt(r.max()) * tau.min() / tau0.min()),
               "sets_step": name(np.argmin(tau)), **potential(tau)}  # fmt: skip
        rows.append(row)
        print(json.dumps(row), flush=True)
    ids, n_by_id = np.unique(region, return_counts=True)
    counts = {REGION_NAME.get(int(g), "?"): int(n) for g, n in zip(ids, n_by_id, strict=True)}
    result = {
        "mesh": a.mesh, "resolution_mm": a.res, "axis": a.axis, "variant": a.variant,
        "elements": int(solver.n_elements), "elements_by_region": counts,
        "dt_stable_s": solver.dt_stable, "cap_m_s": solver.wave_speed_cap,
        "tau0_min_s": float(tau0.min()), "tau0_median_s": float(np.median(tau0)),
        "rows": rows, "cpu_model": cpu_model(), "beside": a.beside,
        "wall_s": round(time.time() - t0, 1),
        "command": "benchmarks/subcycle_potential.py " + " ".join(argv or sys.argv[1:]),
    }  # fmt: skip
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / f"{a.mesh}_{a.res:g}_{a.variant}_{a.axis}.json"
    path.write_text(json.dumps(result, indent=1) + "\n")
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
