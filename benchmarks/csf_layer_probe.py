"""Probe: CSF volumetric formulations on the exact verification bodies (issue 17 §1).

Runs a verification body (the smoothed torsion sphere or the shear slab, the CSF resolved in
4 rows) with the CSF's volumetric stress K (J_e − 1) cof F_e of every element replaced by
p̂_e cof F_e from another formulation, and prints MPS95 of the brain against the exact answer
(``benchmarks/NOTES.md``, "The twisted CSF layer locks twice"). A probe, not the product:
it replaces the solver's private ``_group_stress``, ``internal_force`` and ``record`` in this
process, so it follows the solver's internals and may need updating when they change.

Formulations (``--mode``):

- ``element``: as shipped.
- ``anp``: averaged nodal pressure (Bonet & Burton 1998, Commun Numer Meth Eng 14:437):
  nodal J − 1 from the adjacent CSF elements' weighted volumes, p̂_e the mean of its
  corners' K (J_n − 1), the gradient of ½ K Σ_n (W_n / 8) (J_n − 1)².
- ``patch``: one volumetric strain j_P = Σ w_e (J_e − 1) / Σ w_e per cube of side
  ``--patch-mm`` (w_e: the element's volume times its layer stiffness factor), and
  p̂_e = K j_P + K_loc (J_e − 1 − j_P), the gradient of
  ½ K Σ_P W_P j_P² + ½ K_loc Σ_e w_e (J_e − 1 − j_P)² (what ``record`` stores).
- ``smooth``: the same with trilinear hat functions on a grid of spacing ``--patch-mm``,
  p̂_e = K Σ_c φ_c(x_e) j_c + K_loc (J_e − 1).
- ``gap`` (sphere only): J' = (A/A₀)(g/g₀) from the element's inner and outer face areas A
  and their radial distance g, energy ½ K w_e (J' − 1)² (forces by ``jax.grad``): exactly 1
  when each row of the layer turns rigidly, as in the exact twist.

``--no-csf-bv`` switches the bulk viscosity off in the CSF elements (it acts on each
element's tr L with the capped K's wave speed). ``--load linear`` replaces the twist by a
half-sine linear acceleration along x (``--accel``, ``--pulse``) and prints the brain's
mean displacement in the skull; ``--radial`` builds the sphere's layer as radial rows
(``make_body``'s ``csf_layer="radial"``, ``--rows``); ``--csf-bulk`` sets the CSF's own K
(``benchmarks/NOTES.md``, "The sphere's extruded layer squeezes").

Usage::

    uv run python benchmarks/csf_layer_probe.py --res 6 --t-end 40 --mode patch \\
        --patch-mm 48 --local-bulk 1e3 --no-csf-bv
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

import headimpact.solver._solver as _solver_module
from headimpact.solver import Solver
from headimpact.solver import _kernel as k
from headimpact.solver import _step as S
from headimpact.verify import make_body, run_fe

#: the six faces of a hexahedron (corner order of the mesh) and each one's opposite
FACES = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (3, 2, 6, 7), (1, 2, 6, 5), (0, 3, 7, 4)]
OPPOSITE = {0: 1, 1: 0, 2: 3, 3: 2, 4: 5, 5: 4}


def _csf(ph, n_el, dtype):
    """Each element's CSF bulk modulus (0 outside the CSF) and the CSF mask."""
    K = jnp.zeros(n_el, dtype)
    for g in ph.groups:
        if "csf" in g.regions:
            K = K.at[g.start : g.stop].set(g.material.bulk_modulus)
    return K, (K > 0).astype(dtype)


def _J(ph, arr, u):
    cu = k.corners(u, arr.conn)
    H = ph.element.gradients(arr.element, arr.B, cu)[1]
    return k.cofactor(H + jnp.eye(3, dtype=H.dtype)[:, :, None])[1]


class Probe:
    """One formulation's pressure p̂_e, its stored energy, and the patched solver functions."""

    def __init__(self, mode, local_bulk, solver, patch_m=None, gap=None):
        self.mode, self.K_loc, self.solver = mode, float(local_bulk), solver
        self.gap = gap
        arr = solver.arrays
        n_el = arr.volume.shape[0]
        self.scale = arr.scale if arr.scale is not None else jnp.ones(n_el, solver.dtype)
        if mode in ("patch", "smooth"):
            X = np.asarray(solver.mesh.nodes)[np.asarray(solver.mesh.elements)]
            c = X.mean(axis=1)[solver.model.order]  # centroids, sorted element order
            if mode == "patch":
                _, inv = np.unique(np.floor(c / patch_m).astype(np.int64), axis=0,
                                   return_inverse=True)  # fmt: skip
                self.ids = inv.ravel().astype(np.int32)[None]
                self.phi = jnp.ones((1, n_el), solver.dtype)
                self.n = int(self.ids.max()) + 1
            else:
                lo = c.min(axis=0) - 1e-9
                q = (c - lo) / patch_m
                i0, f = np.floor(q).astype(np.int64), q - np.floor(q)
                dims = i0.max(axis=0) + 2
                ids, phi = [], []
                for corner in np.ndindex(2, 2, 2):
                    idx = i0 + np.array(corner)
                    ids.append((idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2])
                    phi.append(np.prod([f[:, a] if corner[a] else 1 - f[:, a] for a in range(3)],
                                       axis=0))  # fmt: skip
                self.ids = np.stack(ids).astype(np.int32)
                self.phi = jnp.asarray(np.stack(phi), solver.dtype)
                self.n = int(np.prod(dims))
            print(f"{self.n} {mode} pressure supports of {1e3 * patch_m:g} mm")

    def _coarse(self, w, d):
        """Support strains j (n,) and W (n,) from element weights w and strains d."""
        W = jnp.zeros(self.n, d.dtype).at[self.ids].add(w[None] * self.phi)
        j = jnp.zeros(self.n, d.dtype).at[self.ids].add(w[None] * self.phi * d[None])
        return j / jnp.where(W > 0, W, 1.0), W

    def _nodal(self, arr, w, d):
        """ANP: each node's weight W_n = Σ_e∋n w_e and its J_n − 1, from the adjacent elements."""
        conn, n_nodes = arr.conn, arr.mass.shape[0]
        Wn = jnp.zeros(n_nodes, d.dtype).at[conn].add(jnp.broadcast_to(w, conn.shape))
        Dn = jnp.zeros(n_nodes, d.dtype).at[conn].add(jnp.broadcast_to(w * d, conn.shape))
        return Wn, Dn / jnp.where(Wn > 0, Wn, 1.0)

    def pressure(self, ph, arr, J):
        """p̂_e of every element (only the CSF's are used)."""
        K, m = _csf(ph, J.shape[0], J.dtype)
        w, d = m * arr.volume * self.scale, J - 1.0
        if self.mode == "anp":
            return jnp.max(K) * jnp.mean(self._nodal(arr, w, d)[1][arr.conn], axis=0)
        j, _ = self._coarse(w, d)
        if self.mode == "patch":
            return K * j[self.ids[0]] + self.K_loc * m * (d - j[self.ids[0]])
        return K * jnp.sum(self.phi * j[self.ids], axis=0) + self.K_loc * m * d

    def energy(self, ph, arr, J, u):
        """Stored volumetric energy of the CSF (J) under this formulation."""
        if self.mode == "gap":
            return self.gap_energy(u)[0]
        K, m = _csf(ph, J.shape[0], J.dtype)
        w, d, Kc = m * arr.volume * self.scale, J - 1.0, jnp.max(K)
        if self.mode == "anp":  # ½ Σ_n (W_n / 8) K (J_n − 1)²
            Wn, dn = self._nodal(arr, w, d)
            return 0.5 * Kc * jnp.sum(Wn * dn * dn) / 8.0
        j, W = self._coarse(w, d)
        if self.mode == "patch":
            return 0.5 * jnp.sum(
                w * (Kc * j[self.ids[0]] ** 2 + self.K_loc * (d - j[self.ids[0]]) ** 2)
            )
        return 0.5 * Kc * jnp.sum(W * j**2) + 0.5 * self.K_loc * jnp.sum(w * d * d)

    def gap_energy(self, u):
        """½ K Σ w_e (J' − 1)² and J' of the CSF elements (``gap``)."""
        g = self.gap
        x = self.solver.arrays.X + u
        xi, xo = x[:, g["inner"]], x[:, g["outer"]]
        Jp = (
            (_area(xi, jnp) + _area(xo, jnp))
            / g["A0"]
            * (_radius(xo, jnp) - _radius(xi, jnp))
            / g["g0"]
        )
        return 0.5 * g["K"] * jnp.sum(g["w"] * (Jp - 1.0) ** 2), Jp

    # -- the replaced solver functions -----------------------------------------------
    def group_stress(self, ph, F, mat_states, dt):
        """The materials' stresses with the CSF's volumetric term replaced (c3d8r: F is F̄)."""
        P, new = _GROUP_STRESS(ph, F, mat_states, dt)
        cof, J = k.cofactor(F)
        K, m = _csf(ph, J.shape[0], J.dtype)
        p_hat = 0.0 if self.mode == "gap" else self.pressure(ph, self.solver.arrays, J)
        return P + ((p_hat - K * (J - 1.0)) * m)[None, None, :] * cof, new

    def internal_force(self, ph, arr, u, v, mat_states, dt):
        f, new, H, L, p_bv = _INTERNAL_FORCE(ph, arr, u, v, mat_states, dt)
        if self.mode == "gap":
            f = f + jax.grad(lambda uu: self.gap_energy(uu)[0])(u)
        return f, new, H, L, p_bv

    def record(self, ph, arr, st, brain_idx, v_next):
        rec = _RECORD(ph, arr, st, brain_idx, v_next)
        J = _J(ph, arr, st.u)
        K, m = _csf(ph, J.shape[0], J.dtype)
        local = 0.5 * jnp.sum(m * arr.volume * self.scale * K * (J - 1.0) ** 2)
        rec["internal"] = rec["internal"] - local + self.energy(ph, arr, J, st.u)
        return rec

    def install(self):
        if self.solver.element.n_points != 1:
            raise SystemExit("the probe replaces the one-point element's volumetric term: c3d8r")
        S._group_stress = self.group_stress
        S.internal_force = self.internal_force
        S.record = _solver_module.record = self.record


_RECORD, _GROUP_STRESS, _INTERNAL_FORCE = S.record, S._group_stress, S.internal_force


class LinearPulse:
    """a(t) = a₀ sin(πt/T) along x for t < T, no rotation: the CSF must carry ρ a·x."""

    def __init__(self, peak, duration):
        self.peak, self.duration = peak, duration

    def angular_velocity(self, t):
        return jnp.zeros(3) * t

    def linear_acceleration(self, t):
        a = jnp.where(t < self.duration, self.peak * jnp.sin(jnp.pi * t / self.duration), 0.0)
        return a * jnp.array([1.0, 0.0, 0.0])


def _report_linear(solver, fe, body):
    """Brain MPS95 and the brain's mean displacement in the skull at each sample."""
    u = np.asarray(fe.state.u, float)
    brain_nodes = np.unique(np.asarray(body.mesh.elements)[body.sample])
    print(f"  final brain mean u_x in the skull {1e3 * u[0, brain_nodes].mean():+.4f} mm")
    for t, m in zip(fe.time, fe.mps95, strict=True):
        print(f"  {1e3 * t:5.1f} ms  MPS95 {m:.5f}")
    print(f"peak MPS95 {fe.mps95.max():.5f} at {1e3 * fe.time[np.argmax(fe.mps95)]:.0f} ms")


def _area(q, xp):
    """Area of quadrilaterals q (3, 4, n) from their diagonals."""
    d1, d2 = q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]
    c = xp.stack([d1[1] * d2[2] - d1[2] * d2[1], d1[2] * d2[0] - d1[0] * d2[2],
                  d1[0] * d2[1] - d1[1] * d2[0]])  # fmt: skip
    return 0.5 * xp.sqrt(xp.sum(c * c, axis=0))


def _radius(q, xp):
    """Mean distance of a face's corners q (3, 4, n) from the sphere's centre (the origin)."""
    return xp.mean(xp.sqrt(xp.sum(q * q, axis=0)), axis=0)


def _gap_data(solver):
    """Inner and outer faces of the CSF elements, their reference areas and gaps (sphere)."""
    arr, ph = solver.arrays, solver.physics
    conn, X = np.asarray(arr.conn), np.asarray(arr.X, float)
    (g,) = [g for g in ph.groups if "csf" in g.regions]
    ids = np.arange(g.start, g.stop)
    rad = np.linalg.norm(X, axis=0)[conn[:, ids]]
    inner_face = np.argmin(np.stack([rad[list(f)].mean(axis=0) for f in FACES]), axis=0)
    inner = np.stack([conn[list(FACES[f]), e] for f, e in zip(inner_face, ids, strict=True)], 1)
    outer = np.stack([conn[list(FACES[OPPOSITE[f]]), e]
                      for f, e in zip(inner_face, ids, strict=True)], 1)  # fmt: skip
    scale = np.asarray(arr.scale, float) if arr.scale is not None else np.ones(conn.shape[1])
    xi, xo = X[:, inner], X[:, outer]
    dt = solver.dtype
    return {
        "inner": jnp.asarray(inner), "outer": jnp.asarray(outer),
        "w": jnp.asarray((np.asarray(arr.volume, float) * scale)[ids], dt),
        "K": jnp.asarray(float(g.material.bulk_modulus), dt),
        "A0": jnp.asarray(_area(xi, np) + _area(xo, np), dt),
        "g0": jnp.asarray(_radius(xo, np) - _radius(xi, np), dt),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", choices=("sphere", "slab"), default="sphere")
    ap.add_argument("--res", type=float, default=6.0, help="brain element size, mm")
    ap.add_argument("--t-end", type=float, default=5.0, help="ms")
    ap.add_argument("--mode", choices=("element", "anp", "patch", "smooth", "gap"),
                    default="element")  # fmt: skip
    ap.add_argument("--patch-mm", type=float, default=48.0)
    ap.add_argument("--local-bulk", type=float, default=1e3, help="K_loc, Pa")
    ap.add_argument("--no-csf-bv", action="store_true")
    ap.add_argument(
        "--load",
        choices=("body", "linear"),
        default="body",
        help="linear: a half-sine linear acceleration along x instead (sphere)",
    )
    ap.add_argument("--accel", type=float, default=1000.0, help="linear: peak, m/s²")
    ap.add_argument("--pulse", type=float, default=10.0, help="linear: duration, ms")
    ap.add_argument("--extruded", action="store_true", help="sphere: rows not anatomical")
    ap.add_argument("--rows", type=int, default=4, help="rows of the CSF layer")
    ap.add_argument(
        "--radial",
        action="store_true",
        help="sphere: make_body's csf_layer='radial' (radial columns from the "
        "brain's surface to the skull's sphere) instead of the extruded layer",
    )
    ap.add_argument(
        "--csf-bulk",
        type=float,
        default=None,
        help="the CSF's own K, Pa (make_body's csf_bulk; default: capped real K)",
    )
    ap.add_argument("--dtype", default="float32")
    a = ap.parse_args()
    if a.dtype == "float64":
        jax.config.update("jax_enable_x64", True)
    h = a.res * 1e-3
    if a.body == "slab":
        body = make_body("shear-slab", h, csf_rows=a.rows)
    elif a.radial:
        body = make_body("torsion-sphere", h, smooth=True, csf_rows=a.rows, csf_layer="radial",
                         csf_bulk=a.csf_bulk)  # fmt: skip
    else:
        body = make_body("torsion-sphere", h, smooth=True, csf_rows=a.rows,
                         csf_anatomical=not a.extruded, csf_bulk=a.csf_bulk)  # fmt: skip
    if a.load == "linear":
        body = dataclasses.replace(body, kinematics=LinearPulse(a.accel, 1e-3 * a.pulse))
    solver = Solver(body.mesh, body.materials, body.kinematics, dtype=a.dtype,
                    output_interval=1e-3)  # fmt: skip
    if a.no_csf_bv:
        rcl = np.asarray(solver.arrays.rho_c).copy()
        for g in solver.physics.groups:
            if "csf" in g.regions:
                rcl[g.start : g.stop, 1] = 0.0  # no wave speed: no bulk viscosity
        solver.arrays = solver.arrays._replace(rho_c=jnp.asarray(rcl))
    if a.mode != "element":
        gap = _gap_data(solver) if a.mode == "gap" else None
        Probe(a.mode, a.local_bulk, solver, a.patch_mm * 1e-3, gap).install()
    t0 = time.perf_counter()
    fe = run_fe(body, a.t_end * 1e-3, sample_interval=1e-3, solver=solver)
    exact = np.interp(fe.time, *(lambda e: (e.time, e.mps95))(body.exact(a.t_end * 1e-3)))
    bv = "off" if a.no_csf_bv else "on"
    print(
        f"{a.body} {a.res:g} mm, {a.load} load, {a.mode}, K_loc {a.local_bulk:g}, CSF bulk "
        f"viscosity {bv}: {fe.info['steps']} steps, {time.perf_counter() - t0:.0f} s"
    )
    if a.load == "linear":
        _report_linear(solver, fe, body)
        return
    for t, m, e in zip(fe.time, fe.mps95, exact, strict=True):
        print(f"  {1e3 * t:5.1f} ms  MPS95 {m:.5f}  exact {e:.5f}")
    i, j = int(np.argmax(fe.mps95)), int(np.argmax(exact))
    if exact[j] > 1e-6:  # the exact brain is at rest for the first ≈ 17 ms
        rms = np.sqrt(np.mean((fe.mps95 - exact) ** 2)) / exact[j]
        when = f"{1e3 * fe.time[i]:.0f} ms against {1e3 * fe.time[j]:.0f} ms"
        print(f"peak {fe.mps95[i] / exact[j]:.3f} × exact ({when}), RMS {100 * rms:.1f} % of it")


if __name__ == "__main__":
    main()
