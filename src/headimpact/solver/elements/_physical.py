r"""One-point hexahedron with physical (enhanced-strain) hourglass stabilisation.

The one-point mean-strain element of :class:`~headimpact.solver.elements.C3D8R`
with its hourglass stiffness taken from the material and the element geometry
instead of a user coefficient κ, after Puso (2000, doi:10.1002/1097-0207(20001120)
49:8<1029::AID-NME990>3.0.CO;2-3) and Belytschko & Bindeman (1993,
doi:10.1016/0045-7825(93)90124-G): the stabilisation energy is that of the
hourglass modes in the fully integrated element enriched with the nine
incompatible (enhanced-strain) modes :math:`1 - \xi_k^2` of Wilson / Taylor,
Beresford & Wilson (1976, doi:10.1002/nme.1620100602), condensed statically,

.. math::
    K_c = K_{uu} - K_{u\alpha} K_{\alpha\alpha}^{-1} K_{\alpha u},\qquad
    K_{hg} = \Psi^T K_c \Psi \quad (12 \times 12),\qquad
    E^{stab} = \tfrac12\, \hat q^T K_{hg}\, \hat q ,

with :math:`\Psi` the hourglass displacement modes :math:`h_\alpha/8` per direction
and :math:`\hat q_\alpha = \bar F^{-1} q_\alpha` the FB hourglass amplitudes
:math:`q_\alpha = \sum_a \gamma_{a\alpha} u_a` pulled back to the reference
configuration by the element-mean F̄ (so the energy is objective: a rotation of the
deformed element leaves q̂ unchanged). The forces are its exact gradient,

.. math::
    f_a = \sum_\alpha \gamma_{a\alpha}\, p_\alpha - T \bar B_a ,\qquad
    p_\alpha = \bar F^{-T} (K_{hg}\hat q)_\alpha ,\qquad
    T = \sum_\alpha p_\alpha \otimes \hat q_\alpha

(the second term from F̄'s dependence on u), so the energy balance closes.

The enhanced modes relax the parasitic shear and the lateral contraction of the
bending modes (h₁–h₃), so a parallelepiped is exact in pure bending for any
Poisson ratio, the incompressible limit included (tested: the block converges as
K/μ → ∞). The ξηζ modes (h₄) have a bilinear divergence that no enhanced mode can
relax: with the material's K they would lock, so their block uses the deviatoric
part of the elasticity only (K = 0). For a parallelepiped the two blocks do not
couple. A distorted element (smoothed interfaces, a resolved CSF layer) takes K_hg of
its centre parallelepiped, x̄ + J₀ ξ_a (Puso's expansion about the element centre):
on the distorted shape itself the bending modes keep a volume change that K locks.
The stabilisation material is the element's isotropic small-strain
elasticity at its initial (undamaged, instantaneous) moduli. No user parameter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from headimpact.solver import _kernel as k
from headimpact.solver.elements._c3d8r import corner_forces, gradient_and_modes
from headimpact.solver.elements._geometry import (
    GAUSS,
    HOURGLASS_BASE,
    XI,
    hourglass_vectors,
    point_gradients,
    shape_derivatives,
)
from headimpact.solver.elements._protocol import Reference

__all__ = ["PhysicalHex", "centre_parallelepiped", "hourglass_stiffness", "stabilisation_stiffness"]


class PhysicalData(NamedTuple):
    """Hourglass vectors γ ((8, 4) or (8, 4, n)) and stiffness K_hg ((12, 12) or (12, 12, n))."""

    gamma: Any
    K: Any


def _voigt_B(grad: np.ndarray) -> np.ndarray:
    """Small-strain Voigt matrix (n, 6, 3) of a gradient vector per element (n, 3).

    Rows xx, yy, zz, yz, xz, xy (engineering shear); columns the displacement direction.
    """
    n = grad.shape[0]
    B = np.zeros((n, 6, 3))
    gx, gy, gz = grad[:, 0], grad[:, 1], grad[:, 2]
    B[:, 0, 0], B[:, 1, 1], B[:, 2, 2] = gx, gy, gz
    B[:, 3, 1], B[:, 3, 2] = gz, gy
    B[:, 4, 0], B[:, 4, 2] = gz, gx
    B[:, 5, 0], B[:, 5, 1] = gy, gx
    return B


def _elasticity(lam: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Isotropic Voigt elasticity (n, 6, 6) for engineering shears."""
    n = len(lam)
    C = np.zeros((n, 6, 6))
    C[:, :3, :3] = lam[:, None, None]
    for i in range(3):
        C[:, i, i] += 2.0 * mu
        C[:, 3 + i, 3 + i] = mu
    return C


def hourglass_stiffness(X: np.ndarray, lam: np.ndarray, mu: np.ndarray) -> np.ndarray:
    r"""Enhanced-strain hourglass stiffness :math:`K_{hg}` (n, 12, 12) of hexahedra, N/m.

    Parameters
    ----------
    X : ndarray (n, 8, 3)
        Reference node coordinates, m.
    lam, mu : ndarray (n,)
        Lamé parameters of the stabilisation material, Pa.

    Returns
    -------
    ndarray (n, 12, 12)
        Index 3α + i: hourglass mode α (ηζ, ξζ, ξη, ξηζ), direction i.
    """
    X = np.asarray(X, dtype=float)
    n = len(X)
    G, detJ = point_gradients(X)  # (q, n, 8, 3), (q, n)
    J0 = np.einsum("eai,ak->eik", X, shape_derivatives(np.zeros(3)))
    det0 = np.linalg.det(J0)
    J0invT = np.transpose(np.linalg.inv(J0), (0, 2, 1))  # ∂ξ/∂X transposed: (e, i, k)
    C = _elasticity(lam, mu)
    Kuu, Kua, Kaa = np.zeros((n, 24, 24)), np.zeros((n, 24, 9)), np.zeros((n, 9, 9))
    for q, xi in enumerate(GAUSS):
        Bu = np.concatenate([_voigt_B(G[q, :, a]) for a in range(8)], axis=2)  # (n, 6, 24)
        Ba = []
        for kk in range(3):  # enhanced mode 1 − ξ_k², gradient with the centre Jacobian
            dphi = np.zeros(3)
            dphi[kk] = -2.0 * xi[kk]
            psi = np.einsum("eik,k->ei", J0invT, dphi) * (det0 / detJ[q])[:, None]
            Ba.append(_voigt_B(psi))
        Ba = np.concatenate(Ba, axis=2)  # (n, 6, 9): (mode k, direction i)
        w = detJ[q][:, None, None]
        CBu, CBa = C @ Bu, C @ Ba
        Kuu += w * np.transpose(Bu, (0, 2, 1)) @ CBu
        Kua += w * np.transpose(Bu, (0, 2, 1)) @ CBa
        Kaa += w * np.transpose(Ba, (0, 2, 1)) @ CBa
    Kc = Kuu - Kua @ np.linalg.solve(Kaa, np.transpose(Kua, (0, 2, 1)))
    Psi = np.zeros((24, 12))
    for a in range(8):
        for al in range(4):
            for i in range(3):
                Psi[3 * a + i, 3 * al + i] = HOURGLASS_BASE[a, al] / 8.0
    return np.einsum("ai,eab,bj->eij", Psi, Kc, Psi)


def centre_parallelepiped(X: np.ndarray) -> np.ndarray:
    r"""Corners (n, 8, 3) of each hexahedron's centre parallelepiped :math:`\bar x + J_0\,\xi_a`.

    :math:`\bar x` is the mean of the corners and :math:`J_0 = \partial x/\partial\xi` the
    Jacobian at the element centre. A parallelepiped is its own (to rounding).
    """
    X = np.asarray(X, dtype=float)
    J0 = np.einsum("eai,ak->eik", X, shape_derivatives(np.zeros(3)))
    return X.mean(axis=1)[:, None, :] + np.einsum("eik,ak->eai", J0, XI)


def stabilisation_stiffness(X: np.ndarray, bulk: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """K_hg (n, 12, 12): bending modes h₁–h₃ with (K, μ), the h₄ block deviatoric (K = 0).

    Evaluated on each element's centre parallelepiped (:func:`centre_parallelepiped`), as
    Puso (2000) expands the stabilisation about the element centre: the nine enhanced
    modes relax the bending modes' volume change exactly only there. On the distorted
    element itself the condensation leaves part of it, which the nearly incompressible
    tissue's K (10⁴–10⁶ μ) then stiffens: a smoothed or layer-resolved mesh locked
    (the smoothed torsion sphere at 10 mm read 17× its exact peak strain, 3.4× with this,
    hex8-sri 3.3×; ``benchmarks/NOTES.md``, "hex8-as on distorted elements"). Voxels
    are parallelepipeds and keep their K_hg.
    """
    bulk, mu = np.asarray(bulk, float), np.asarray(mu, float)
    X = centre_parallelepiped(X)
    full = hourglass_stiffness(X, bulk - 2.0 * mu / 3.0, mu)
    dev = hourglass_stiffness(X, -2.0 * mu / 3.0, mu)
    out = np.zeros_like(full)
    out[:, :9, :9] = full[:, :9, :9]
    out[:, 9:, 9:] = dev[:, 9:, 9:]
    return out


def _mat_vec(M, q):
    """M q_α per mode: M (3, 3, n), q (4, 3, n) → (4, 3, n)."""
    return jnp.stack([sum(M[i, j] * q[:, j] for j in range(3)) for i in range(3)], axis=1)


def _mat_T_vec(M, q):
    """Mᵀ q_α per mode."""
    return jnp.stack([sum(M[j, i] * q[:, j] for j in range(3)) for i in range(3)], axis=1)


def _apply_K(K, q):
    """K_hg q̂ for q (4, 3, n) → (4, 3, n) (K uniform (12, 12) or per element)."""
    n = q.shape[2]
    flat = q.reshape(12, n)
    out = K @ flat if K.ndim == 2 else jnp.einsum("ije,je->ie", K, flat)
    return out.reshape(4, 3, n)


@dataclass(frozen=True)
class PhysicalHex:
    """One-point hexahedron with physical (enhanced-strain) stabilisation, no user κ."""

    name = "hex8-as"
    n_points = 1
    stabilisation = "physical"  # the enhanced-strain bending energy

    def prepare(self, ref: Reference, shear_modulus, bulk_modulus) -> PhysicalData:
        """γ and K_hg from the reference geometry and each element's μ (and K if compressible)."""
        mu = np.asarray(shear_modulus, float)
        K = np.asarray(bulk_modulus, float)
        gam = hourglass_vectors(ref.X, ref.B)
        X = ref.X - ref.X[:, :1]  # translation-free: identical voxels compare equal
        shape_uniform = np.allclose(X, X[:1], rtol=1e-9, atol=1e-9 * np.abs(X).max())
        if shape_uniform:  # one geometry: one K_hg per distinct stabilisation material
            pairs, index = np.unique(np.stack([K, mu], axis=1), axis=0, return_inverse=True)
            Kp = stabilisation_stiffness(np.repeat(X[:1], len(pairs), axis=0), pairs[:, 0],
                                         pairs[:, 1])  # fmt: skip
            if len(pairs) == 1:
                return PhysicalData(gam[0], Kp[0])
            return PhysicalData(gam[0], np.transpose(Kp[index.ravel()], (1, 2, 0)))
        Ke = stabilisation_stiffness(ref.X, K, mu)
        return PhysicalData(np.transpose(gam, (1, 2, 0)), np.transpose(Ke, (1, 2, 0)))

    def gradients(self, data, B, cu):
        """H at the one point (= the element mean) and the pulled-back hourglass amplitudes."""
        H, q = gradient_and_modes(cu, B, data.gamma)
        cof, J = k.cofactor(H + jnp.eye(3, dtype=H.dtype)[:, :, None])
        FinvT = cof / J  # F̄^{-T}
        qh = _mat_T_vec(FinvT, q)  # F̄^{-1} q
        return H, H, (qh, FinvT, _apply_K(data.K, qh))

    def forces(self, data, B, volume, cu, P, P_mean, aux):
        """V (P + P_mean) B_a plus γ_aα p_α − T B_a (the exact gradient of the energy)."""
        qh, FinvT, Kq = aux
        p = _mat_vec(FinvT, Kq)
        T = jnp.stack([jnp.stack([jnp.sum(p[:, i] * qh[:, j], axis=0) for j in range(3)])
                       for i in range(3)])  # fmt: skip
        ones = jnp.ones_like(volume)
        return corner_forces(P + P_mean - T / volume, volume, B, p, data.gamma, ones)

    def stabilisation_energy(self, data, aux):
        """½ q̂ᵀ K_hg q̂ per element, J."""
        qh, _, Kq = aux
        return 0.5 * jnp.sum(qh * Kq, axis=(0, 1))

    def stiffness(self, data, B, volume, cu, lam, mu):
        """Small strain at u = 0: the one-point stiffness plus γ K_hg γᵀ (R = I)."""
        H, q = gradient_and_modes(cu, B, data.gamma)
        sig = k.linear_stress(H, lam, mu)
        return corner_forces(sig, volume, B, _apply_K(data.K, q), data.gamma,
                             jnp.ones_like(volume))  # fmt: skip

    def stiffening(self, data, B, H, share):
        """The one-point bound (:func:`~headimpact.solver._kernel.stiffening` of the mean H)."""
        return k.stiffening(H, B, share)

    def point_volumes(self, data, volume):
        """One point: the element volume."""
        return volume
