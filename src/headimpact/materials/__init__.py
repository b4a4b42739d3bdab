"""Constitutive models: pure point functions and literature parameter presets.

Every material is a frozen dataclass of floats implementing :class:`Material`
(see ARCHITECTURE.md): ``init_state``, ``stress(F, state, dt)``,
``strain_energy``, ``dissipated_energy``, ``wave_speed``, ``at_rest``,
``softening``, ``with_bulk_modulus`` and the attributes ``density``,
``shear_modulus``, ``bulk_modulus``, ``dissipation``, ``rigid``; the built-in
ones also write their Abaqus card (:class:`AbaqusMaterial`, ``abaqus_keywords``).
:func:`cap_wave_speed` lowers the bulk modulus of nearly incompressible
materials to cap their dilatational wave speed (a larger explicit step).
"""

from headimpact.materials._base import (
    DISSIPATION_KINDS,
    AbaqusMaterial,
    Hyperelastic,
    Material,
    kinematics,
    tension_share,
)
from headimpact.materials._capping import (
    CappedMaterial,
    auto_wave_speed_cap,
    cap_layer,
    cap_wave_speed,
)
from headimpact.materials._driver import (
    MODES,
    DriveResult,
    drive,
    load_path,
    plot_curve,
    stress_path,
    write_csv,
)
from headimpact.materials._linear import LinearElastic
from headimpact.materials._mullins import MullinsState, OgdenRoxburgh
from headimpact.materials._neohooke import NeoHooke
from headimpact.materials._presets import (
    UNITS,
    MaterialLibrary,
    head_variant,
    load_library,
    load_preset,
    preset_names,
    region_densities,
    variant_names,
)
from headimpact.materials._rigid import Rigid
from headimpact.materials._viscoelastic import Viscoelastic, ViscoState

__all__ = [
    "Material",
    "AbaqusMaterial",
    "Hyperelastic",
    "DISSIPATION_KINDS",
    "CappedMaterial",
    "cap_wave_speed",
    "cap_layer",
    "auto_wave_speed_cap",
    "kinematics",
    "tension_share",
    "NeoHooke",
    "OgdenRoxburgh",
    "MullinsState",
    "Viscoelastic",
    "ViscoState",
    "LinearElastic",
    "Rigid",
    "MaterialLibrary",
    "UNITS",
    "load_library",
    "load_preset",
    "head_variant",
    "region_densities",
    "preset_names",
    "variant_names",
    "MODES",
    "DriveResult",
    "drive",
    "stress_path",
    "load_path",
    "write_csv",
    "plot_curve",
]
