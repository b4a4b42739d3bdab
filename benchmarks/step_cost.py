"""Cost budget of one explicit step: ns per element-step, part by part, measured and predicted.

One case (the built-in head at 6 mm, HE or Mullins, or the 65 k-element sphere phantom of
``benchmarks/throughput.py``'s default ``--elements 50000``) on the Solver's own arrays
(``solver.arrays``, ``solver.physics``, ``solver.model.groups``), float32. Rows 1–7 are
jitted ``fori_loop``s of ``--steps`` steps built from the package's kernel functions,
each switching on one more part of the step (cumulative); row 8 is the production
chunk, ``Solver.run_chunk`` (row 8s: ``Solver.run_steps``, the same steps without the
chunk's closing record):

1. material forces: corner gather of u → element-mean H → F → each group's first
   Piola–Kirchhoff stress → corner forces V P B → node-centric assembly, and a leapfrog
   update of the free dofs ``v ← free (v − Δt f/m)``, ``u ← u + Δt v``
2. + the C3D8R hourglass modes and forces
3. + bulk viscosity (corner velocities → L, the bulk-viscous stress)
4. + the running maxima of the log strain (CMPS)
5. + the running maxima of the strain rate (CMPSR)
6. + the energy sums (bulk-viscous dissipation, internal and external work)
7. + the material state update (the new state carried)
8. the production chunk: adds the frame forces (rotating skull, Coriolis), the driven
   dofs and the record at the end of the chunk

Each row: one warm-up, then the best of ``--repeat``; ns per element-step = wall /
(steps × deformable elements). Beside it: the minimal reference step
(``../shared/bench/minimal_hex_kernel.py``, N = 23 for the head, 40 for the phantom) run
just before and after the rows, and a prediction from the flops and bytes each part adds
(:data:`PARTS`, :data:`STRESS`, :data:`STATE`, counted from the code) at this core's
measured peak rate, special-function costs and bandwidth (``max(flops/peak + Σ special,
bytes/bandwidth)`` per part), all taken as CPU time of this process so that other work on
the same core does not count; rows and the minimal step are timed both ways (wall, as
asked, and CPU). XLA's own count of each row's compiled step (one loop iteration) is
printed beside the hand counts.

    XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \\
        taskset -c 0 uv run python benchmarks/step_cost.py --case head6-he --beside "..."

Writes ``benchmarks/step_cost/<case>.json`` (or ``--out``) and prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from convergence import _commit, cpu_model  # noqa: E402

HERE = Path(__file__).resolve().parent
MINIMAL = HERE.parent.parent / "shared" / "bench" / "minimal_hex_kernel.py"
#: case → (mesh, head resolution mm or phantom element target, variant, minimal-step N)
CASES = {
    "head6-he": ("head", 6.0, "he", 23),
    "head6-mullins": ("head", 6.0, "mullins", 23),
    "phantom65k-he": ("phantom", 50_000, "he", 40),
}
ROWS = {
    1: "material forces + leapfrog",
    2: "+ hourglass",
    3: "+ bulk viscosity",
    4: "+ strain maxima",
    5: "+ strain-rate maxima",
    6: "+ energies",
    7: "+ material state update",
    8: "production chunk (run_chunk)",
    "8s": "production steps (run_steps)",
}

# -- the work of each part, counted from the code (float32, one step) ------------------
# flops: add, sub, mul, max, compare, select = 1, a multiply-add = 2 (a matrix product of
# k terms per output = 2k); special functions are counted apart ({name: count}) at their
# measured cost in ns (:func:`special_ns`).
# bytes: what each XLA fusion reads from and writes to memory, 4 B per float or index
# (gathered values counted once). Per element ("el_") and per node ("node_"); a node
# quantity is converted with n_nodes / n_elements.
#
# 1  gather u: conn 32 + u 96 + cu 96 B; H = Bᵀc: 72 MAC (144), cu 96 + H 36 B; F = I + H
#    (3); the material (STRESS) reads H 36, writes P 36 B; Pᵀ copy 72 B; V B Pᵀ: 72 MAC
#    (144) + 24 × V, 36 + 96 B; the assembly reads the 96 B of corner forces.
#    Node: assembly 21 adds, incidence 32 + f 12 B; leapfrog 15 + 3 div, f, m, free, u,
#    v 52 + u, v 24 B.
# 2  [B γ]ᵀc: +96 MAC (192), +48 B (q); [B γ][V Pᵀ; k q]: +96 MAC (192), V moves onto P
#    (−15), k q (12); the concatenation 176 B, the wider products +48, no Pᵀ copy (−72).
# 3  gather v 224 B; Ḟ = Bᵀc 144 flops, 132 B; cof F 32; F_mid and cof 50; L 54 + 1 div;
#    tr L 2; σ_bv 9 (ρ c L_e 12 B); σ_bv cof 9 (+36 B written); P + P_mean 9 (+36 B read);
#    the L fusion reads H and Ḟ (72 B).
# 4  log_strain_max: sym(H + HᵀH..) 42, sym_max_eig 59 + 2 sqrt + 1 div, ½ log1p, max;
#    cmps read + write 8 B, H 36 B.
# 5  strain_rate_max: sym L 6, sym_max_eig 59 + 2 sqrt + 1 div, max; L written and read
#    72 B, cmpsr 8 B.
# 6  p_bv = V σ_bv J tr L and its sum 4, 12 B. Node: v_mid 6, f·v_mid 6, the reaction of
#    the fixed dofs and its work 24; v, v', f, m, free re-read 52 B.
# 7  the materials' state updates (STATE).
# 8  node: r = X + u, the Euler, centrifugal and Coriolis terms, the Cayley solve, the
#    driven dofs and their work ≈ 100 flops + 6 div, X, driven and temporaries ≈ 74 B;
#    the chunk's closing step and record ≈ 2 steps spread over the chunk.
PARTS = {
    1: {"el_flops": 315, "el_bytes": 728, "node_flops": 36, "node_special": {"div": 3},
        "node_bytes": 120},
    2: {"el_flops": 381, "el_bytes": 200},
    3: {"el_flops": 309, "el_special": {"div": 1}, "el_bytes": 512},
    4: {"el_flops": 103, "el_special": {"sqrt": 2, "div": 1, "log1p": 1}, "el_bytes": 44},
    5: {"el_flops": 66, "el_special": {"sqrt": 2, "div": 1}, "el_bytes": 80},
    6: {"el_flops": 4, "el_bytes": 12, "node_flops": 36, "node_bytes": 52},
    7: {},
    8: {"node_flops": 100, "node_special": {"div": 6}, "node_bytes": 74},
}  # fmt: skip
#: The chunk's closing step and record, in steps of row 7 (spread over the chunk).
RECORD_STEPS = 2.0
# Material stress per point (row 1): flops, special functions, state bytes read.
#   NeoHooke: cof F 27, J 5, F⁻ᵀ 9 div, tr C 17, J^(-2/3), P_iso 29, P_vol 12, sum 9.
#   LinearElastic (SVK): FᵀF 45, E 12, S 19, F S 45; no special function.
#   OgdenRoxburgh (on NeoHooke): + W_dev 3, the softening 7 + 2 div + erf, η P_dev 9;
#   reads W_max.
#   Viscoelastic (one Prony term on NeoHooke): the NeoHooke part, X = J^(2/3) sym(F⁻¹
#   P_iso) 72, Δt/τ, exp, the φ1 series 31 + div + expm1, h 54, F̄ 9, F̄ H F̄ᵀ 90, dev 10,
#   τ_v F⁻ᵀ 45, J^(-1/3), J^(2/3); reads h and x (72 B).
STRESS = {
    "NeoHooke": (99, {"div": 9, "pow": 1}, 0),
    "LinearElastic": (123, {}, 0),
    "OgdenRoxburgh": (118, {"div": 11, "pow": 1, "erf": 1}, 4),
    "Viscoelastic": (423, {"div": 11, "pow": 3, "exp": 1, "expm1": 2}, 72),
}
# What carrying the new state adds (row 7), per point: flops, special, bytes.
#   OgdenRoxburgh: φ 5 + 2 div + expm1; writes W_max, η, φ (12 B).
#   Viscoelastic: the rest of C 30, C̄ 10, q_old, q_new 36, the power 36, Δψ 36, the sum
#   2; reads C̄, D (40 B), writes h, x, C̄, D (112 B).
STATE = {
    "NeoHooke": (0, {}, 0),
    "LinearElastic": (0, {}, 0),
    "OgdenRoxburgh": (5, {"div": 2, "expm1": 1}, 12),
    "Viscoelastic": (150, {}, 152),
}
SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", choices=tuple(CASES), default="head6-he")
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeat", type=int, default=3, help="timed repetitions (best is kept)")
    p.add_argument(
        "--out", default=None, help="JSON path (default benchmarks/step_cost/<case>.json)"
    )
    p.add_argument("--beside", default="unknown", help="what else ran on the machine")
    p.add_argument("--minimal", default=str(MINIMAL), help="the minimal reference step script")
    return p.parse_args(argv)


# -- this core's rates (CPU time of this process: other processes sharing the core do not count)
CHAINS = 8
#: Special functions of the counts, each applied to a multiply-add: z = a y + b.
SPECIAL = ("div", "sqrt", "pow", "log1p", "exp", "expm1", "erf")


def _special(name: str, z):
    import jax.numpy as jnp
    from jax.scipy.special import erf

    return {
        "div": lambda: 0.25 / z,
        "sqrt": lambda: jnp.sqrt(z),
        "pow": lambda: z ** (-2.0 / 3.0),
        "log1p": lambda: jnp.log1p(z),
        "exp": lambda: jnp.exp(z - 0.5),
        "expm1": lambda: jnp.expm1(z - 0.5),
        "erf": lambda: erf(z),
    }[name]()


def _chain_seconds(op, depth: int, iters: int, options: dict, n: int = 2048) -> float:
    """Best CPU s of ``iters`` passes of CHAINS independent ``depth``-op chains on n floats."""
    import jax
    import jax.numpy as jnp

    def run(x, a, b, iters):
        def body(_, x):
            ys = [x * (a + 1e-3 * c) + b for c in range(CHAINS)]
            for _ in range(depth):
                ys = [op(y, a, b) for y in ys]
            return sum(ys) * (1.0 / CHAINS)

        return jax.lax.fori_loop(0, iters, body, x)

    fn = jax.jit(run, compiler_options=options)
    args = (jnp.full(n, 0.5, jnp.float32), jnp.float32(0.5), jnp.float32(0.25), np.int32(iters))
    return _best(lambda: fn(*args), 3)["cpu_s"]


def peak_flops() -> float:
    """float32 flops/s of multiply-add chains on an array in L1, one core.

    Compiled without fast math: with LLVM's reassociation the chains of ``a y + b``
    collapse (an apparent 100 Gflop/s), so a multiply and an add are two operations here.
    """
    depth, iters, n = 32, 2000, 2048
    t = _chain_seconds(lambda y, a, b: y * a + b, depth, iters, {}, n)
    return n * iters * (CHAINS * 2 * (depth + 1) + CHAINS) / t


def special_ns(peak: float) -> dict[str, float]:
    """ns per value of each special function (the step's compile options), one core."""
    from headimpact.solver._solver import compiler_options

    depth, iters, n, out = 8, 300, 2048, {}
    for name in SPECIAL:
        op = lambda y, a, b, name=name: _special(name, y * a + b)  # noqa: E731
        t = _chain_seconds(op, depth, iters, compiler_options(), n)
        out[name] = max(1e9 * (t / (n * iters * CHAINS * depth) - 2.0 / peak), 0.0)
    return out


def bandwidth(n: int, iters: int) -> float:
    """Bytes/s (read + write) of ``x ← a x + b`` over n float32 (8n B a pass), one core."""
    import jax
    import jax.numpy as jnp

    from headimpact.solver._solver import compiler_options

    def run(x, a, b, iters):
        return jax.lax.fori_loop(0, iters, lambda _, x: x * a + b, x)

    fn = jax.jit(run, compiler_options=compiler_options())
    args = (jnp.ones(n, jnp.float32), jnp.float32(0.5), jnp.float32(0.5), np.int32(iters))
    return 8.0 * n * iters / _best(lambda: fn(*args), 3)["cpu_s"]


def machine() -> dict:
    """Peak flops/s, special-function ns, DRAM (2 × 128 MB) and L3 (2 × 1 MB) bandwidth B/s."""
    peak = peak_flops()
    return {
        "peak_flops": peak,
        "special_ns": special_ns(peak),
        "bandwidth": bandwidth(1 << 25, 6),
        "bandwidth_l3": bandwidth(1 << 18, 400),
    }


# -- the timing ------------------------------------------------------------------------
def _best(call, repeat: int) -> dict:
    """Best wall and CPU s of ``repeat`` calls after one warm-up (its s), the last output."""
    import jax

    t0 = time.perf_counter()
    out = jax.block_until_ready(call())
    best = {"wall_s": math.inf, "cpu_s": math.inf, "warmup_s": time.perf_counter() - t0}
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        out = jax.block_until_ready(call())
        best["cpu_s"] = min(best["cpu_s"], time.process_time() - c)
        best["wall_s"] = min(best["wall_s"], time.perf_counter() - w)
    return {**best, "out": out}


#: Runs the minimal step unchanged, its clock read as wall and CPU time of this process.
_MINIMAL_WRAPPER = """
import json, runpy, sys, time
script, calls, wall = sys.argv[1], [], time.perf_counter
def clock():
    t = (wall(), time.process_time())
    if sys._getframe(1).f_code.co_filename == script:
        calls.append(t)
    return t[0]
time.perf_counter = clock
sys.argv = sys.argv[1:]
runpy.run_path(script, run_name="__main__")
spans = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(calls[0::2], calls[1::2])]
print(json.dumps({"wall_s": min(s[0] for s in spans), "cpu_s": min(s[1] for s in spans)}))
"""


def minimal_step(script: str, n: int, steps: int) -> dict:
    """The minimal reference step on an n³ block (a subprocess, this environment), ns/el-step."""
    res = subprocess.run([sys.executable, "-c", _MINIMAL_WRAPPER, script, str(n), str(steps)],
                         capture_output=True, text=True, check=True, env=os.environ)  # fmt: skip
    own, clocks = (json.loads(line) for line in res.stdout.strip().splitlines()[-2:])
    per = 1e9 / (own["elements"] * steps)
    return {**own, "ns_per_element_step": 1e9 / own["element_steps_per_s"],
            "cpu_ns_per_element_step": per * clocks["cpu_s"], "wall_s": clocks["wall_s"],
            "cpu_s": clocks["cpu_s"]}  # fmt: skip


def build(case: str):
    """The Solver of a case (float32, as benchmarks/throughput.py builds it) and its u0."""
    from headimpact.geometry import build_head, sphere_phantom
    from headimpact.materials import head_variant, region_densities
    from headimpact.precision import set_precision
    from headimpact.solver import Solver

    kind, size, variant, _ = CASES[case]
    set_precision("float32")
    radius = 0.075
    materials = head_variant(variant)
    if kind == "head":
        mesh = build_head(resolution_mm=size, densities=region_densities(materials)).mesh
    else:  # throughput.py --elements: total ≈ 4/3 π (r/h)³ voxels, deformable ≈ 87 %
        h = radius * (4.0 / 3.0 * math.pi / (size / 0.87)) ** (1.0 / 3.0)
        mesh = sphere_phantom(h, radius)
    solver = Solver(mesh, materials, None, dtype="float32")
    if solver.element.name != "c3d8r":
        raise SystemExit(f"rows 1-7 are written for c3d8r, the solver has {solver.element.name}")
    return solver, 1e-4 * np.sin(mesh.nodes / radius * 3.0)


# -- rows 1–7: the step, one part at a time ----------------------------------------------
def _element_part(level: int, ph, arr, cu, cv, mat, dt):
    """Corner forces (8, 3, n) N of the first ``level`` parts, new states, H, L, p_bv (n,) W."""
    import jax

    from headimpact.solver import _kernel as k
    from headimpact.solver._step import _group_stress, _kinematics, _point_F

    el = ph.element
    if level >= 2:
        _, H, q = el.gradients(arr.element, arr.B, cu)
    else:
        H, q = k.gradient(cu, arr.B), None
    if level < 3:
        P, new = _group_stress(ph, _point_F(H), mat, dt)
        P = jax.lax.optimization_barrier(P)  # as the production step: P materialised once
        if level == 1:
            return k.stress_forces(P, arr.volume, arr.B), new, H, None, None
        return el.forces(arr.element, arr.B, arr.volume, cu, P, 0.0, q), new, H, None, None
    H, _, cof, J, L = _kinematics(arr, H, cv, dt)
    P, new = _group_stress(ph, _point_F(H), mat, dt)
    trL = L[0, 0] + L[1, 1] + L[2, 2]
    length = k.bulk_viscous_length(cof, J, arr.metric)
    sbv = k.bulk_viscous_stress(trL, arr.rho_c, length, *ph.bulk_viscosity)
    P, P_mean = jax.lax.optimization_barrier((P, sbv * cof))
    fc = el.forces(arr.element, arr.B, arr.volume, cu, P, P_mean, q)
    return fc, new, H, L, arr.volume * sbv * J * trL


def _work(arr, e, f, v0, v1, p_bv, dt):
    """The energy sums (4,) J: bulk-viscous, external (fixed dofs' reactions), internal, |ext|."""
    import jax.numpy as jnp

    vm = 0.5 * (v0 + v1)
    reaction = (1.0 - arr.free) * (arr.mass * (v1 - v0) + dt * f)
    dw = jnp.sum(reaction * vm)
    return e + jnp.stack([dt * jnp.sum(p_bv), dw, dt * jnp.sum(f * vm), jnp.abs(dw)])


def row_step(level: int, ph, arr, c, dt):
    """One step of row ``level`` (1–7) on the carry (u, v, material, cmps, cmpsr, energies)."""
    import jax.numpy as jnp

    from headimpact.solver import _kernel as k

    u, v, mat, cmps, cmpsr, e = c
    cu = k.corners(u, arr.conn)
    cv = k.corners(v, arr.conn) if level >= 3 else None
    fc, new, H, L, p_bv = _element_part(level, ph, arr, cu, cv, mat, dt)
    f = k.assemble(fc, arr.incidence)
    v1 = arr.free * (v - dt * f / arr.mass)
    if level >= 4:
        cmps = jnp.maximum(cmps, k.log_strain_max(H))
    if level >= 5:
        cmpsr = jnp.maximum(cmpsr, k.strain_rate_max(L))
    if level >= 6:
        e = _work(arr, e, f, v, v1, p_bv, dt)
    if level >= 7:
        mat = new
    return u + dt * v1, v1, mat, cmps, cmpsr, e


def _compiled_row(level: int, solver, carry, n: int, dt):
    """Row ``level``'s loop compiled ahead of time (this jit's options): (callable, s, XLA cost)."""
    import jax

    from headimpact.solver._solver import compiler_options

    ph = solver.physics

    def run(arr, c, n, dt):
        return jax.lax.fori_loop(0, n, lambda _, c: row_step(level, ph, arr, c, dt), c)

    t0 = time.perf_counter()
    args = (solver.arrays, carry, np.int32(n), solver.dtype.type(dt))
    exe = jax.jit(run, compiler_options=compiler_options()).lower(*args).compile()
    return (lambda: exe(*args)), time.perf_counter() - t0, _cost(exe)


def _cost(exe) -> dict:
    """XLA's flops, transcendentals and bytes of a compiled loop (its body counted once)."""
    ca = exe.cost_analysis()
    ca = ca[0] if isinstance(ca, list | tuple) else ca
    return {key: float(ca.get(key, float("nan"))) for key in ("flops", "transcendentals",
                                                               "bytes accessed")}  # fmt: skip


def _as_carry(state, energies=None):
    import jax.numpy as jnp

    e = jnp.zeros(4, state.u.dtype) if energies is None else energies
    return (state.u, state.v, state.material, state.cmps, state.cmpsr, e)


def _production(solver, state, n: int, dt):
    """Rows 8 (run_chunk) and 8s (run_steps): {row: (callable, compile s, XLA cost)}."""
    dtt = solver.dtype.type(dt)
    t0 = time.perf_counter()
    exe = solver._steps.lower(solver.arrays, state, np.int32(n), dtt).compile()
    compile_s = time.perf_counter() - t0
    args = (solver.arrays, state, np.int32(n), dtt)
    return {
        8: (lambda: solver.run_chunk(state, n, dt)[0], None, None),
        "8s": (lambda: exe(*args), compile_s, _cost(exe)),
    }


def _production_carry(state):
    import jax.numpy as jnp

    e = jnp.stack([state.e_bulk_viscous, state.w_external, state.w_internal,
                   state.w_external_abs])  # fmt: skip
    return _as_carry(state, e)


# -- checks: does each row compute what it says? ---------------------------------------------
def checks(row, c0, c, prev) -> dict:
    """u finite and moving; the maxima, energies and state that the row adds are live.

    ``du_prev``: max |u − u of the previous row| / max |u − u0| (0 where the added part
    does not feed back into the motion: rows 4–6, and 8 against 7 up to rounding).
    """
    import jax

    u0, u = np.asarray(c0[0]), np.asarray(c[0])
    out = {
        "u_finite": bool(np.isfinite(u).all()),
        "u_change": float(np.abs(u - u0).max() / np.abs(u0).max()),
    }
    if prev is not None:
        out["du_prev"] = float(np.abs(u - np.asarray(prev[0])).max() / np.abs(u - u0).max())
    level = 7 if isinstance(row, str) or row > 7 else row
    if level >= 4:
        out["cmps_max"] = float(np.max(c[3]))
    if level >= 5:
        out["cmpsr_max"] = float(np.max(c[4]))
    if level >= 6:
        out["energies_J"] = dict(zip(("bulk_viscous", "external", "internal", "external_abs"),
                                     (float(x) for x in c[5]), strict=True))  # fmt: skip
    if level >= 7:
        moved = jax.tree_util.tree_map(lambda a, b: float(np.abs(np.asarray(a - b)).max()),
                                       c[2], c0[2])  # fmt: skip
        out["state_change"] = max(jax.tree_util.tree_leaves(moved), default=0.0)
    return out


# -- the prediction ----------------------------------------------------------------------------
def _part_work(part: dict, ratio: float) -> tuple[float, dict, float]:
    """(flops, {special: count}, bytes) per element of a PARTS entry; nodes × ``ratio``."""
    special = {k: float(v) for k, v in part.get("el_special", {}).items()}
    for k, v in part.get("node_special", {}).items():
        special[k] = special.get(k, 0.0) + ratio * v
    flops = part.get("el_flops", 0) + ratio * part.get("node_flops", 0)
    return flops, special, part.get("el_bytes", 0) + ratio * part.get("node_bytes", 0)


def _material_work(solver, table: dict) -> tuple[float, dict, float]:
    """Group-weighted (flops, {special: count}, bytes) per element of STRESS or STATE."""
    flops, special, byts = 0.0, {}, 0.0
    for g in solver.model.groups:
        name = type(g.material).__name__
        if name not in table:
            raise SystemExit(f"no flop count for material {name}: add it to STRESS and STATE")
        f, sp, b = table[name]
        share = (g.stop - g.start) / solver.n_elements
        flops, byts = flops + share * f, byts + share * b
        for k, v in sp.items():
            special[k] = special.get(k, 0.0) + share * v
    return flops, special, byts


def predict(solver, rates: dict, steps: int) -> dict:
    """Per row: the flops, special functions and bytes per element its part adds, the part's
    ns = max(flops/peak + Σ special ns, bytes/bandwidth) and the cumulative ns."""
    ratio = solver.mesh.n_nodes / solver.n_elements
    out, total, record = {}, 0.0, 0.0
    for row, part in PARTS.items():
        flops, special, byts = _part_work(part, ratio)
        if row in (1, 7):
            f, sp, b = _material_work(solver, STRESS if row == 1 else STATE)
            flops, byts = flops + f, byts + b
            for k, v in sp.items():
                special[k] = special.get(k, 0.0) + v
        compute = 1e9 * flops / rates["peak_flops"]
        compute += sum(n * rates["special_ns"][k] for k, n in special.items())
        ns = max(compute, 1e9 * byts / rates["bandwidth"])
        if row == 8:  # the chunk's closing step and record, spread over its steps
            record = RECORD_STEPS / steps * total
            ns += record
        total += ns
        out[row] = {"flops_el": flops, "special_el": special, "bytes_el": byts,
                    "compute_ns": compute, "part_ns": ns, "ns": total}  # fmt: skip
    out["8s"] = {**out[8], "part_ns": out[8]["part_ns"] - record, "ns": out[8]["ns"] - record}
    return out


# -- the run -------------------------------------------------------------------------------------
def _record(row, solver, steps: int, timing: dict, compile_s, cost, check) -> dict:
    per = 1e9 / (steps * solver.n_elements)
    xla = None if cost is None else {f"{k}_el": v / solver.n_elements for k, v in cost.items()}
    return {
        "row": str(row), "name": ROWS[row], "ns": per * timing["wall_s"],
        "cpu_ns": per * timing["cpu_s"], "wall_s": timing["wall_s"], "cpu_s": timing["cpu_s"],
        "warmup_s": timing["warmup_s"], "compile_s": compile_s, "xla_per_step": xla,
        "checks": check,
    }  # fmt: skip


def measure_rows(solver, state, steps: int, repeat: int) -> dict:
    """Rows 1–7, 8 and 8s from the same initial state: {row: record}."""
    c0, out, prev = _as_carry(state), {}, None
    for level in range(1, 8):
        call, compile_s, cost = _compiled_row(level, solver, c0, steps, solver.dt)
        t = _best(call, repeat)
        c = t.pop("out")
        out[level] = _record(level, solver, steps, t, compile_s, cost, checks(level, c0, c, prev))
        print(
            f"row {level}: {out[level]['cpu_ns']:.1f} CPU ns/el-step", file=sys.stderr, flush=True
        )
        prev = c
    for row, (call, compile_s, cost) in _production(solver, state, steps, solver.dt).items():
        t = _best(call, repeat)
        c = _production_carry(t.pop("out"))
        out[row] = _record(row, solver, steps, t, compile_s, cost, checks(row, c0, c, prev))
        print(f"row {row}: {out[row]['cpu_ns']:.1f} CPU ns/el-step", file=sys.stderr, flush=True)
    return out


def _fmt_special(special: dict) -> str:
    return " ".join(f"{v:.2g} {k}" for k, v in special.items() if v) or "–"


def table(res: dict) -> str:
    """The markdown tables of a result: the rows, then each part's counts and increments."""
    m = res["minimal"]
    ref = {k: 0.5 * (m["before"][k] + m["after"][k])
           for k in ("ns_per_element_step", "cpu_ns_per_element_step")}  # fmt: skip
    lines = [
        f"### {res['case']}: {res['elements']} elements, {res['nodes']} nodes, {res['cpu_model']}",
        f"minimal step (wall / CPU ns per el-step): before {m['before']['ns_per_element_step']:.1f}"
        f" / {m['before']['cpu_ns_per_element_step']:.1f}, after "
        f"{m['after']['ns_per_element_step']:.1f} / {m['after']['cpu_ns_per_element_step']:.1f}",
        "",
        "| row | predicted ns/el-step | measured ns/el-step | × minimal step | measured CPU "
        "ns/el-step | × minimal step (CPU) |",
        "|---|---|---|---|---|---|",
    ]
    for key, r in res["rows"].items():
        p = res["predicted"][key]["ns"]
        lines.append(f"| {key} {r['name']} | {p:.1f} | {r['ns']:.1f} | "
                     f"{r['ns'] / ref['ns_per_element_step']:.2f} | {r['cpu_ns']:.1f} | "
                     f"{r['cpu_ns'] / ref['cpu_ns_per_element_step']:.2f} |")  # fmt: skip
    return "\n".join(lines + ["", _parts_table(res)])


def _parts_table(res: dict) -> str:
    """Per part: the counts (code and XLA's compiled step), predicted and measured Δ CPU ns."""
    lines = ["| part | flops/el | XLA flops/el | special/el | XLA transc./el | bytes/el | "
             "XLA bytes/el | predicted Δns | measured Δns (CPU) |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    zero = {"flops_el": 0.0, "transcendentals_el": 0.0, "bytes accessed_el": 0.0}
    prev = {"cpu_ns": 0.0, "xla_per_step": zero}
    for key, r in res["rows"].items():
        base = res["rows"]["7"] if key in ("8", "8s") else prev
        p, x, xb = res["predicted"][key], r["xla_per_step"], base["xla_per_step"]
        d = {k: "" if x is None else f"{x[k] - xb[k]:.0f}" for k in zero}
        lines.append(
            f"| {key} | {p['flops_el']:.0f} | {d['flops_el']} | {_fmt_special(p['special_el'])} "
            f"| {d['transcendentals_el']} | {p['bytes_el']:.0f} | {d['bytes accessed_el']} | "
            f"{p['part_ns']:.1f} | {r['cpu_ns'] - base['cpu_ns']:.1f} |"
        )
        prev = r
    return "\n".join(lines)


def main(argv=None) -> int:
    args = _parse(argv)
    if "--xla_cpu_multi_thread_eigen=false" not in os.environ.get("XLA_FLAGS", ""):
        print(f"warning: not single-threaded; run with XLA_FLAGS={SINGLE_THREAD!r} and taskset",
              file=sys.stderr)  # fmt: skip
    import jax

    load = [os.getloadavg()]
    solver, u0 = build(args.case)
    # the first step of the grid (init's is the adaptive one): rows 1–7 and 8 step alike
    state = solver.init(u0=u0)._replace(dt=jax.numpy.asarray(solver.dt, solver.dtype))
    rates = machine()
    print(f"machine: {json.dumps(rates)}", file=sys.stderr, flush=True)
    n_min = CASES[args.case][3]
    minimal = {"before": minimal_step(args.minimal, n_min, args.steps)}
    load.append(os.getloadavg())
    rows = measure_rows(solver, state, args.steps, args.repeat)
    load.append(os.getloadavg())
    minimal["after"] = minimal_step(args.minimal, n_min, args.steps)
    load.append(os.getloadavg())
    result = {
        "case": args.case, "variant": CASES[args.case][2], "elements": solver.n_elements,
        "nodes": solver.mesh.n_nodes, "groups": [(g.regions, type(g.material).__name__,
                                                  g.stop - g.start) for g in solver.model.groups],
        "steps": args.steps, "repeat": args.repeat, "dt": solver.dt, "precision": "float32",
        "cpu_model": cpu_model(), "affinity": sorted(os.sched_getaffinity(0)),
        "xla_flags": os.environ.get("XLA_FLAGS", ""), "jax": jax.__version__,
        "commit": _commit(), "beside": args.beside, "loadavg": load, "machine": rates,
        "minimal": minimal, "rows": {str(k): v for k, v in rows.items()},
        "predicted": {str(k): v for k, v in predict(solver, rates, args.steps).items()},
        "counts": {"parts": PARTS, "stress": STRESS, "state": STATE, "record_steps": RECORD_STEPS},
    }  # fmt: skip
    out = Path(args.out) if args.out else HERE / "step_cost" / f"{args.case}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(table(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
