"""The material interface shared by every constitutive model.

A material is a frozen (hashable) dataclass of Python floats, so it can be a
static argument of a jitted function. Its methods are pure point functions,
vectorised over any leading batch shape ``(...)`` of integration points.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Protocol, runtime_checkable

import jax.numpy as jnp

from headimpact.errors import InputError, ParameterError

__all__ = [
    "Material",
    "AbaqusMaterial",
    "Hyperelastic",
    "Wrapper",
    "DISSIPATION_KINDS",
    "kinematics",
    "check_positive",
    "dev",
    "tension_share",
]

State = Any  # a pytree of arrays with leading batch shape (...)


@runtime_checkable
class Material(Protocol):
    """What the solver needs of a constitutive model.

    Methods
    -------
    init_state(shape, dtype) -> State
        Internal variables at the undeformed start, leaves of shape ``shape + ...``.
    stress(F, state, dt) -> (P, new_state)
        First Piola–Kirchhoff stress (Pa), shape ``(..., 3, 3)``, at deformation
        gradient ``F`` reached after a time increment ``dt`` (s) from ``state``.
    strain_energy(F, state) -> W
        Stored (recoverable) energy density in J/m³, shape ``(...)``.
    dissipated_energy(state) -> D
        Energy density dissipated so far (damage, viscosity) in J/m³, shape ``(...)``.
    wave_speed() -> float
        Dilatational wave speed √((K + 4μ/3)/ρ) in m/s, for the stable time step.
    at_rest(state) -> State
        The state once the point has come to rest undeformed after a long rest,
        its memory kept (Mullins: W_max; Prony: branches relaxed). Identity for a
        model without internal variables.
    softening(state) -> (η, W_dev,max) or None
        Damage state per point for the outputs (η = 1 undamaged); ``None`` for a
        model without softening.
    with_bulk_modulus(K) -> Material
        The same model with bulk modulus K (Pa) and every other parameter kept
        (the shear response unchanged): used to cap the dilatational wave speed.
    abaqus_keywords() -> list[str]
        Optional (:class:`AbaqusMaterial`): the lines of its Abaqus material card,
        needed only to write ``head.inp``.

    Attributes
    ----------
    density, shear_modulus, bulk_modulus : float
        ρ (kg/m³), initial shear modulus μ and bulk modulus K (Pa).
    dissipation : str
        Where the model's ``dissipated_energy`` goes in the energy balance:
        ``"none"``, ``"damage"`` or ``"viscous"``.
    rigid : bool
        True only for :class:`~headimpact.materials.Rigid` (never evaluated).
    """

    density: float
    shear_modulus: float
    bulk_modulus: float
    dissipation: str
    rigid: bool

    def init_state(self, shape: tuple[int, ...], dtype: Any) -> State: ...

    def stress(self, F: jnp.ndarray, state: State, dt: Any) -> tuple[jnp.ndarray, State]: ...

    def strain_energy(self, F: jnp.ndarray, state: State) -> jnp.ndarray: ...

    def dissipated_energy(self, state: State) -> jnp.ndarray: ...

    def wave_speed(self) -> float: ...

    def at_rest(self, state: State) -> State: ...

    def softening(self, state: State) -> tuple[jnp.ndarray, jnp.ndarray] | None: ...

    def with_bulk_modulus(self, bulk: float) -> Material: ...


@runtime_checkable
class AbaqusMaterial(Protocol):
    """A material that can write itself as an Abaqus material card (every built-in one).

    Methods
    -------
    abaqus_keywords() -> list[str]
        The keyword and data lines that follow ``*MATERIAL, NAME=...`` in an
        Abaqus input deck, one line per item without newlines, SI units (m, kg,
        s, Pa): ``*DENSITY`` first, then the constitutive keywords
        (``*HYPERELASTIC``, ``*ELASTIC``, ``*MULLINS EFFECT``, ``*VISCOELASTIC``).
    """

    def abaqus_keywords(self) -> list[str]: ...


def abaqus_density(density: float) -> list[str]:
    """The ``*DENSITY`` lines of an Abaqus material card (ρ in kg/m³)."""
    return ["*DENSITY", f"{density:.6g}"]


#: The energy-balance buckets a material's ``dissipation`` may name.
DISSIPATION_KINDS = ("none", "damage", "viscous")


@runtime_checkable
class Hyperelastic(Protocol):
    """An isotropic hyperelastic base with a decoupled energy W = W_dev(F*) + W_vol(J).

    Wrappers (Mullins damage, Prony viscoelasticity) act on the isochoric part
    and need it separately from the volumetric part.
    """

    density: float
    shear_modulus: float
    bulk_modulus: float

    def isochoric_energy(self, F: jnp.ndarray) -> jnp.ndarray: ...

    def isochoric_stress(self, F: jnp.ndarray) -> jnp.ndarray: ...

    def volumetric_energy(self, F: jnp.ndarray) -> jnp.ndarray: ...

    def volumetric_stress(self, F: jnp.ndarray) -> jnp.ndarray: ...


def kinematics(F: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """Return ``(J, F^{-T}, C)`` for deformation gradients of shape ``(..., 3, 3)``.

    ``J = det F`` and the inverse are written out (cofactor form), which is
    faster than a batched LU for 3×3 matrices and exact for rotations.
    """
    a, b, c = F[..., 0, 0], F[..., 0, 1], F[..., 0, 2]
    d, e, f = F[..., 1, 0], F[..., 1, 1], F[..., 1, 2]
    g, h, i = F[..., 2, 0], F[..., 2, 1], F[..., 2, 2]
    cof = jnp.stack(
        [
            jnp.stack([e * i - f * h, f * g - d * i, d * h - e * g], axis=-1),
            jnp.stack([c * h - b * i, a * i - c * g, b * g - a * h], axis=-1),
            jnp.stack([b * f - c * e, c * d - a * f, a * e - b * d], axis=-1),
        ],
        axis=-2,
    )  # cofactor matrix: cof = J F^{-T}
    J = a * cof[..., 0, 0] + b * cof[..., 0, 1] + c * cof[..., 0, 2]
    FinvT = cof / J[..., None, None]
    C = jnp.swapaxes(F, -1, -2) @ F
    return J, FinvT, C


def dev(A: jnp.ndarray) -> jnp.ndarray:
    """Deviator ``A − (1/3) tr(A) I`` of tensors of shape ``(..., 3, 3)``."""
    tr = jnp.trace(A, axis1=-2, axis2=-1)
    return A - (tr / 3.0)[..., None, None] * jnp.eye(3, dtype=A.dtype)


def check_positive(name: str, value: object, hint: str = "check the units (Pa, kg/m³, s)") -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise :class:`ParameterError`."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number > 0", hint) from None
    if not (math.isfinite(x) and x > 0):
        raise ParameterError(name, value, "a finite value > 0", hint)
    return x


class Wrapper:
    """Mixin for models wrapping a :class:`Hyperelastic` ``base`` (damage, viscosity).

    Density, bulk modulus and the initial shear modulus are the base's, and so is the
    wave speed: the undamaged, instantaneous base is the stiffest response, so its
    dilatational speed bounds the wrapper's for the stable time step.
    """

    def _check_base(self) -> None:
        base = self.base  # type: ignore[attr-defined]
        if not isinstance(base, Hyperelastic):
            raise ParameterError(
                "base", type(base).__name__, "a Hyperelastic base material (e.g. NeoHooke)"
            )

    @property
    def density(self) -> float:
        """Mass density ρ in kg/m³ (of the base)."""
        return self.base.density  # type: ignore[attr-defined]

    @property
    def shear_modulus(self) -> float:
        """Initial (undamaged, instantaneous) shear modulus μ in Pa."""
        return self.base.shear_modulus  # type: ignore[attr-defined]

    @property
    def bulk_modulus(self) -> float:
        """Bulk modulus K in Pa (the volumetric part is never softened or relaxed)."""
        return self.base.bulk_modulus  # type: ignore[attr-defined]

    def wave_speed(self) -> float:
        """Dilatational wave speed √((K + 4μ/3)/ρ) of the base in m/s (an upper bound)."""
        return self.base.wave_speed()  # type: ignore[attr-defined]

    def with_bulk_modulus(self, bulk: float):
        """The same wrapper around the base with bulk modulus ``bulk`` (Pa)."""
        return dataclasses.replace(self, base=self.base.with_bulk_modulus(bulk))  # type: ignore

    def softening(self, state: State) -> tuple[jnp.ndarray, jnp.ndarray] | None:
        """No softening (wrappers with damage override this)."""
        return None

    def _base_abaqus_keywords(self) -> list[str]:
        """The base's Abaqus card, which the wrapper extends; a clear error if it has none."""
        base = self.base  # type: ignore[attr-defined]
        if not isinstance(base, AbaqusMaterial):
            raise InputError(
                f"{type(self).__name__} cannot write its Abaqus card: its base material "
                f"{type(base).__name__} has no Abaqus form; implement "
                f"{type(base).__name__}.abaqus_keywords(self) -> list[str]"
            )
        return list(base.abaqus_keywords())


def tension_share(material: Any) -> float:
    r"""Share of a material's P-wave modulus that can stiffen in tension, for the adaptive step.

    The solver bounds how much an element's critical frequency² has grown since
    the start by the geometric ratios of its mean deformation gradient
    (:func:`headimpact.solver._kernel.stiffening`): :math:`\mathrm{tr}(C^{-1}M)/\mathrm{tr}\,M`
    for a modulus that acts through J and the cofactor (a volumetric energy
    W_vol(J): it stiffens in compression and where a thin element tilts), and
    :math:`\mathrm{tr}(CM)/\mathrm{tr}\,M` for one that acts through the stretches,
    as St Venant–Kirchhoff's does in tension. This returns the part s of the
    undeformed P-wave modulus K + 4μ/3 that takes the second:

    - a decoupled hyperelastic model (:class:`Hyperelastic`, or a damage or
      viscous wrapper around one): its deviatoric share
      :math:`s = \tfrac43\mu / (K + \tfrac43\mu)`, K acting through J alone;
    - any other model (St Venant–Kirchhoff, a user's material): s = 1, the whole
      modulus (the bound before this share existed).

    For the nearly incompressible brain and CSF s is 10⁻⁵–10⁻³, so a sheared
    thin CSF row, whose tr(CM) grows like 1 + γ² while its dilatational
    frequency does not, no longer shortens the step (``benchmarks/NOTES.md``,
    "The step of a resolved CSF layer").
    """
    base = material.base if isinstance(material, Wrapper) else material
    if not isinstance(base, Hyperelastic):
        return 1.0
    mu, bulk = float(material.shear_modulus), float(material.bulk_modulus)
    return (4.0 * mu / 3.0) / (bulk + 4.0 * mu / 3.0)
