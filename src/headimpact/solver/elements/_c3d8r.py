r"""C3D8R: one-point hexahedron with Flanagan–Belytschko stiffness hourglass control.

The element of the paper (Abaqus C3D8R). Uniform gradient (one point, the
element mean), hourglass control in the stiffness form on the displacement,

.. math::
    q_{\alpha i} = \sum_a \gamma_{a\alpha} u_{ai},\qquad
    f^{hg}_{ai} = k \sum_\alpha \gamma_{a\alpha} q_{\alpha i},\qquad
    k = \kappa\,\mu\,V\,(B\!:\!B)/8,\qquad E^{hg} = \tfrac12 k \sum_{\alpha i} q_{\alpha i}^2

with γ orthogonal to all linear fields, so the hourglass force of a total-Lagrangian
element is objective under any rigid rotation (Flanagan & Belytschko 1981,
doi:10.1002/nme.1620170504). κ (default :data:`DEFAULT_HOURGLASS` = 0.1) is a
user choice: on coarse meshes it is a first-order modelling choice (SPEC §7).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from headimpact.errors import ParameterError
from headimpact.solver import _kernel as k
from headimpact.solver.elements._geometry import hourglass_vectors
from headimpact.solver.elements._protocol import Reference

__all__ = ["C3D8R", "DEFAULT_HOURGLASS", "hourglass_modes", "gradient_and_modes",
           "corner_forces"]  # fmt: skip

#: Default Flanagan–Belytschko hourglass stiffness coefficient κ in
#: k_e = κ μ V_e (B:B) / 8. κ = 2/9 would equal the fully integrated shear stiffness
#: of the isochoric mode of a cube; 0.1 is half of it, stiff enough to keep
#: hourglass energy small, soft enough not to lock.
DEFAULT_HOURGLASS = 0.1


class C3D8RData(NamedTuple):
    """Element constants: hourglass vectors ((8, 4) uniform or (8, 4, n)) and k (n,) N/m."""

    gamma: Any
    k_hg: Any


def hourglass_modes(c, gamma):
    r"""Hourglass amplitudes :math:`q_{\alpha i} = \sum_a \gamma_{a\alpha} c_{ai}`, (4, 3, n_el)."""
    if gamma.ndim == 2:
        return (gamma.T @ c.reshape(8, -1)).reshape(4, 3, c.shape[2])
    return jnp.stack([sum(c[a] * gamma[a, al][None] for a in range(8)) for al in range(4)])


def gradient_and_modes(c, B, gamma):
    """:func:`~headimpact.solver._kernel.gradient` and :func:`hourglass_modes` of one corner array.

    On a uniform mesh one matrix product ``[B γ]ᵀ c`` (7 × 8 by 8 × 3 n_el)
    reads the corner array once for both.
    """
    if B.ndim == 2 and gamma.ndim == 2:
        n = c.shape[2]
        out = (jnp.concatenate([B, gamma], axis=1).T @ c.reshape(8, -1)).reshape(7, 3, n)
        return jnp.transpose(out[:3], (1, 0, 2)), out[3:]
    return k.gradient(c, B), hourglass_modes(c, gamma)


def corner_forces(P, volume, B, q, gamma, k_hg):
    r"""Resisting corner forces :math:`f_a = V P B_a + k \sum_\alpha \gamma_{a\alpha} q_\alpha`.

    Returns a corner-major array (8, 3, n_el). On a uniform mesh both terms are
    one matrix product ``[B γ] [V Pᵀ; k q]`` (8 × 7 by 7 × 3 n_el), so no
    elementwise pass over the 24 n_el corner forces is needed.
    """
    n = P.shape[2]
    if B.ndim == 2 and gamma.ndim == 2:
        rhs = jnp.concatenate([volume * jnp.transpose(P, (1, 0, 2)), k_hg * q], axis=0)
        W = jnp.concatenate([B, gamma], axis=1)
        return (W @ rhs.reshape(7, -1)).reshape(8, 3, n)
    f = k.stress_forces(P, volume, B)
    if gamma.ndim == 2:
        hg = (gamma @ q.reshape(4, -1)).reshape(8, 3, n)
    else:
        hg = jnp.stack([sum(q[al] * gamma[a, al][None] for al in range(4)) for a in range(8)])
    return f + k_hg * hg


@dataclass(frozen=True)
class C3D8R:
    """One-point hexahedron with FB stiffness hourglass control (the default, the paper's).

    Parameters
    ----------
    hourglass : float
        κ ≥ 0 in k = κ μ V (B:B)/8 (dimensionless), default 0.1.
    """

    hourglass: float = DEFAULT_HOURGLASS

    name = "c3d8r"
    n_points = 1
    stabilisation = "artificial"  # κ's energy, not the continuum's

    def __post_init__(self) -> None:
        if not (np.isfinite(self.hourglass) and self.hourglass >= 0):
            raise ParameterError("hourglass", self.hourglass, "a finite value ≥ 0")

    def prepare(self, ref: Reference, shear_modulus, bulk_modulus) -> C3D8RData:
        """Hourglass vectors and stiffnesses k = κ μ V (B:B)/8 (N/m)."""
        BB = np.einsum("eai,eai->e", ref.B, ref.B)
        k_hg = self.hourglass * np.asarray(shear_modulus) * ref.volume * BB / 8.0
        gam = hourglass_vectors(ref.X, ref.B)
        uniform = np.allclose(gam, gam[:1], rtol=1e-9, atol=1e-9)
        return C3D8RData(gam[0] if uniform else np.transpose(gam, (1, 2, 0)), k_hg)

    def gradients(self, data, B, cu):
        """H at the one point (= the element mean) and the hourglass amplitudes q."""
        H, q = gradient_and_modes(cu, B, data.gamma)
        return H, H, q

    def forces(self, data, B, volume, cu, P, P_mean, q):
        """V (P + P_mean) B_a plus the hourglass forces k γ q."""
        return corner_forces(P + P_mean, volume, B, q, data.gamma, data.k_hg)

    def stabilisation_energy(self, data, q):
        """Hourglass energy ½ k Σ q² per element, J."""
        return 0.5 * data.k_hg * jnp.sum(q * q, axis=(0, 1))

    def stiffness(self, data, B, volume, cu, lam, mu):
        """Small-strain stiffness at u = 0: σ = λ tr ε I + 2 μ ε at the point, plus k γ q."""
        H, q = gradient_and_modes(cu, B, data.gamma)
        sig = k.linear_stress(H, lam, mu)
        return corner_forces(sig, volume, B, q, data.gamma, data.k_hg)

    def stiffening(self, data, B, H, share):
        """The one-point bound (:func:`~headimpact.solver._kernel.stiffening` of the mean H)."""
        return k.stiffening(H, B, share)

    def point_volumes(self, data, volume):
        """One point: the element volume."""
        return volume
