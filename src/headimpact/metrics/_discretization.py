r"""The expected discretization error of a run's paper metrics, from the shipped convergence table.

What a run reports depends on its mesh: CMPS95 of the built-in head moves by
7–30 % between 10 and 4 mm (``benchmarks/NOTES.md``, "Converged answers"). The
table ``metrics/data/discretization.toml`` holds, per (mesh, element, brain
resolution, variant, axis), each paper metric's deviation from its limit: a
Richardson extrapolation over the three finest resolutions where they are
monotone, else the finest run with the spread of the two finest as the bracket
(``benchmarks/convergence_table.py``). :func:`error_bars` gives a run's cycle-1
metrics that deviation, e.g. "CMPS95 0.261: at 6 mm c3d8r (voxel CSF), −7.0 %
± 7.0 % from the limit", and says plainly when a run is outside the table
(another resolution, element, loading or head).

Relative deviations (value / limit − 1) for CMPS95, CMPSR95 and peak MPS95;
absolute (value − limit) for CSDM15, a volume fraction.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

__all__ = ["ErrorBar", "error_bars", "discretization_table", "PAPER_METRICS", "TABLE_LOADING",
           "CapBudget", "cap_budget"]  # fmt: skip

#: cycles.csv column -> (table metric, display name).
PAPER_METRICS = {
    "cmps95": ("cmps95", "CMPS95"),
    "csdm15": ("csdm15", "CSDM15"),
    "cmpsr95": ("cmpsr95", "CMPSR95"),
    "mps95_peak": ("peak_mps95", "MPS95 peak"),
}
#: The loading the table was measured under: axis -> peak |ω| rad/s, 15 ms half-sine.
TABLE_LOADING = {"coronal": 15.0, "sagittal": 36.0, "pulse_ms": 15.0}


@lru_cache(maxsize=1)
def discretization_table() -> dict:
    """The shipped table: ``meta`` and ``row`` (a list of dicts)."""
    text = resources.files("headimpact.metrics").joinpath("data/discretization.toml").read_text()
    return tomllib.loads(text)


@dataclass(frozen=True)
class ErrorBar:
    """One metric of one run against the table.

    Attributes
    ----------
    variant, case, metric : str
        ``metric`` a :data:`PAPER_METRICS` key.
    value : float
        The run's cycle-1 value.
    deviation, bracket : float or None
        Expected deviation from the limit and its uncertainty (fraction, or absolute
        for CSDM15); None outside the table.
    text : str
        One sentence for the report.
    resolved_deviation : float or None
        For a voxel-CSF run: the deviation of the same resolution and element with the
        CSF layer resolved (4 rows), where the table has it: at its anatomical
        thickness (what ``[head] csf_layer_rows = 4, csf_layer_thickness =
        "anatomical"`` would give at the same brain resolution), else extruded
        (``csf_layer_rows = 4`` alone).
    """

    variant: str
    case: str
    metric: str
    value: float
    deviation: float | None
    bracket: float | None
    text: str
    resolved_deviation: float | None = None

    def as_dict(self) -> dict:
        """Plain-Python fields (JSON)."""
        return dict(self.__dict__)


#: What a mesh name's suffixes say (``voxels-tc-smooth``: as ``convergence.py --mesh``).
_SUFFIX_WORDS = {"tc": "thickness-consistent membranes", "smooth": "smoothed interfaces",
                 "anatomical": "at its anatomical thickness",
                 "faired": "between faired surfaces"}  # fmt: skip


def _mesh_words(mesh: str, rows: int) -> str:
    base, *suffixes = mesh.split("-")
    words = ["voxel CSF" if base == "voxels" else f"CSF resolved in {rows} rows"]
    return ", ".join(words + [_SUFFIX_WORDS.get(x, x) for x in suffixes])


def _table_kind(mesh: str, rows: int) -> str:
    """The table's name of a mesh: ``resolved`` means 4 rows; other counts say theirs."""
    base, *suffixes = mesh.split("-")
    if base != "voxels" and rows != 4:
        base = f"resolved-{rows}"
    return "-".join([base, *suffixes])


def _find(mesh, element, res, variant, axis, metric):
    for row in discretization_table()["row"]:
        if (row["mesh"], row["element"], row["variant"], row["axis"], row["metric"]) == (
            mesh, element, variant, axis, metric
        ) and abs(row["resolution_mm"] - res) < 1e-9:  # fmt: skip
            return row
    return None


def _amount(row) -> str:
    dev, br = row["deviation"], row["bracket"]
    return f"{dev:+.3f} ± {br:.3f}" if row["absolute"] else f"{100 * dev:+.1f} % ± {100 * br:.1f} %"


#: The resolved layers a voxel run is shown beside, preferred first: table kind -> settings.
_RESOLVED_ALTERNATIVES = (
    ("resolved-anatomical-faired",
     'the CSF resolved between faired surfaces (csf_layer_rows = 4, csf_layer_thickness = '
     '"anatomical", csf_layer_shape = "faired")'),
    ("resolved-anatomical",
     'the CSF resolved at its anatomical thickness (csf_layer_rows = 4, '
     'csf_layer_thickness = "anatomical")'),
    ("resolved", "the CSF resolved (csf_layer_rows = 4)"),
)  # fmt: skip


def _resolved_alternative(element, res, variant, axis, metric):
    """The first resolved layer the table has for this run: (row, words) or (None, None)."""
    for kind, words in _RESOLVED_ALTERNATIVES:
        row = _find(kind, element, res, variant, axis, metric)
        if row is not None:
            return row, words
    return None, None


def _bar(variant, case, key, value, where, found, resolved=None, resolved_words="") -> ErrorBar:
    name = PAPER_METRICS[key][1]
    shown = f"{value:.3f}" if key == "csdm15" else f"{value:.4g}"
    if found is None:
        return ErrorBar(variant, case, key, value, None, None,
                        f"{name} {shown}: outside the table ({where})")  # fmt: skip
    text = (f"{name} {shown}: {where}, {_amount(found)} from the limit "
            f"({found['method']}, {found['limit_from']})")  # fmt: skip
    if resolved is not None:
        text += f"; with {resolved_words}: {_amount(resolved)}"
    return ErrorBar(variant, case, key, value, found["deviation"], found["bracket"], text,
                    None if resolved is None else resolved["deviation"])  # fmt: skip


def _mesh_name(x: dict) -> str:
    return f"{x['resolution_mm']:g} mm {x['element']}, {_mesh_words(x['mesh'], 4)}"


def _worst(x: dict) -> str:
    name = next(n for m, n in PAPER_METRICS.values() if m == x["worst_metric"])
    amount = _amount({"deviation": x["worst_deviation"], "bracket": x["worst_bracket"],
                      "absolute": x["worst_absolute"]})  # fmt: skip
    return f"{name} {amount}, {x['worst_variant']} {x['worst_axis']}"


def _choice_sentence(choice: dict | None) -> str:
    """The table's default-mesh rule (issue #17 §3) in words, or "" if the table has none."""
    if not choice:
        return ""
    rel = {choice["tolerance_cmps95"], choice["tolerance_cmpsr95"]}
    within = (f"CMPS95 and CMPSR95 within {100 * rel.pop():g} %" if len(rel) == 1 else
              f"CMPS95 within {100 * choice['tolerance_cmps95']:g} %, CMPSR95 within "
              f"{100 * choice['tolerance_cmpsr95']:g} %")  # fmt: skip
    rule = (f"{within}, CSDM15 within {choice['tolerance_csdm15']:g} of the limit on all four "
            "cases, the limit's own uncertainty included")  # fmt: skip
    if choice["found"]:
        text = (f" The cheapest measured mesh with {rule} is {_mesh_name(choice['cheapest'])} "
                f"(furthest: {_worst(choice['cheapest'])}).")  # fmt: skip
    else:
        text = f" No measured mesh has {rule}"
        if "nearest" in choice:
            text += (f"; the nearest is {_mesh_name(choice['nearest'])} (furthest: "
                     f"{_worst(choice['nearest'])})")  # fmt: skip
        text += "."
    if "default" in choice:
        text += (f" The built-in studies' default mesh ({_mesh_name(choice['default'])}) is "
                 f"furthest in {_worst(choice['default'])}.")  # fmt: skip
    text += _one_metric_sentence(choice)
    return text


def _one_metric_sentence(choice: dict) -> str:
    """Which mesh meets the rule for one metric alone (``choice.cheapest_<metric>``)."""
    if choice["found"]:
        return ""
    parts = []
    for metric, name in PAPER_METRICS.values():
        if f"tolerance_{metric}" not in choice:
            continue
        x = choice.get(f"cheapest_{metric}")
        if x is None:
            parts.append(f"{name}: none")
            continue
        cost = ""
        if "default" in choice and choice["default"]["element_steps"] > 0:
            share = x["element_steps"] / choice["default"]["element_steps"]
            cost = f", {100 * share:.0f} % of the default's element-steps"
        parts.append(f"{name}: {_mesh_name(x)} (furthest: {_worst(x)}{cost})")
    if not parts:
        return ""
    return " For one metric alone, the cheapest mesh within the rule is: " + "; ".join(parts) + "."


def error_bars(cycles: list[dict], *, builtin: bool, mesh: str, rows: int, element: str,
               resolution_mm: float, loading: dict) -> dict:  # fmt: skip
    """The expected discretization error of every run's cycle-1 paper metrics.

    Parameters
    ----------
    cycles : list of dict
        cycles.csv rows (``variant``, ``case``, ``cycle`` and the metrics).
    builtin : bool
        The run is on the built-in head (the table was measured on it).
    mesh, rows : str, int
        ``"voxels"`` (rows 0) or ``"resolved"`` with the CSF layer's rows, each with
        ``-tc`` (thickness-consistent membranes) and ``-smooth`` (smoothed interfaces)
        where the run had them (``benchmarks/convergence.py --mesh`` names).
    element : str
    resolution_mm : float
    loading : dict
        The study's ``[loading]`` section (type, pulse_ms, peak_rad_s).

    Returns
    -------
    dict
        ``statement`` (one paragraph), ``source``, ``entries`` (:class:`ErrorBar` dicts).
    """
    meta = discretization_table()["meta"]
    kind = _table_kind(mesh, rows)
    where = f"at {resolution_mm:g} mm {element} ({_mesh_words(mesh, rows)})"
    peaks = dict(zip(("coronal", "sagittal", "axial"), loading.get("peak_rad_s", []), strict=False))
    entries = []
    for row in cycles:
        if int(row["cycle"]) != 1:
            continue
        case = row["case"]
        same = (loading.get("type") == "single-axis" and case in ("coronal", "sagittal")
                and abs(loading.get("pulse_ms", 0) - TABLE_LOADING["pulse_ms"]) < 1e-9
                and abs(peaks.get(case, 0) - TABLE_LOADING.get(case, -1)) < 1e-9)  # fmt: skip
        for key, (metric, _) in PAPER_METRICS.items():
            found = (_find(kind, element, resolution_mm, row["variant"], case, metric)
                     if builtin and same else None)  # fmt: skip
            resolved, words = None, ""
            if found is not None and kind == "voxels":
                resolved, words = _resolved_alternative(element, resolution_mm, row["variant"],
                                                        case, metric)  # fmt: skip
            why = where
            if not builtin:
                why = "the table was measured on the built-in head, not this segmentation"
            elif not same:
                why = (f"{where}; the table was measured for single coronal (15 rad/s) and "
                       "sagittal (36 rad/s) 15 ms pulses")  # fmt: skip
            elif found is None:
                why = f"{where} was not measured"
            entries.append(_bar(row["variant"], case, key, float(row[key]), why, found, resolved,
                                words))  # fmt: skip
    measured = sorted({(r["resolution_mm"], r["element"], r["mesh"])
                       for r in discretization_table()["row"]})  # fmt: skip
    listing = ", ".join(f"{h:g} mm {e} ({m})" for h, e, m in measured)
    statement = (
        "Expected discretization error of the first cycle's paper metrics: how far this "
        "mesh, element and resolution put each metric from the value the model converges to "
        f"as the mesh is refined, measured on the built-in head (one cycle, float32, "
        f"wave-speed cap 'auto'; {meta['source']}). Measured for: {listing}. Later cycles "
        "and other loadings are not covered."
    )
    statement += _choice_sentence(discretization_table().get("choice"))
    if not builtin:
        statement += " This run uses its own segmentation: the table does not apply to it."
    return {"statement": statement, "source": meta["source"],
            "entries": [e.as_dict() for e in entries]}  # fmt: skip


@lru_cache(maxsize=1)
def _cap_budget_table() -> dict:
    text = (
        resources.files("headimpact.metrics")
        .joinpath("data/wave_speed_cap_budget.toml")
        .read_text()
    )
    return tomllib.loads(text)


#: The budget's metrics: (name, unit word, format).
_BUDGET_SHOWN = {"cmps95": ("CMPS95", "%"), "csdm15": ("CSDM15", ""), "cmpsr95": ("CMPSR95", "%")}


@dataclass(frozen=True)
class CapBudget:
    """The wave-speed cap against the mesh's own error at one resolution (built-in head).

    Attributes
    ----------
    resolution_mm : float
    applies : bool
        Every case of the discretization table at this resolution has every metric's
        change by the cap within a third of the mesh's distance to the limit.
    worst : dict
        metric -> (change, third of the distance) of the case with the least margin
        (third − change), in percent (CMPS95, CMPSR95) or volume fraction (CSDM15): the
        largest change and the smallest budget can belong to different cases.
    text : str
        One sentence for the README and the report, with both numbers per metric.
    """

    resolution_mm: float
    applies: bool
    worst: dict
    text: str

    def as_dict(self) -> dict:
        """Plain-Python fields (JSON)."""
        worst = {k: list(v) for k, v in self.worst.items()}
        return {"resolution_mm": self.resolution_mm, "applies": self.applies, "worst": worst,
                "text": self.text}  # fmt: skip


def cap_budget(resolution_mm: float) -> CapBudget:
    """The cap's error budget at ``resolution_mm`` (``metrics/data/wave_speed_cap_budget.toml``).

    The rule (issue 18 §4): the cap ('auto', the membranes' c_d) is the built-in studies'
    default at a resolution where, on every case the discretization table has there, its
    change of CMPS95, CSDM15 and CMPSR95 (largest over two cycles, against the uncapped
    run) is at most a third of that mesh's distance to the extrapolated limit. A
    resolution without a measured budget does not qualify.
    """
    rows = [r for r in _cap_budget_table().get("row", [])
            if abs(r["resolution_mm"] - resolution_mm) < 1e-9]  # fmt: skip
    table = {(r["variant"], r["axis"]) for r in discretization_table()["row"]
             if r["mesh"] == "voxels" and r["element"] == "c3d8r"
             and abs(r["resolution_mm"] - resolution_mm) < 1e-9}  # fmt: skip
    have = {(r["variant"], r["axis"], r["metric"]) for r in rows}
    complete = bool(table) and all((v, a, m) in have for v, a in table for m in _BUDGET_SHOWN)
    applies = complete and all(r["ok"] for r in rows)
    worst = {}
    for m in _BUDGET_SHOWN:
        mine = [r for r in rows if r["metric"] == m]
        if mine:  # the case nearest its budget: its change and its own budget, not a mix
            tight = min(mine, key=lambda r: r["distance"] / 3 - r["change"])
            worst[m] = (tight["change"], tight["distance"] / 3)
    if not rows:
        text = (f"the wave-speed cap's change of the metrics was not measured at "
                f"{resolution_mm:g} mm: the built-in studies run it uncapped")  # fmt: skip
    else:
        parts = []
        for m, (change, third) in worst.items():
            name, unit = _BUDGET_SHOWN[m]
            fmt = ".2f" if unit else ".3f"
            u = f" {unit}" if unit else ""
            parts.append(f"{name} by ≤ {change:{fmt}}{u} (budget {third:{fmt}}{u})")
        if applies:
            verdict = "within the budget, so the built-in studies cap"
        elif not complete:
            verdict = "not measured on every table case, so the built-in studies do not cap"
        else:
            verdict = "not within the budget on every case, so the built-in studies do not cap"
        n_cases = len({(r["variant"], r["axis"]) for r in rows})
        text = (f"at {resolution_mm:g} mm the wave-speed cap changes {', '.join(parts)} over "
                f"{n_cases} of the {len(table)} table cases and two cycles (budget: a third of "
                f"this mesh's distance to the extrapolated limit): {verdict}")  # fmt: skip
    return CapBudget(resolution_mm, applies, worst, text)
