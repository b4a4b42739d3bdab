r"""One central-difference step and the output record, as pure jnp functions.

Equation of motion of a node in the skull-fixed frame (rotating with angular
velocity ω, angular acceleration α, centre acceleration a, all in that frame)

.. math::
    m \\ddot u = -f_{int} - m\\,[a + \alpha\times r + \\omega\times(\\omega\times r)
                + 2\\,\\omega\times\\dot u],\\qquad r = X + u

integrated by central differences. The Euler term uses the mean angular
acceleration over the step's velocity interval, [ω(t + Δt/2) − ω(t − Δt/2)]/Δt,
so the rigid-body impulse is exact (the same ω the inertial mode rotates the
skull with). The Coriolis term uses the mid-step
velocity (v⁻ + v⁺)/2, solved in closed form (a Cayley rotation), so it does
no work. In the inertial-frame mode the body forces vanish and the skull nodes
are driven along the rigid motion instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp

from headimpact.solver import _kernel as k
from headimpact.solver._scalarize import Unsupported, scalarize

__all__ = ["Physics", "element_state", "internal_force", "make_step", "record"]


@dataclass(frozen=True, eq=False)
class Physics:
    """Static (non-array) configuration of a run."""

    groups: tuple
    kinematics: Any
    prescribed: Any  # callable t -> (n_nodes, 3) displacement of driven dofs, or None
    frame: str  # "skull" or "inertial"
    dt: float
    bulk_viscosity: tuple[float, float]
    dtype: Any


def _cross(w, r):
    """ω × r for ω (3,) and r (3, n)."""
    return jnp.stack(
        [w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]]
    )


def _kin(ph: Physics, name: str, t):
    f = getattr(ph.kinematics, name, None) if ph.kinematics is not None else None
    if f is None:
        return jnp.zeros(3, ph.dtype)
    return jnp.asarray(f(t), dtype=ph.dtype).reshape(3)


def _quat_rotate(q, r):
    """Rotate vectors r (3, n) by unit quaternion q = (w, x, y, z)."""
    w, qv = q[0], q[1:]
    t = 2.0 * _cross(qv, r)
    return r + w * t + _cross(qv, t)


def _quat_step(q, w):
    """Q ⊗ exp(w/2) for a body-frame rotation vector w (3,)."""
    th = jnp.sqrt(jnp.sum(w * w))
    s = jnp.where(th > 0, jnp.sin(0.5 * th) / jnp.where(th > 0, th, 1.0), 0.5)
    p = jnp.concatenate([jnp.cos(0.5 * th)[None], s * w])
    return jnp.stack(
        [
            q[0] * p[0] - q[1] * p[1] - q[2] * p[2] - q[3] * p[3],
            q[0] * p[1] + q[1] * p[0] + q[2] * p[3] - q[3] * p[2],
            q[0] * p[2] - q[1] * p[3] + q[2] * p[0] + q[3] * p[1],
            q[0] * p[3] + q[1] * p[2] - q[2] * p[1] + q[3] * p[0],
        ]
    )


def element_state(arr, u, v, dt):
    r"""Corner displacements, H = ∂u/∂X, F, cof(F), J and L of every element.

    ``v`` is the half-step velocity :math:`v^{n-1/2}`, so :math:`L = \dot F
    F_{n-1/2}^{-1}` uses the mid-step :math:`F_{n-1/2} = F - \tfrac12\Delta t\dot F`:
    for a rigid rotation this makes L exactly skew (a Cayley transform), so the
    strain rate and bulk viscosity see no spurious stretching in either frame.
    """
    cu = k.corners(u, arr.conn)
    H = k.gradient(cu, arr.B)
    return (cu, *_kinematics(arr, H, v, dt))


def _kinematics(arr, H, v, dt):
    """F, cof(F), J and the mid-step L from H and the half-step velocity."""
    Fdot = k.gradient(k.corners(v, arr.conn), arr.B)
    F = H + jnp.eye(3, dtype=H.dtype)[:, :, None]
    cof, J = k.cofactor(F)
    cof_mid, J_mid = k.cofactor(F - 0.5 * dt * Fdot)
    return H, F, cof, J, k.velocity_gradient(Fdot, cof_mid, J_mid)


def _group_stress(ph: Physics, F, mat_states):
    """First Piola–Kirchhoff stress (3, 3, n_el) from each group's Material.stress().

    The material point function is evaluated on component arrays over the
    trailing element axis (:func:`~headimpact.solver._scalarize.scalarize`:
    3×3 products become elementwise sums, ≈ 10 % of the step faster on CPU than
    ``vmap``), falling back to ``vmap`` over that axis for a material using a
    primitive the scalariser does not handle. Material states keep their
    leading element axis.
    """
    Ps, new = [], []
    for g, st in zip(ph.groups, mat_states, strict=True):
        Fg = F[:, :, g.start : g.stop]
        point = partial(_point_stress, g.material, ph.dt)
        try:
            ex = (
                jax.ShapeDtypeStruct((3, 3), F.dtype),
                jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), st),
            )
            fn = scalarize(point, ex, g.stop - g.start)
            st_t = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, -1), st)
            P, st_new = fn(Fg, st_t)
            st_new = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, -1, 0), st_new)
        except Unsupported:
            fn = jax.vmap(point, in_axes=(2, 0), out_axes=(2, 0))
            P, st_new = fn(Fg, st)
        Ps.append(P.astype(F.dtype))
        new.append(st_new)
    return (Ps[0] if len(Ps) == 1 else jnp.concatenate(Ps, axis=2)), tuple(new)


def _point_stress(material, dt, F, state):
    return material.stress(F, state, dt)


def _energies(material, F, state):
    """Stored and dissipated energy density per element of one group, F (3, 3, n)."""
    fn = jax.vmap(
        lambda F, st: (material.strain_energy(F, st), material.dissipated_energy(st)),
        in_axes=(2, 0),
    )
    return fn(F, state)


def internal_force(ph: Physics, arr, u, v, mat_states):
    """Internal nodal force (3, n_nodes), updated material states and element data."""
    H, q = k.gradient_and_modes(k.corners(u, arr.conn), arr.B, arr.gamma)
    H, F, cof, J, L = _kinematics(arr, H, v, ph.dt)
    P, new = _group_stress(ph, F, mat_states)
    trL = L[0, 0] + L[1, 1] + L[2, 2]
    sbv = k.bulk_viscous_stress(trL, arr.rho_c_l, *ph.bulk_viscosity)
    # Materialise P once: otherwise XLA fuses the whole material evaluation into
    # each of the 8 corner-force loops and recomputes it (≈ 5× slower on CPU).
    P = jax.lax.optimization_barrier(P + sbv * cof)
    fc = k.corner_forces(P, arr.volume, arr.B, q, arr.gamma, arr.k_hg)
    f = k.assemble(fc, arr.incidence)
    p_bv = jnp.sum(arr.volume * sbv * J * trL)  # bulk-viscous power, W
    return f, new, H, L, p_bv


def _drive(ph: Physics, arr, s, t1, driven):
    """Displacement of driven dofs at t1 and the inertial-mode skull pose update."""
    rot, trans = s.rotation, s.translation
    g = jnp.zeros_like(s.u)
    if ph.frame == "inertial":
        t_mid = t1 - 0.5 * ph.dt
        a_in = _quat_rotate(rot, _kin(ph, "linear_acceleration", t1 - ph.dt)[:, None])[:, 0]
        vd = trans[1] + ph.dt * a_in
        d = trans[0] + ph.dt * vd
        rot = _quat_step(rot, ph.dt * _kin(ph, "angular_velocity", t_mid))
        g = _quat_rotate(rot, arr.X) - arr.X + d[:, None]
        trans = jnp.stack([d, vd])
    if ph.prescribed is not None:
        g = g + jnp.asarray(ph.prescribed(t1), s.u.dtype).T
    return g * driven, rot, trans


def make_step(ph: Physics, driven):
    """Return ``step(arr, state) -> state`` for this configuration."""
    dt = ph.dt

    def step(arr, s):
        t = s.step.astype(ph.dtype) * dt
        f_int, mat, H, L, p_bv = internal_force(ph, arr, s.u, s.v, s.material)
        m = arr.mass
        v0 = s.v
        if ph.frame == "skull":
            om = _kin(ph, "angular_velocity", t)
            # Euler term from the impulse over the step, not α(t) dt: exact for any ω,
            # also across the jumps of α where a half-sine pulse starts and ends
            # (sampling α there hung on the rounding of t, ≈ 0.2 % in a cycle's CMPS95).
            al = (
                _kin(ph, "angular_velocity", t + 0.5 * dt)
                - _kin(ph, "angular_velocity", t - 0.5 * dt)
            ) / dt
            a = _kin(ph, "linear_acceleration", t)
            r = arr.X + s.u
            f_b = -m * (a[:, None] + _cross(al, r) + _cross(om, _cross(om, r)))
            w = dt * om
            rhs = v0 + dt * (f_b - f_int) / m - _cross(w, v0)
            wr = jnp.sum(w[:, None] * rhs, axis=0)
            v_int = (rhs - _cross(w, rhs) + w[:, None] * wr) / (1.0 + jnp.sum(w * w))
        else:
            f_b = jnp.zeros_like(f_int)
            v_int = v0 - dt * f_int / m
        g, rot, trans = _drive(ph, arr, s, t + dt, driven)
        v1 = arr.free * v_int + driven * (g - s.u) / dt
        vm = 0.5 * (v0 + v1)
        reaction = (1.0 - arr.free) * (m * (v1 - v0) + dt * f_int)
        dw_ext = jnp.sum((dt * arr.free * f_b + reaction) * vm)
        return s._replace(
            step=s.step + 1,
            u=s.u + dt * v1,
            v=v1,
            material=mat,
            cmps=jnp.maximum(s.cmps, k.log_strain_max(H)),
            cmpsr=jnp.maximum(s.cmpsr, k.strain_rate_max(L)),
            e_bulk_viscous=s.e_bulk_viscous + dt * p_bv,
            w_external=s.w_external + dw_ext,
            w_internal=s.w_internal + dt * jnp.sum(f_int * vm),
            rotation=rot,
            translation=trans,
        )

    return step


def _percentile95(x, idx):
    return jnp.percentile(x[idx], 95.0)


def record(ph: Physics, arr, s, brain_idx, v_next) -> dict:
    r"""Output-interval record: MPS95, MPSR95 over brain bulk, damage summary, energies (J).

    The kinetic energy at step n is :math:`\tfrac12 \sum m\, v^{n-1/2}\cdot v^{n+1/2}`
    (``v_next`` from one trial step), the form that central differences conserve
    exactly together with the stored energy at u^n for a linear system; the plain
    half-step :math:`\tfrac12 m |v^{n-1/2}|^2` is off by O((ω Δt)²).
    """
    cu, H, F, _, _, L = element_state(arr, s.u, s.v, ph.dt)
    zero = jnp.zeros((), ph.dtype)
    e_el, diss = zero, {"damage": zero, "viscous": zero, "none": zero}
    eta_min, eta_sum, n_eta = jnp.ones((), ph.dtype), zero, 0
    for g, st in zip(ph.groups, s.material, strict=True):
        V = arr.volume[g.start : g.stop]
        w, d = _energies(g.material, F[:, :, g.start : g.stop], st)
        e_el = e_el + jnp.sum(V * w)
        diss[g.dissipation] = diss[g.dissipation] + jnp.sum(V * d)
        eta = getattr(st, "eta", None)  # MullinsState: softening at the last step
        if eta is not None:
            eta = jnp.asarray(eta, ph.dtype)
            eta_min = jnp.minimum(eta_min, jnp.min(eta))
            eta_sum, n_eta = eta_sum + jnp.sum(eta), n_eta + eta.size
    q = k.hourglass_modes(cu, arr.gamma)
    e_hg = 0.5 * jnp.sum(arr.k_hg * jnp.sum(q * q, axis=(0, 1)))
    return {
        "time": s.step.astype(ph.dtype) * ph.dt,
        "mps95": _percentile95(k.log_strain_max(H), brain_idx),
        "mpsr95": _percentile95(k.strain_rate_max(L), brain_idx),
        "eta_min": eta_min,
        "eta_mean": eta_sum / n_eta if n_eta else jnp.ones((), ph.dtype),
        "kinetic": 0.5 * jnp.sum(arr.mass * arr.free * s.v * v_next),
        "internal": e_el,
        "hourglass": e_hg,
        "bulk_viscous": s.e_bulk_viscous,
        "damage_dissipated": diss["damage"],
        "viscous_dissipated": diss["viscous"],
        "external_work": s.w_external,
        "internal_work": s.w_internal,
    }
