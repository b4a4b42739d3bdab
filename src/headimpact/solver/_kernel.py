"""Pure per-step element kernels (jnp, component-major layout).

Node fields are ``(3, n_nodes)``; element quantities are ``(3, 3, n_el)`` or
``(n_el,)``, so every elementwise operation is contiguous over elements.
"""

from __future__ import annotations

from functools import cache

import jax.numpy as jnp
import numpy as np

__all__ = [
    "corners",
    "gradient",
    "cofactor",
    "sym_max_eig",
    "log_strain_max",
    "stiffening",
    "strain_rate_max",
    "bulk_viscous_length",
    "bulk_viscous_stress",
    "stress_forces",
    "linear_stress",
    "assemble",
]


def corners(field, conn):
    """Gather a node field (3, n_nodes) to the element corners, corner-major (8, 3, n_el).

    One flat gather (index ``i * n_nodes + node``): the result is already laid
    out as the (8, 3 n_el) matrix that the uniform-mesh matrix products read, so
    no transposing copy follows (≈ 25 % of the step on XLA:CPU before).
    """
    n_nodes = field.shape[1]
    idx = conn[:, None, :] + (jnp.arange(3, dtype=conn.dtype) * n_nodes)[None, :, None]
    return jnp.take(field.reshape(-1), idx)


def gradient(c, B):
    r"""Displacement (or velocity) gradient :math:`H_{ij} = \sum_a c_{ai} B_{aj}`, (3, 3, n_el).

    ``c`` is corner-major (8, 3, n_el). A uniform mesh (B of shape (8, 3))
    contracts with one matrix product :math:`B^T c` giving :math:`H^T` as
    (3, 3 n_el); a general mesh (B of shape (8, 3, n_el)) sums the 8 corners
    elementwise.
    """
    if B.ndim == 2:
        n = c.shape[2]
        return jnp.transpose((B.T @ c.reshape(8, -1)).reshape(3, 3, n), (1, 0, 2))
    return sum(c[a][:, None, :] * B[a][None, :, :] for a in range(8))


def cofactor(F):
    """Cofactor ``cof = J F^{-T}`` and ``J = det F`` of F (3, 3, n_el)."""
    a, b, c = F[0, 0], F[0, 1], F[0, 2]
    d, e, f = F[1, 0], F[1, 1], F[1, 2]
    g, h, i = F[2, 0], F[2, 1], F[2, 2]
    cof = jnp.stack(
        [
            jnp.stack([e * i - f * h, f * g - d * i, d * h - e * g]),
            jnp.stack([c * h - b * i, a * i - c * g, b * g - a * h]),
            jnp.stack([b * f - c * e, c * d - a * f, a * e - b * d]),
        ]
    )
    J = a * cof[0, 0] + b * cof[0, 1] + c * cof[0, 2]
    return cof, J


@cache
def _third_angle_poly(degree: int) -> tuple[float, ...]:
    r"""Monomial coefficients (in :math:`x = 2t - 1`) of :math:`\cos(\tfrac23\arccos t)` on [0, 1].

    Chebyshev interpolant in float64. With :math:`t = \sqrt{(1 + r)/2}` this is
    :math:`\cos(\tfrac13\arccos r)`, the trigonometric factor of the closed-form
    eigenvalue, which is analytic in t on [0, 1] (its only branch point is t = −1),
    so the interpolant converges geometrically: max error 2.6e-8 at degree 7,
    3.7e-15 at degree 16 (``tests/test_solver_kernel.py`` checks it).
    """
    x = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))
    f = np.cos(2.0 / 3.0 * np.arccos(0.5 * (x + 1.0)))
    cheb = np.polynomial.chebyshev.chebfit(x, f, degree)
    return tuple(float(c) for c in np.polynomial.chebyshev.cheb2poly(cheb))


def sym_max_eig(a11, a22, a33, a12, a13, a23):
    r"""Largest eigenvalue of symmetric 3×3 matrices (closed form, Smith 1961).

    doi:10.1145/355578.366316: :math:`\lambda_{max} = q + 2p\cos(\tfrac13\arccos r)`.
    The factor :math:`\cos(\tfrac13\arccos r)` is evaluated as a polynomial in
    :math:`\sqrt{(1 + r)/2}` (:func:`_third_angle_poly`, degree 7 in float32, 16 in
    float64, both below the dtype's rounding) instead of ``arccos`` and ``cos``:
    the two running maxima of every step were ≈ 20 % of the step on XLA:CPU with
    the trigonometric functions (benchmarks/NOTES.md). Arguments are the six
    components, each (n,).
    """
    q = (a11 + a22 + a33) / 3.0
    b11, b22, b33 = a11 - q, a22 - q, a33 - q
    off = a12 * a12 + a13 * a13 + a23 * a23
    # p² floored at tiny^(2/3): p³ stays a normal number (no 0/0 → NaN) and the
    # error 2p is far below the dtype's resolution of q.
    floor = float(jnp.finfo(q.dtype).tiny) ** (2.0 / 3.0)
    p2 = jnp.maximum((b11 * b11 + b22 * b22 + b33 * b33 + 2.0 * off) / 6.0, floor)
    p = jnp.sqrt(p2)
    det = (
        b11 * (b22 * b33 - a23 * a23)
        - a12 * (a12 * b33 - a23 * a13)
        + a13 * (a12 * a23 - b22 * a13)
    )
    r = jnp.clip(det / (2.0 * p * p2), -1.0, 1.0)
    x = 2.0 * jnp.sqrt(0.5 + 0.5 * r) - 1.0
    coef = _third_angle_poly(7 if jnp.finfo(q.dtype).bits <= 32 else 16)
    c = jnp.full_like(x, coef[-1])
    for a in coef[-2::-1]:
        c = c * x + a
    return q + 2.0 * p * c


def log_strain_max(H):
    r"""Maximum principal logarithmic strain :math:`\tfrac12\ln\lambda_{max}(FF^T)`, (n_el,).

    Written as ``½ log1p(λmax(H + Hᵀ + H Hᵀ))`` with ``H = F − I`` so that small
    strains keep full relative precision in float32.
    """

    def s(i, j):
        return H[i, j] + H[j, i] + H[i, 0] * H[j, 0] + H[i, 1] * H[j, 1] + H[i, 2] * H[j, 2]

    lam = sym_max_eig(s(0, 0), s(1, 1), s(2, 2), s(0, 1), s(0, 2), s(1, 2))
    return 0.5 * jnp.log1p(lam)


def stiffening(H, B, share):
    r"""How much stiffer each element is than undeformed, for the stable step, (n_el,).

    The largest eigenvalue of a one-point hexahedron's dilatational stiffness is
    :math:`V K \sum_a |F^{-T} B_a|^2 = V K\,\mathrm{tr}(C^{-1} M)` with
    :math:`M = \sum_a B_a \otimes B_a` (the bulk term of the tangent at J ≈ 1), so
    its frequency² grows by :math:`r_v = \mathrm{tr}(C^{-1}M)/\mathrm{tr}\,M` when the
    element is compressed, or when a thin element tilts; a St Venant–Kirchhoff
    membrane stiffens in tension instead, as :math:`r_t = \mathrm{tr}(CM)/\mathrm{tr}\,M`.
    With s = ``share`` (n_el,) the part of the element's P-wave modulus that can
    stiffen like the second (:func:`headimpact.materials.tension_share`: 1 for
    St Venant–Kirchhoff, the deviatoric share 4μ/3 / (K + 4μ/3) for a decoupled
    hyperelastic material),

    .. math:: r = (1 - s)\,r_v\,\max\!\left(1,\; J^2 + 2J|J - 1|\right)
              + s\,\max(r_v, r_t)\,\bar I_1/3,\qquad \bar I_1 = J^{-2/3}\,\mathrm{tr}\,C.

    The volumetric factor is that of :math:`W_{vol} = \tfrac K2 (J-1)^2` away from
    J = 1 (its reference stiffness :math:`p'\,(\mathrm{cof}:G)^2` carries J², the
    pressure p = K(J − 1) adds an initial-stress stiffness ≤ 2|p| J); Ī₁/3 ≥ 1
    covers the growth of a neo-Hookean isochoric tangent. r = 1 undeformed. A thin
    row sheared along its plane has r_t ≈ 1 + γ² but r_v ≈ 1, so the nearly
    incompressible CSF (s ≈ 10⁻⁴) keeps its step there (with s = 1 for every
    element, the bound before the share, it set the step of a resolved CSF layer).
    Scaling the assembled critical frequency by :math:`\sqrt{\max_e r_e}` is
    conservative: a mode localised on one stiffened element has about 1/8 of the
    element's own bound (its nodes carry the mass of eight elements).
    """
    F = H + jnp.eye(3, dtype=H.dtype)[:, :, None]
    cof, J = cofactor(F)
    if B.ndim == 2:
        M = B.T @ B
        M = M[:, :, None]
    else:
        M = sum(B[a][:, None, :] * B[a][None, :, :] for a in range(8))
    trM = M[0, 0] + M[1, 1] + M[2, 2]
    inv = sum((cof[k, i] * cof[k, j]) * M[i, j] for i in range(3) for j in range(3)
              for k in range(3)) / (J * J) / trM  # fmt: skip
    fwd = sum((F[k, i] * F[k, j]) * M[i, j] for i in range(3) for j in range(3)
              for k in range(3)) / trM  # fmt: skip
    trC = sum(F[k, i] * F[k, i] for i in range(3) for k in range(3))
    iso = trC / (3.0 * jnp.cbrt(J * J))
    vol = jnp.maximum(1.0, J * J + 2.0 * jnp.abs(J) * jnp.abs(J - 1.0))
    return (1.0 - share) * inv * vol + share * jnp.maximum(inv, fwd) * iso


def velocity_gradient(Fdot, cof, J):
    r"""Spatial velocity gradient :math:`L = \dot F F^{-1}`, (3, 3, n_el)."""
    rJ = 1.0 / J
    return jnp.stack(
        [
            jnp.stack([sum(Fdot[i, k] * cof[j, k] for k in range(3)) * rJ for j in range(3)])
            for i in range(3)
        ]
    )


def strain_rate_max(L):
    r"""Maximum principal strain rate :math:`\lambda_{max}(\operatorname{sym} L)` in 1/s."""
    return sym_max_eig(
        L[0, 0], L[1, 1], L[2, 2],
        0.5 * (L[0, 1] + L[1, 0]), 0.5 * (L[0, 2] + L[2, 0]), 0.5 * (L[1, 2] + L[2, 1]),
    )  # fmt: skip


def bulk_viscous_length(cof, J, metric):
    r"""Current characteristic length of each element for the bulk viscosity, m, (n_el,).

    .. math:: L_e = \sqrt{3/2}\,/\,|g|,\qquad
              |g|^2 = \sum_a |F^{-T} B_a|^2 = C^{-1} : M,\qquad M = \sum_a B_a \otimes B_a

    with ``metric`` the six components (xx, yy, zz, xy, xz, yz) of the reference M
    (1/m², (6, n_el)) and ``cof`` = J F^{-T}, so :math:`C^{-1} = \mathrm{cof}^T\mathrm{cof}/J^2`.
    :math:`|g|` is the spatial gradient of the element's dilatational mode: L_e is the
    side of a cube of the same |g|, so an undeformed cube has L_e = h = V^{1/3}, a thin
    element about √3 times its thickness, and a sheared thin element its current one.
    The linear bulk viscosity's damping ratio in the element's dilatational mode is then
    √3 b₁ whatever its shape or deformation (a length fixed at V^{1/3} of the reference
    made it grow as √r_e in a thin, sheared CSF row: ξ ≈ 1.5–6.8 at the pulse peak of the
    faired 4 mm head, whose damped stability limit then set the step; ``benchmarks/NOTES.md``).
    This is the current, updated-Lagrangian length of the explicit codes (Abaqus Analysis
    User's Guide, "Bulk viscosity"; LS-DYNA Theory Manual, §18 "Artificial bulk viscosity").
    """
    m = metric
    g2 = 0.0
    for i, j, w, x in ((0, 0, 1.0, 0), (1, 1, 1.0, 1), (2, 2, 1.0, 2),
                       (0, 1, 2.0, 3), (0, 2, 2.0, 4), (1, 2, 2.0, 5)):  # fmt: skip
        cinv = cof[0, i] * cof[0, j] + cof[1, i] * cof[1, j] + cof[2, i] * cof[2, j]
        g2 = g2 + w * cinv * m[x]
    return jnp.sqrt(1.5 * J * J / g2)


def bulk_viscous_stress(trL, rho_c, length, b1, b2):
    r"""Abaqus bulk-viscosity pressure term (Cauchy, isotropic) in Pa, (n_el,).

    .. math::
        \sigma_{bv} = \rho L_e \dot\varepsilon_v
            \left(b_1 c_d + b_2^2 L_e \max(-\dot\varepsilon_v, 0)\right)

    with :math:`\dot\varepsilon_v = \operatorname{tr} L`, ``rho_c`` (n_el, 2) each element's
    density and wave speed and ``length`` its current L_e (:func:`bulk_viscous_length`);
    the quadratic term acts in compression only (Abaqus Analysis User's Guide, "Bulk
    viscosity").
    """
    rho, c = rho_c[:, 0], rho_c[:, 1]
    return rho * length * trL * (b1 * c + b2 * b2 * length * jnp.maximum(-trL, 0.0))


def stress_forces(P, volume, B):
    r"""Corner forces :math:`f_{ai} = V \sum_J P_{iJ} B_{aJ}` of a stress (3, 3, n), (8, 3, n)."""
    n = P.shape[2]
    if B.ndim == 2:
        PT = jnp.transpose(P, (1, 0, 2)).reshape(3, -1)  # [j, (i, e)]
        return volume * (B @ PT).reshape(8, 3, n)
    # explicit sum over j: XLA:CPU reductions over a middle axis are slow
    return jnp.stack(
        [volume * (P[:, 0] * B[a, 0] + P[:, 1] * B[a, 1] + P[:, 2] * B[a, 2]) for a in range(8)]
    )


def linear_stress(H, lam, mu):
    r"""Small-strain isotropic stress :math:`\lambda\,\mathrm{tr}(\varepsilon) I + 2\mu\varepsilon`.

    ``H`` (3, 3, n) displacement gradient; λ, μ (n,) in Pa.
    """
    eps = 0.5 * (H + jnp.swapaxes(H, 0, 1))
    tr = eps[0, 0] + eps[1, 1] + eps[2, 2]
    return 2.0 * mu * eps + lam * tr * jnp.eye(3, dtype=H.dtype)[:, :, None]


def assemble(fc, incidence):
    """Node-centric gather of corner forces (8, 3, n_el) to the nodes, (3, n_nodes).

    ``incidence`` (K, n_nodes) holds flat indices ``a * 3 n_el + e`` (component
    0); the pad value ``24 n_el`` is out of range for every component and reads 0.
    """
    n = fc.shape[2]
    flat = fc.reshape(-1)
    K = incidence.shape[0]
    return jnp.stack(
        [
            sum(jnp.take(flat, incidence[k] + i * n, mode="fill", fill_value=0) for k in range(K))
            for i in range(3)
        ]
    )
