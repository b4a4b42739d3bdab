"""The element formulation as one concept: what the solver needs of a hexahedron."""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

__all__ = ["Element", "Reference", "STABILISATIONS"]

#: The kinds of an element's stabilisation energy (:attr:`Element.stabilisation`).
STABILISATIONS = ("artificial", "physical", "none")


class Reference(NamedTuple):
    """Reference geometry every element shares (numpy, float64, sorted element order).

    What only some elements need (hourglass vectors, Gauss-point gradients) each
    element derives from it in :meth:`Element.prepare`.

    Attributes
    ----------
    B : ndarray (n_el, 8, 3)
        Flanagan–Belytschko uniform gradient (the volume average of ∂N_a/∂X), 1/m:
        the element's mean deformation gradient is F̄ = I + Σ_a u_a ⊗ B_a.
    volume : ndarray (n_el,)
        Reference volume, m³.
    X : ndarray (n_el, 8, 3)
        Reference corner coordinates, m.
    """

    B: np.ndarray
    volume: np.ndarray
    X: np.ndarray


@runtime_checkable
class Element(Protocol):
    r"""An 8-node hexahedron formulation for the explicit solver.

    All array methods are jnp-traceable and batched over a trailing element
    axis: corner arrays are corner-major ``(8, 3, n)``, tensors ``(3, 3, m)``.
    Integration-point quantities are point-major on that axis, ``m = n_points · n``
    (point q of element e at ``q·n + e``), so a material evaluates all points of
    all elements as one batch and keeps one state per point.

    Every element also provides the element-mean deformation gradient
    F̄ = I + ∂u/∂X with the uniform gradient B (exact volume average for any
    trilinear hexahedron): the solver's strain metrics (MPS, MPSR, CMPS), bulk
    viscosity and adaptive step use F̄, so they mean the same for every element.

    Attributes
    ----------
    name : str
        Registry name (``solver.element`` in a study).
    n_points : int
        Integration points that carry a material state.
    stabilisation : str
        What the energy of :meth:`stabilisation_energy` (the history's
        ``hourglass`` key) is: ``"artificial"`` (an hourglass-control energy with a
        user coefficient, not in the continuum), ``"physical"`` (the bending energy
        the element's enhanced strain field carries) or ``"none"`` (no hourglass
        modes, always 0). :data:`STABILISATIONS` lists them.

    Methods
    -------
    prepare(ref, shear_modulus, bulk_modulus) -> data
        Element constants from the reference geometry (numpy; a NamedTuple of
        arrays whose last axis is the element axis, or shared arrays for a
        uniform voxel mesh). ``shear_modulus``/``bulk_modulus`` (n_el,) in Pa.
    gradients(data, B, cu) -> (H_points (3, 3, m), H_mean (3, 3, n), aux)
        Displacement gradients at the points and the element mean, plus what
        ``forces`` and ``stabilisation_energy`` need again (aux, a pytree).
    forces(data, B, volume, cu, P, P_mean, aux) -> (8, 3, n)
        Corner forces (N) of the first Piola–Kirchhoff stresses ``P`` at the points
        plus an extra element-mean stress ``P_mean`` (bulk viscosity), and the
        stabilisation forces.
    stabilisation_energy(data, aux) -> (n,)
        Energy stored in the stabilisation, J (0 for an element without one).
    stiffness(data, B, volume, cu, lam, mu) -> (8, 3, n)
        Corner forces of the small-strain stiffness at u = 0 applied to ``cu``
        (isotropic λ, μ per element, Pa), for the stable-step estimate.
    stiffening(data, B, H, share) -> (n,)
        How much the element's critical frequency² has grown over the undeformed
        one, from the element-mean displacement gradient ``H`` (3, 3, n) (≥ 1 where
        it stiffens): the adaptive step is the reference step over √max_e.
        ``share`` (n,) is the part of each element's P-wave modulus that can
        stiffen in tension (:func:`headimpact.materials.tension_share`).
    point_volumes(data, volume) -> (m,)
        Volume (m³) each integration point stands for (they sum to the element's);
        the solver's per-element means of point quantities (η, W_dev,max) weight
        by them.
    """

    name: str
    n_points: int
    stabilisation: str

    def prepare(self, ref: Reference, shear_modulus: np.ndarray,
                bulk_modulus: np.ndarray) -> Any: ...  # fmt: skip

    def gradients(self, data: Any, B: Any, cu: Any) -> tuple[Any, Any, Any]: ...

    def forces(self, data: Any, B: Any, volume: Any, cu: Any, P: Any, P_mean: Any,
               aux: Any) -> Any: ...  # fmt: skip

    def stabilisation_energy(self, data: Any, aux: Any) -> Any: ...

    def stiffness(self, data: Any, B: Any, volume: Any, cu: Any, lam: Any, mu: Any) -> Any: ...

    def stiffening(self, data: Any, B: Any, H: Any, share: Any) -> Any: ...

    def point_volumes(self, data: Any, volume: Any) -> Any: ...
