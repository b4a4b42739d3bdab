r"""Cap the dilatational wave speed of nearly incompressible materials (fewer explicit steps).

The explicit stable step is set by the fastest dilatational wave,
:math:`c_d = \sqrt{(K + 4\mu/3)/\rho}`. Brain, CSF and ventricles are nearly
incompressible (K/μ ≈ 10³–10⁶, c_d ≈ 1140–1450 m/s, about 470 times their shear
wave speed) while the membranes (E = 31.5 MPa, ν = 0.45) have c_d ≈ 326 m/s.
Lowering K of the nearly incompressible materials until their c_d is no larger
than a cap keeps them nearly incompressible (at 326 m/s: brain K/μ ≈ 1.9·10⁴,
ν ≈ 0.49997) and lets the step grow by c_d/c_cap. This is the mass/bulk-scaling
argument of explicit codes applied to the bulk modulus only; the shear response
(what the strain metrics measure) is unchanged. The effect on the metrics is
measured, not assumed (``benchmarks/NOTES.md``, "wave-speed cap").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from headimpact.errors import ParameterError

__all__ = ["NEARLY_INCOMPRESSIBLE_K_OVER_MU", "MIN_CAPPED_K_OVER_MU", "CappedMaterial", "cap_layer",
           "cap_wave_speed", "auto_wave_speed_cap"]  # fmt: skip

#: K/μ above which a material counts as nearly incompressible (ν > 0.49) and may be capped.
NEARLY_INCOMPRESSIBLE_K_OVER_MU = 50.0
#: The cap may not lower K/μ below this (ν = 0.495): the material must stay nearly incompressible.
MIN_CAPPED_K_OVER_MU = 100.0


@dataclass(frozen=True)
class CappedMaterial:
    """What the cap did to one material (for ``summary.json`` and the report).

    Attributes
    ----------
    bulk_modulus, poisson_ratio, wave_speed : float
        Effective K (Pa), ν and c_d (m/s) used in the run.
    original_bulk_modulus, original_wave_speed : float
        K (Pa) and c_d (m/s) of the material as given.
    capped : bool
        Whether the cap changed the material.
    """

    bulk_modulus: float
    poisson_ratio: float
    wave_speed: float
    original_bulk_modulus: float
    original_wave_speed: float
    capped: bool

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return dict(self.__dict__)


def _poisson(K: float, mu: float) -> float:
    return (3.0 * K - 2.0 * mu) / (2.0 * (3.0 * K + mu))


def _nearly_incompressible(m: Any) -> bool:
    return m.bulk_modulus > NEARLY_INCOMPRESSIBLE_K_OVER_MU * m.shear_modulus


def auto_wave_speed_cap(materials: Mapping[Any, Any]) -> float:
    """The fastest dilatational speed (m/s) among the deformable, compressible materials.

    In the head these are the membranes (326 m/s): capping the nearly
    incompressible materials at that speed leaves the membranes to set the step.
    """
    speeds = [
        m.wave_speed()
        for m in materials.values()
        if m is not None and not m.rigid and not _nearly_incompressible(m)
    ]
    if not speeds:
        raise ParameterError(
            "wave_speed_cap",
            "auto",
            "a speed in m/s",
            "'auto' caps at the fastest compressible material (the membranes); this model has "
            "none, so give the cap in m/s",
        )
    return max(speeds)


def cap_wave_speed(
    materials: Mapping[Any, Any], cap: float
) -> tuple[dict[Any, Any], dict[Any, CappedMaterial]]:
    r"""Lower K of every nearly incompressible material whose c_d exceeds ``cap`` (m/s).

    .. math::
        K' = \rho\, c_{cap}^2 - \tfrac43 \mu \quad\text{where}\quad c_d > c_{cap},\;
        K/\mu > 50

    Materials that are not nearly incompressible (the membranes) and rigid ones
    are kept. The same material object shared by several regions maps to one
    capped object (the solver groups elements by material).

    Parameters
    ----------
    materials : mapping
        Region → Material.
    cap : float
        Largest dilatational wave speed in m/s (> 0).

    Returns
    -------
    capped : dict
        Region → Material with the capped bulk moduli.
    report : dict
        Region → :class:`CappedMaterial` (effective K, ν, c_d), deformable regions only.

    Raises
    ------
    ParameterError
        When the cap would make a material's K/μ smaller than
        :data:`MIN_CAPPED_K_OVER_MU` (it would no longer be nearly incompressible).
    """
    if not (math.isfinite(cap) and cap > 0):
        raise ParameterError("wave_speed_cap", cap, "a speed > 0 in m/s, or 'auto'")
    done: dict[int, Any] = {}
    capped, report = {}, {}
    for region, m in materials.items():
        if m is None or m.rigid:
            capped[region] = m
            continue
        if id(m) not in done:
            new = m
            if _nearly_incompressible(m) and m.wave_speed() > cap:
                mu = m.shear_modulus
                K = m.density * cap * cap - 4.0 * mu / 3.0
                if K < MIN_CAPPED_K_OVER_MU * mu:
                    fastest = math.sqrt((MIN_CAPPED_K_OVER_MU + 4.0 / 3.0) * mu / m.density)
                    raise ParameterError(
                        "wave_speed_cap",
                        cap,
                        f">= {fastest:.4g} m/s for region {region!r}",
                        f"a lower cap would give it K/mu = {K / mu:.3g} < "
                        f"{MIN_CAPPED_K_OVER_MU:g} (no longer nearly incompressible)",
                    )
                new = m.with_bulk_modulus(K)
            done[id(m)] = new
        new = done[id(m)]
        capped[region] = new
        report[region] = CappedMaterial(
            bulk_modulus=new.bulk_modulus,
            poisson_ratio=_poisson(new.bulk_modulus, new.shear_modulus),
            wave_speed=new.wave_speed(),
            original_bulk_modulus=m.bulk_modulus,
            original_wave_speed=m.wave_speed(),
            capped=new is not m,
        )
    return capped, report


def cap_layer(
    materials: Mapping[Any, Any], region: Any, row: float, element: float, speed: float
) -> tuple[dict[Any, Any], CappedMaterial]:
    r"""Cap ``region``'s dilatational speed so its rows ``row`` thick keep the step of ``element``.

    A layer resolved in rows thinner than the elements around it (the CSF of
    :func:`headimpact.geometry.resolve_layer`) would set the explicit step by its
    rows. Its bulk modulus is lowered until its step equals that of an element
    ``element`` thick with dilatational speed ``speed``:

    .. math:: c_{layer} \le c\,\frac{\text{row}}{\text{element}}

    (:func:`cap_wave_speed` on that one region: it stays nearly incompressible,
    K/μ ≥ :data:`MIN_CAPPED_K_OVER_MU`). Returns (materials, what was done).
    """
    if not (row > 0 and element > 0):
        raise ParameterError("row", row, "layer row and element sizes > 0 m")
    capped, report = cap_wave_speed({region: materials[region]}, speed * row / element)
    return {**materials, region: capped[region]}, report[region]
