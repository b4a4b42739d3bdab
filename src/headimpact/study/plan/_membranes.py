r"""Thickness-consistent membranes: keep E·t of the paper's 1 mm mesh at any voxel size.

The falx, the tentorium and the dura are derived as sheets about one voxel thick,
so at h mm their membrane stiffness E·t is about h times that of the paper's 1 mm
mesh (the built-in head's falx is 0.93 mm thick at 1 mm, 2.79 mm at 3 mm, 4.61 mm
at 6 mm). ``[head] membrane_stiffness = "thickness-consistent"`` scales each one's
Young's modulus by

.. math:: E' = E\,\frac{t_{1\,\mathrm{mm}}}{t(h)}

with t(h) measured on the run's own mesh (:func:`headimpact.geometry.sheet_thickness`)
and t₁ₘₘ that of the paper's mesh (``geometry/data/membranes.toml``); ν is kept, so
the membranes' wave speed falls by √(t₁ₘₘ/t(h)). The foramen (a plug, not a
sheet) keeps its E, and with it the ``"auto"`` wave-speed cap, which is its speed.
``"as-meshed"`` (the default) keeps E.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from headimpact.errors import ConfigError
from headimpact.study._data import Variant

__all__ = ["MEMBRANE_STIFFNESS", "membrane_variants"]

#: The choices of ``[head] membrane_stiffness``.
MEMBRANE_STIFFNESS = ("as-meshed", "thickness-consistent")


def membrane_variants(
    variants: dict[str, Variant], mesh, mode: str
) -> tuple[dict[str, Variant], dict | None]:
    """Variants with thickness-consistent falx and tentorium (module docstring), and the record.

    Returns (variants, provenance entry or None for ``"as-meshed"``).
    """
    from headimpact.geometry import REGION_ID, paper_membrane_thickness, sheet_thickness

    if mode == "as-meshed":
        return variants, None
    present = set(np.unique(np.asarray(mesh.region)).tolist())
    record = {}
    for region, t1 in paper_membrane_thickness().items():
        if REGION_ID[region] not in present:  # the dura, folded into the skull by a CSF layer
            continue
        t = sheet_thickness(mesh, region)
        record[region] = {"thickness_m": t, "paper_thickness_m": t1, "E_factor": t1 / t}
    out = {}
    for name, variant in variants.items():
        mats = dict(variant.materials)
        for region, row in record.items():
            mats[region] = _scaled(mats[region], row["E_factor"], region)
        out[name] = replace(variant, materials=mats)
    return out, record


def _scaled(material, factor: float, region: str):
    if not hasattr(material, "E"):
        raise ConfigError(
            f"head.membrane_stiffness = 'thickness-consistent' scales Young's modulus E of the "
            f"{region}, but its material {type(material).__name__} has no E; use a "
            "linear-elastic membrane (the 'membrane' preset) or membrane_stiffness = 'as-meshed'"
        )
    return replace(material, E=material.E * factor)
