r"""One central-difference step and the output record, as pure jnp functions.

Equation of motion of a node in the skull-fixed frame (rotating with angular
velocity ω, angular acceleration α, centre acceleration a, all in that frame)

.. math::
    m \ddot u = -f_{int} - m\,[a + \alpha\times r + \omega\times(\omega\times r)
                + 2\,\omega\times\dot u],\qquad r = X + u

integrated by central differences with a step that may change between steps:
with :math:`\Delta t^-` the last step (``state.dt``; ``v`` is the velocity at
:math:`t - \Delta t^-/2`) and :math:`\Delta t^+` the next one, the velocity is
integrated over :math:`\bar{\Delta t} = \tfrac12(\Delta t^- + \Delta t^+)` and the
displacement over :math:`\Delta t^+` (Belytschko, Liu & Moran 2000, §6.2.1). The
Euler term uses the mean angular acceleration over that velocity interval,
[ω(t + Δt⁺/2) − ω(t − Δt⁻/2)]/Δt̄, so the rigid-body impulse is exact (the same
ω the inertial mode rotates the skull with). The Coriolis term uses the mid-step
velocity (v⁻ + v⁺)/2, solved in closed form (a Cayley rotation), so it does no
work. In the inertial-frame mode the body forces vanish and the skull nodes are
driven along the rigid motion instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp

from headimpact.solver import _blocks
from headimpact.solver import _kernel as k
from headimpact.solver._scalarize import Unsupported, scalarize

__all__ = ["Physics", "element_state", "element_forces", "internal_force", "make_step", "record",
           "kinematic"]  # fmt: skip


@dataclass(frozen=True, eq=False)
class Physics:
    """Static (non-array) configuration of a run."""

    groups: tuple
    element: Any  # the Element formulation
    kinematics: Any
    prescribed: Any  # callable t -> (n_nodes, 3) displacement of driven dofs, or None
    frame: str  # "skull" or "inertial"
    bulk_viscosity: tuple[float, float]
    dtype: Any
    #: update the running maxima (CMPS, CMPSR) every step; False: only at sampled
    #: frames (:meth:`Solver.sample_maxima`, the ``maxima_interval`` of a run)
    maxima_every_step: bool = True


def _cross(w, r):
    """ω × r for ω (3,) and r (3, n)."""
    return jnp.stack(
        [w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]]
    )


#: The kinematics protocol: what a loading object may provide (all optional but the first).
KINEMATICS = ("angular_velocity", "linear_acceleration")


def kinematic(ph: Physics, name: str, t):
    """The kinematics' ``name`` (one of :data:`KINEMATICS`) at scalar time t, (3,).

    A missing optional member (``linear_acceleration``) is zero; the solver checks
    at construction that the object has ``angular_velocity``.
    """
    if name not in KINEMATICS:  # a typo here must not read as "no loading"
        raise AttributeError(f"unknown kinematics member {name!r}; known: {KINEMATICS}")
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
    r"""Corner displacements, element-mean H = ∂u/∂X, F, cof(F), J and L of every element.

    ``v`` is the half-step velocity :math:`v^{n-1/2}` and ``dt`` the step that led
    to u (``state.dt``), so :math:`L = \dot F F_{n-1/2}^{-1}` uses the mid-step
    :math:`F_{n-1/2} = F - \tfrac12\Delta t\dot F`: for a rigid rotation this makes
    L exactly skew (a Cayley transform), so the strain rate and bulk viscosity
    see no spurious stretching in either frame.
    """
    cu = k.corners(u, arr.conn)
    H = _blocks.gradient(cu, arr.B)
    return (cu, *_kinematics(arr, H, k.corners(v, arr.conn), dt))


def _kinematics(arr, H, cv, dt):
    """F, cof(F), J and the mid-step L from the element-mean H and corner velocities."""
    Fdot = _blocks.gradient(cv, arr.B)
    F = H + jnp.eye(3, dtype=H.dtype)[:, :, None]
    cof, J = k.cofactor(F)
    cof_mid, J_mid = k.cofactor(F - 0.5 * dt * Fdot)
    return H, F, cof, J, k.velocity_gradient(Fdot, cof_mid, J_mid)


def _group_points(x, groups, n_points, n_el):
    """Per group: its integration points of a point-major array (..., n_points · n_el)."""
    if n_points == 1:
        return [x[..., g.start : g.stop] for g in groups]
    return [
        jnp.concatenate(
            [x[..., q * n_el + g.start : q * n_el + g.stop] for q in range(n_points)], axis=-1
        )  # fmt: skip
        for g in groups
    ]


def _ungroup_points(parts, groups, n_points):
    """Inverse of :func:`_group_points`: per-group point arrays back to point-major order."""
    if len(parts) == 1 and n_points == 1:
        return parts[0]
    sizes = [g.stop - g.start for g in groups]
    pieces = []
    for q in range(n_points):
        for part, size in zip(parts, sizes, strict=True):
            pieces.append(part[..., q * size : (q + 1) * size])
    return jnp.concatenate(pieces, axis=-1)


def _group_stress(ph: Physics, F, mat_states, dt):
    """First Piola–Kirchhoff stress (3, 3, m) at the points from each group's Material.stress().

    The material point function is evaluated on component arrays over the
    trailing point axis (:func:`~headimpact.solver._scalarize.scalarize`: 3×3
    products become elementwise sums, and a value the components share is computed
    once: XLA's count of the compiled stress is 0.7–0.9× the ``vmap`` one), falling
    back to ``vmap`` over that axis for a material using a primitive the scalariser
    does not handle (with a warning, once). The time increment is one value for every point, so what
    depends on it alone (a Prony branch's decay) is computed once. Material states
    keep their leading point axis.
    """
    n_el = ph.groups[-1].stop
    nq = ph.element.n_points
    Ps, new = [], []
    for g, Fg, st in zip(ph.groups, _group_points(F, ph.groups, nq, n_el), mat_states,
                         strict=True):  # fmt: skip
        n = Fg.shape[-1]
        dtn = jnp.asarray(dt, F.dtype)  # one value for every point: scalarised once
        point = partial(_point_stress, g.material)
        try:
            ex = (
                jax.ShapeDtypeStruct((3, 3), F.dtype),
                jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), st),
                jax.ShapeDtypeStruct((), F.dtype),
            )
            fn = scalarize(point, ex, n, name=type(g.material).__name__)
            st_t = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, -1), st)
            P, st_new = fn(Fg, st_t, dtn)
            st_new = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, -1, 0), st_new)
        except Unsupported:
            fn = jax.vmap(point, in_axes=(2, 0, None), out_axes=(2, 0))
            P, st_new = fn(Fg, st, dtn)
        Ps.append(P.astype(F.dtype))
        new.append(st_new)
    return _ungroup_points(Ps, ph.groups, nq), tuple(new)


def _point_scale(arr, n_points):
    """Each integration point's stiffness factor (``arr.scale``, point-major), None if all 1."""
    if arr.scale is None:
        return None
    return arr.scale if n_points == 1 else jnp.tile(arr.scale, n_points)


def _point_stress(material, F, state, dt):
    return material.stress(F, state, dt)


def _energies(material, F, state):
    """Stored and dissipated energy density per point of one group, F (3, 3, n)."""
    fn = jax.vmap(
        lambda F, st: (material.strain_energy(F, st), material.dissipated_energy(st)),
        in_axes=(2, 0),
    )
    return fn(F, state)


def _point_F(Hp):
    """Deformation gradient I + H at the integration points from the element's own H_points."""
    return Hp + jnp.eye(3, dtype=Hp.dtype)[:, :, None]


def element_forces(ph: Physics, arr, cu, cv, mat_states, dt):
    """The per-element part of the internal force, from corner displacements and velocities.

    Returns corner forces (8, 3, n) N, the updated material states, the
    element-mean H and L, and the bulk-viscous power per element (n,) W. Pure
    and elementwise over the trailing element axis. ``dt`` is the step that led
    to the current state (``state.dt``): the materials' time increment and the
    mid-step of the strain rate.
    """
    el = ph.element
    Hp, H, aux = el.gradients(arr.element, arr.B, cu)
    H, _, cof, J, L = _kinematics(arr, H, cv, dt)
    P, new = _group_stress(ph, _point_F(Hp), mat_states, dt)
    scale = _point_scale(arr, el.n_points)
    if scale is not None:  # a layer's shortened rows at their anatomical stiffness (_model)
        P = P * scale
    trL = L[0, 0] + L[1, 1] + L[2, 2]
    length = k.bulk_viscous_length(cof, J, arr.metric)
    sbv = k.bulk_viscous_stress(trL, arr.rho_c, length, *ph.bulk_viscosity)
    # Materialise P once: otherwise XLA fuses the whole material evaluation into
    # each of the 8 corner-force loops and recomputes it (≈ 5× slower on CPU).
    P, P_mean = jax.lax.optimization_barrier((P, sbv * cof))
    fc = el.forces(arr.element, arr.B, arr.volume, cu, P, P_mean, aux)
    return fc, new, H, L, arr.volume * sbv * J * trL


def internal_force(ph: Physics, arr, u, v, mat_states, dt):
    """Internal nodal force (3, n_nodes), updated material states, H, L, bulk-viscous power."""
    cu, cv = k.corners(u, arr.conn), k.corners(v, arr.conn)
    fc, new, H, L, p_bv = element_forces(ph, arr, cu, cv, mat_states, dt)
    return k.assemble(fc, arr.incidence), new, H, L, jnp.sum(p_bv)


def _drive(ph: Physics, arr, s, t, dt, driven):
    """Displacement of driven dofs at t + dt and the inertial-mode skull pose update."""
    rot, trans = s.rotation, s.translation
    g = jnp.zeros_like(s.u)
    t1 = t + dt
    if ph.frame == "inertial":
        dt_bar = 0.5 * (s.dt + dt)
        a_in = _quat_rotate(rot, kinematic(ph, "linear_acceleration", t)[:, None])[:, 0]
        vd = trans[1] + dt_bar * a_in
        d = trans[0] + dt * vd
        rot = _quat_step(rot, dt * kinematic(ph, "angular_velocity", t + 0.5 * dt))
        g = _quat_rotate(rot, arr.X) - arr.X + d[:, None]
        trans = jnp.stack([d, vd])
    if ph.prescribed is not None:
        g = g + jnp.asarray(ph.prescribed(t1), s.u.dtype).T
    return g * driven, rot, trans


def make_step(ph: Physics, driven):
    """Return ``step(arr, state, t, dt) -> state``: one step of length dt from time t.

    ``t`` (the state's time, a dtype scalar) and ``dt`` are traced, so a chunk
    can run with any step without recompiling. The step does not advance
    ``state.time``: the caller does (in float64, after a chunk).
    """
    every = ph.maxima_every_step

    def step(arr, s, t, dt):
        dt_prev = s.dt
        dt_bar = 0.5 * (dt_prev + dt)  # velocity interval (= dt for a constant step)
        f_int, mat, H, L, p_bv = internal_force(ph, arr, s.u, s.v, s.material, dt_prev)
        m = arr.mass
        v0 = s.v
        if ph.frame == "skull":
            om = kinematic(ph, "angular_velocity", t)
            # Euler term from the impulse over the velocity interval, not α(t) dt: exact for
            # any ω, also across the jumps of α where a half-sine pulse starts and ends
            # (sampling α there hung on the rounding of t, ≈ 0.2 % in a cycle's CMPS95).
            al = (
                kinematic(ph, "angular_velocity", t + 0.5 * dt)
                - kinematic(ph, "angular_velocity", t - 0.5 * dt_prev)
            ) / dt_bar
            a = kinematic(ph, "linear_acceleration", t)
            r = arr.X + s.u
            f_b = -m * (a[:, None] + _cross(al, r) + _cross(om, _cross(om, r)))
            w = dt_bar * om
            rhs = v0 + dt_bar * (f_b - f_int) / m - _cross(w, v0)
            # w·rhs written out: a sum over the small axis compiles on XLA:CPU into a
            # YNNPACK reduction that took ≈ 40 % of the step (benchmarks/NOTES.md)
            wr = w[0] * rhs[0] + w[1] * rhs[1] + w[2] * rhs[2]
            v_int = (rhs - _cross(w, rhs) + w[:, None] * wr) / (1.0 + jnp.sum(w * w))
        else:
            f_b = jnp.zeros_like(f_int)
            v_int = v0 - dt_bar * f_int / m
        g, rot, trans = _drive(ph, arr, s, t, dt, driven)
        v1 = arr.free * v_int + driven * (g - s.u) / dt
        vm = 0.5 * (v0 + v1)
        reaction = (1.0 - arr.free) * (m * (v1 - v0) + dt_bar * f_int)
        dw_ext = jnp.sum((dt_bar * arr.free * f_b + reaction) * vm)
        return s._replace(
            step=s.step + 1,
            dt=jnp.asarray(dt, s.dt.dtype),
            u=s.u + dt * v1,
            v=v1,
            material=mat,
            cmps=jnp.maximum(s.cmps, k.log_strain_max(H)) if every else s.cmps,
            cmpsr=jnp.maximum(s.cmpsr, k.strain_rate_max(L)) if every else s.cmpsr,
            e_bulk_viscous=s.e_bulk_viscous + dt_bar * p_bv,
            w_external=s.w_external + dw_ext,
            w_internal=s.w_internal + dt_bar * jnp.sum(f_int * vm),
            w_external_abs=s.w_external_abs + jnp.abs(dw_ext),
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
    half-step :math:`\tfrac12 m |v^{n-1/2}|^2` is off by O((ω Δt)²). (The adaptive
    step's stiffening ratio is not recorded: the loop takes it from the state at each
    chunk's start, :meth:`Solver.stiffening`.)
    """
    el = ph.element
    cu = k.corners(s.u, arr.conn)
    Hp, H, aux = el.gradients(arr.element, arr.B, cu)
    H, _, _, _, L = _kinematics(arr, H, k.corners(s.v, arr.conn), s.dt)
    Fp = _point_F(Hp)
    n_el, nq = ph.groups[-1].stop, el.n_points
    Vp = el.point_volumes(arr.element, arr.volume)
    scale = _point_scale(arr, el.n_points)
    if scale is not None:  # energies of the scaled rows: s times the material's density
        Vp = Vp * scale
    zero = jnp.zeros((), ph.dtype)
    e_el, diss = zero, {"damage": zero, "viscous": zero, "none": zero}
    eta_min, eta_sum, n_eta = jnp.ones((), ph.dtype), zero, 0
    groups = zip(ph.groups, _group_points(Fp, ph.groups, nq, n_el),
                 _group_points(Vp, ph.groups, nq, n_el), s.material, strict=True)  # fmt: skip
    for g, Fg, Vg, st in groups:
        w, d = _energies(g.material, Fg, st)
        e_el = e_el + jnp.sum(Vg * w)
        diss[g.dissipation] = diss[g.dissipation] + jnp.sum(Vg * d)
        soft = g.material.softening(st)
        if soft is not None:  # softening at the last step, per point
            eta = jnp.asarray(soft[0], ph.dtype)
            eta_min = jnp.minimum(eta_min, jnp.min(eta))
            eta_sum, n_eta = eta_sum + jnp.sum(eta), n_eta + eta.size
    return {
        "mps95": _percentile95(k.log_strain_max(H), brain_idx),
        "mpsr95": _percentile95(k.strain_rate_max(L), brain_idx),
        "eta_min": eta_min,
        "eta_mean": eta_sum / n_eta if n_eta else jnp.ones((), ph.dtype),
        "kinetic": 0.5 * jnp.sum(arr.mass * arr.free * s.v * v_next),
        "internal": e_el,
        "hourglass": jnp.sum(el.stabilisation_energy(arr.element, aux)),
        "bulk_viscous": s.e_bulk_viscous,
        "damage_dissipated": diss["damage"],
        "viscous_dissipated": diss["viscous"],
        "external_work": s.w_external,
        "internal_work": s.w_internal,
        "external_work_abs": s.w_external_abs,
    }
