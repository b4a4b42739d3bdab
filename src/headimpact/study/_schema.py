"""The study configuration schema: every key, its type, default and allowed values.

A study is one TOML file with the sections below. Keys not listed here are
rejected (a typo must not be silently ignored); missing keys take the default.
The schema is data, so the validator, the resolved-config writer and the
documentation all read the same table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Key", "SCHEMA", "FREE_SECTIONS", "VARIANTS", "AXES", "LOADING_TYPES", "HEAD_SOURCES",
           "FIELDS"]  # fmt: skip

VARIANTS = ("mullins", "he", "lvhe")
AXES = ("coronal", "sagittal", "axial")
LOADING_TYPES = ("single-axis", "multiaxial", "measured", "impact-log")
#: What happens at the end of each rest: ``dynamic`` simulates straight on (the paper);
#: ``settled`` brings the brain to rest in the skull, keeping only the material memory.
REST_MODES = ("dynamic", "settled")
HEAD_SOURCES = ("builtin", "phantom", "segmentation")
#: The element formulations (``headimpact.solver.ELEMENTS``; kept here as data so the
#: schema needs no solver import).
ELEMENT_NAMES = ("c3d8r", "hex8-as", "hex8-sri")
FIELDS = ("cmps", "cmpsr", "damage", "region")


@dataclass(frozen=True)
class Key:
    """One configuration key.

    Attributes
    ----------
    kind : str
        ``"str"``, ``"int"``, ``"float"``, ``"bool"``, ``"list[str]"``,
        ``"list[float]"`` or ``"table"`` (a free table checked elsewhere).
    default : object
        Value used when the key is absent (``None``: no value).
    choices : tuple, optional
        Allowed values (for lists: allowed items).
    low, high : float, optional
        Allowed range; ``low_open``/``high_open`` make the bound strict.
    doc : str
        One line for users, with units.
    """

    kind: str
    default: Any
    choices: tuple | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    doc: str = ""

    def allowed(self) -> str:
        """The allowed values in words (used by error messages)."""
        if self.choices is not None:
            what = "one of " if not self.kind.startswith("list") else "a list of "
            return what + ", ".join(repr(c) for c in self.choices)
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {self.high:g}")
        base = {
            "str": "a string",
            "int": "an integer",
            "float": "a number",
            "bool": "true or false",
            "list[str]": "a list of strings",
            "list[float]": "a list of numbers",
            "table": "a table",
        }[self.kind]
        return base + (" " + " and ".join(parts) if parts else "")


#: section -> key -> Key
SCHEMA: dict[str, dict[str, Key]] = {
    "study": {
        "name": Key("str", "study", doc="short name, used in titles"),
        "description": Key("str", "", doc="free text shown at the top of the report"),
    },
    "head": {
        "source": Key(
            "str", "builtin", HEAD_SOURCES, doc="built-in atlas head, synthetic phantom, or file"
        ),
        "segmentation": Key("str", "", doc="label volume (.nii/.nii.gz/.mgz) if source = file"),
        "mapping": Key("str", "", doc="TOML mapping label values to tissue classes (optional)"),
        "resolution_mm": Key("float", 4.0, low=0.5, high=10.0, doc="element edge length, mm"),
        "phantom_radius_mm": Key(
            "float", 8.0, low=1.0, high=100.0, doc="brain radius of the phantom, mm"
        ),
        "gyral_sulcal_pairs": Key("int", 75, low=0, high=10000, doc="number of pairs sampled"),
        "csf_layer_rows": Key(
            "int",
            0,
            low=0,
            high=32,
            doc="CSF layer resolved in N rows across its anatomical 3 mm (0: one voxel)",
        ),  # fmt: skip
        "csf_layer_thickness": Key(
            "str",
            "anatomical",
            ("extruded", "anatomical"),
            doc="resolved layer (rows > 0): rows thinned at tight folds run at 3 mm's "
            "compliance, or as extruded",
        ),
        "csf_layer_shape": Key(
            "str",
            "offset",
            ("offset", "faired"),
            doc="resolved layer (rows > 0): rows offset from the brain's faces, or between "
            "faired brain and skull surfaces",
        ),
        "membrane_stiffness": Key(
            "str",
            "as-meshed",
            ("as-meshed", "thickness-consistent"),
            doc="falx/tentorium E as given, or scaled to keep E*t of the paper's 1 mm mesh",
        ),
        "smooth_interfaces": Key(
            "bool",
            False,
            doc="fair the brain-CSF and CSF-dura staircases (region volumes kept within 1 %)",
        ),  # fmt: skip
        "seed": Key("int", 0, low=0, doc="seed of the gyral-sulcal pair sampling"),
    },
    "variants": {
        "names": Key("list[str]", ["mullins", "he"], doc="model variants to compare"),
        "custom": Key(
            "table", {}, doc="[variants.custom.NAME] base, brain_bulk or region = preset"
        ),
    },
    "loading": {
        "type": Key("str", "single-axis", LOADING_TYPES, doc="design of the sequence"),
        "axes": Key("list[str]", ["sagittal"], AXES, doc="single-axis: one loading case per axis"),
        "cycles": Key("int", 5, low=1, high=1000, doc="number of impacts per sequence"),
        "pulse_ms": Key("float", 15.0, low=0.0, high=1000.0, low_open=True, doc="pulse, ms"),
        "rest_ms": Key("float", 200.0, low=0.0, high=10000.0, doc="rest after every pulse, ms"),
        "rest_mode": Key(
            "str",
            "dynamic",
            REST_MODES,
            doc="dynamic: the brain moves on into the next pulse; settled: at rest at each pulse",
        ),
        "peak_rad_s": Key(
            "list[float]", [15.0, 36.0, 19.8], doc="single-axis peak |ω| (x, y, z), rad/s"
        ),
        "seed": Key("int", 2020, low=0, doc="multiaxial: random seed"),
        "scale": Key("float", 0.25, low=0.0, high=10.0, low_open=True, doc="multiaxial scale"),
        "files": Key(
            "list[str]", [], doc="measured: kinematics files (CSV or MATLAB .mat), in order"
        ),
        "time_unit": Key("str", "s", ("s", "ms"), doc="measured: unit of the time column"),
        "omega_unit": Key(
            "str", "rad/s", ("rad/s", "deg/s"), doc="unit of ω (measured files, log peaks)"
        ),
        "linear_acceleration_unit": Key(
            "str", "m/s^2", ("m/s^2", "g"), doc="measured files: unit of ax, ay, az"
        ),
        "log": Key("str", "", doc="impact-log: CSV, one row per impact (see README)"),
        "athlete_column": Key("str", "athlete", doc="impact-log: column naming the athlete"),
        "time_column": Key("str", "time", doc="impact-log: column of impact times (ISO 8601 or s)"),
        "layout": Key(
            "table", {}, doc="measured files: which field/column holds t, ω, a, α (README)"
        ),
        "window": Key(
            "table",
            {},
            doc="measured files: mode record|threshold|peak, threshold_rad_s, pre_ms, post_ms",
        ),
        "plausibility_checks": Key(
            "bool", True, doc="refuse records outside head-impact ranges (unit mistakes)"
        ),
        "end_taper_ms": Key(
            "float", 15.0, low=0.0, high=1000.0, doc="bring a record that ends moving to rest, ms"
        ),
    },
    "solver": {
        "precision": Key("str", "float32", ("float32", "float64"), doc="working precision"),
        "device": Key("str", "cpu", ("cpu", "gpu"), doc="JAX device"),
        "output_interval_ms": Key(
            "float", 0.5, low=0.0, high=100.0, low_open=True, doc="history interval, ms"
        ),
        "safety": Key("float", 0.0, low=0.0, high=1.0, doc="time-step safety factor, 0 = default"),
        "hourglass": Key(
            "float", -1.0, low=-1.0, high=1.0, doc="c3d8r hourglass coefficient κ, -1 = default"
        ),
        "element": Key("str", "c3d8r", ELEMENT_NAMES, doc="hexahedron formulation"),
        "adaptive_step": Key(
            "bool", True, doc="recompute the stable step from the deformed mesh every output"
        ),
        "maxima_interval_ms": Key(
            "float",
            0.0,
            low=0.0,
            high=1000.0,
            doc="per-element maxima (CMPS, CMPSR, CSDM, CSRDM) from frames every this many ms, "
            "like a solver's field output (0.1-5 ms); 0 = every step",
        ),
        "wave_speed_cap_m_s": Key(
            "float",
            0.0,
            low=-2.0,
            high=1e5,
            doc="cap the dilatational speed of nearly incompressible tissue, m/s; 0 off, -1 auto "
            "(the membranes' c_d), -2 by the error budget (auto where its measured change of "
            "the metrics is within a third of the mesh's own error: README)",
        ),
    },
    "output": {
        "fields": Key("list[str]", list(FIELDS), FIELDS, doc="per-cycle element fields (VTU)"),
        "vtu": Key("bool", True, doc="write fields/*.vtu and .pvd"),
        "figures": Key("bool", True, doc="write figures/*.png"),
        "report": Key("bool", True, doc="write report.html"),
    },
    "risk": {
        "cmps95_curve": Key("str", "mps95_ais2", doc="risk curve for p_cmps95 (risk_curves.toml)"),
        "csdm15_curve": Key("str", "csdm15_ais2", doc="risk curve for p_csdm15"),
        "ubric_curve": Key("str", "ubric_ais2", doc="risk curve for p_ubric"),
        "ubric_preset": Key(
            "str", "mps", ("mps", "set2"), doc="UBrIC critical-value set (metrics/data)"
        ),
        "override": Key(
            "table", {}, doc="[risk.override.NAME] a1/a2 or scale/shape (+ source) per curve"
        ),
    },
    "maps": {
        "sagittal_mm": Key(
            "float", 20.0, low=-200.0, high=200.0, doc="y of the (para)sagittal slice, mm"
        ),
        "coronal_mm": Key("float", 0.0, low=-200.0, high=200.0, doc="x of the coronal slice"),
        "axial_mm": Key("float", 0.0, low=-200.0, high=200.0, doc="z of the axial slice"),
        "csdm_threshold": Key("float", 0.15, low=0.0, high=2.0, low_open=True, doc="map thresh"),
    },
    "validation": {
        "experimental": Key("str", "", doc="CSV of measured strain histories (optional)"),
    },
    "execution": {
        "scheduler": Key(
            "str", "", doc="address of a Dask scheduler to run on (as --scheduler), '' = here"
        ),
        "checkpoint_minutes": Key(
            "float",
            30.0,
            low=0.0,
            high=1440.0,
            doc="wall time between checkpoints inside a cycle (a long cycle resumes where it "
            "was saved); 0 = at cycle ends only",
        ),  # fmt: skip
    },
}

#: Sections of free tables, each checked by its own schema: ``[materials.NAME]`` is a
#: material preset with the schema of ``materials/data/materials.toml``.
FREE_SECTIONS = ("materials",)
