r"""Selectively reduced 8-point hexahedron (F-bar): the reference element, no hourglass modes.

The deviatoric response is integrated at the 2×2×2 Gauss points and the
volumetric response at the element mean, by evaluating the material at the
F-bar deformation gradient of each point (de Souza Neto et al. 1996,
doi:10.1016/0020-7683(96)00015-6):

.. math::
    \bar F_q = \left(\frac{\bar J}{J_q}\right)^{1/3} F_q ,\qquad
    \bar J = \det\Big(I + \sum_a u_a \otimes \bar B_a\Big)

(F_q at point q, :math:`\bar B` the uniform gradient). For a decoupled material
:math:`W = W_{dev}(F^*) + W_{vol}(J)` the isochoric part of :math:`\bar F_q` is
that of :math:`F_q` and its determinant is :math:`\bar J`: deviatoric stress at
the points, volumetric at the centre, each point with its own material state
(Mullins memory per point). The nodal forces are the exact gradient of
:math:`\sum_q w_q W(\bar F_q)`:

.. math::
    f_a = \sum_q w_q \alpha_q\Big[P_q - \tfrac13 (P_q\!:\!F_q) F_q^{-T}\Big] G_{qa}
        + \Big[\sum_q \tfrac13 w_q \alpha_q (P_q\!:\!F_q)\Big] \bar F^{-T} \bar B_a

with :math:`\alpha_q = (\bar J/J_q)^{1/3}`, :math:`P_q = P(\bar F_q)`,
:math:`G_{qa} = \partial N_a/\partial X` at point q and :math:`w_q` its volume.
Full rank for deviatoric deformations (no hourglass modes, no stabilisation),
free of volumetric locking; element metrics use the element-mean F like every
element (:class:`~headimpact.solver.elements.Element`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from headimpact.solver import _kernel as k
from headimpact.solver.elements._geometry import point_gradients
from headimpact.solver.elements._protocol import Reference

__all__ = ["SRI"]

NQ = 8


class SRIData(NamedTuple):
    """Point gradients G (8 points, 8 nodes, 3[, n]) 1/m and point volumes w (8[, n]) m³."""

    G: Any
    w: Any


def _point_gradients(G, cu):
    """H at the 8 points, point-major (3, 3, 8 n), from corner values (8, 3, n)."""
    n = cu.shape[2]
    if G.ndim == 3:  # uniform mesh: one (24 × 8) matrix product
        M = jnp.transpose(G, (0, 2, 1)).reshape(3 * NQ, 8)  # [(q, J), a]
        H = (M @ cu.reshape(8, -1)).reshape(NQ, 3, 3, n)  # [q, J, i, e]
        return jnp.transpose(H, (2, 1, 0, 3)).reshape(3, 3, NQ * n)
    H = jnp.einsum("aie,qaje->ijqe", cu, G)
    return H.reshape(3, 3, NQ * n)


def _point_forces(G, Q, n):
    """Σ_q Q_q G_qa: corner forces (8, 3, n) of point stresses Q (3, 3, 8 n) (volume in Q)."""
    Qq = Q.reshape(3, 3, NQ, n)
    if G.ndim == 3:
        W = jnp.transpose(G, (1, 0, 2)).reshape(8, 3 * NQ)  # [a, (q, J)]
        rhs = jnp.transpose(Qq, (2, 1, 0, 3)).reshape(3 * NQ, 3 * n)  # [(q, J), (i, e)]
        return (W @ rhs).reshape(8, 3, n)
    return jnp.einsum("ijqe,qaje->aie", Qq, G)


def _tile(x):
    """A per-element (n,) array repeated for the 8 points, point-major (8 n,)."""
    return jnp.tile(x, NQ)


def _point_volumes(data, n):
    w = data.w
    if w.ndim == 1:
        return jnp.repeat(w, n)
    return w.reshape(-1)


@dataclass(frozen=True)
class SRI:
    """Selectively reduced (F-bar) 8-point hexahedron: the locking-free reference element."""

    name = "hex8-sri"
    n_points = NQ
    stabilisation = "none"  # no hourglass modes

    def prepare(self, ref: Reference, shear_modulus, bulk_modulus) -> SRIData:
        """Gradients and volumes of the 2×2×2 Gauss points (one shared set on a voxel mesh)."""
        G, detJ = point_gradients(ref.X)  # (q, e, a, J), (q, e)
        uniform = np.allclose(G, G[:, :1], rtol=1e-9, atol=1e-9 * np.abs(G).max()) and (
            np.allclose(detJ, detJ[:, :1], rtol=1e-9)
        )
        if uniform:
            return SRIData(G[:, 0], detJ[:, 0])
        return SRIData(np.transpose(G, (0, 2, 3, 1)), detJ)

    def gradients(self, data, B, cu):
        """F-bar gradients F̄_q − I at the points, the element mean H and what forces need."""
        H = k.gradient(cu, B)
        eye = jnp.eye(3, dtype=cu.dtype)[:, :, None]
        Fq = _point_gradients(data.G, cu) + eye
        cof_q, Jq = k.cofactor(Fq)
        cof_m, Jm = k.cofactor(H + eye)
        alpha = jnp.cbrt(_tile(Jm) / Jq)
        return alpha * Fq - eye, H, (Fq, cof_q, Jq, alpha, cof_m, Jm)

    def forces(self, data, B, volume, cu, P, P_mean, aux):
        """Exact gradient of Σ_q w_q W(F̄_q), plus V P_mean B̄ (bulk viscosity, at the centre)."""
        Fq, cof_q, Jq, alpha, cof_m, Jm = aux
        n = cu.shape[2]
        wa = _point_volumes(data, n) * alpha
        pf = (P[0, 0] * Fq[0, 0] + P[0, 1] * Fq[0, 1] + P[0, 2] * Fq[0, 2]
              + P[1, 0] * Fq[1, 0] + P[1, 1] * Fq[1, 1] + P[1, 2] * Fq[1, 2]
              + P[2, 0] * Fq[2, 0] + P[2, 1] * Fq[2, 1] + P[2, 2] * Fq[2, 2]) / 3.0  # fmt: skip
        Q = wa * (P - (pf / Jq) * cof_q)
        S = jnp.sum((wa * pf).reshape(NQ, n), axis=0)
        T = (S / Jm) * cof_m + volume * P_mean
        ones = jnp.ones_like(volume)
        return _point_forces(data.G, Q, n) + k.stress_forces(T, ones, B)

    def stabilisation_energy(self, data, aux):
        """No stabilisation: zero."""
        return jnp.zeros_like(aux[5])

    def stiffness(self, data, B, volume, cu, lam, mu):
        """Small-strain B-bar stiffness: deviatoric at the points, volumetric at the centre."""
        n = cu.shape[2]
        Hq = _point_gradients(data.G, cu)
        H0 = k.gradient(cu, B)
        tr0 = H0[0, 0] + H0[1, 1] + H0[2, 2]
        trq = Hq[0, 0] + Hq[1, 1] + Hq[2, 2]
        eye = jnp.eye(3, dtype=cu.dtype)[:, :, None]
        eps = 0.5 * (Hq + jnp.swapaxes(Hq, 0, 1)) + ((_tile(tr0) - trq) / 3.0) * eye
        tr = eps[0, 0] + eps[1, 1] + eps[2, 2]
        sig = 2.0 * _tile(mu) * eps + _tile(lam) * tr * eye
        w = _point_volumes(data, n)
        p3 = (sig[0, 0] + sig[1, 1] + sig[2, 2]) / 3.0
        Q = w * (sig - p3 * eye)
        T = jnp.sum((w * p3).reshape(NQ, n), axis=0) * eye
        return _point_forces(data.G, Q, n) + k.stress_forces(T, jnp.ones_like(volume), B)

    def stiffening(self, data, B, H, share):
        r"""The one-point bound of the mean H, :func:`~headimpact.solver._kernel.stiffening`.

        The same bound as the one-point elements, and this element's own for the
        part that sets the step: its volumetric response is integrated at the
        centre with :math:`\bar F` and :math:`\bar B`, exactly as in the one-point
        element, and for the brain (K/μ ≈ 10⁵) the dilatational frequency is the
        highest by far. The point gradients differ from the mean only in the
        bending (hourglass) modes, where they enter through the deviatoric terms
        (∝ μ ≪ K); a per-point bound would also change the adaptive step of every
        existing hex8-sri run. The safety factor covers the remainder.
        """
        return k.stiffening(H, B, share)

    def point_volumes(self, data, volume):
        """The Gauss points' volumes det J_q (point-major), m³."""
        return _point_volumes(data, volume.shape[0])
