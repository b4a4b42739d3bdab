"""The convergence rows (``benchmarks/convergence/*.json``) as NOTES tables, with the limit.

Per (variant, axis, metric) the limit is a Richardson extrapolation from the
three finest resolutions h1 > h2 > h3 of the reference mesh and element
(``--reference``; by default the first of :data:`REFERENCES` that has three rows of
every case, else two: the CSF layer between faired surfaces, the layer resolved at its
anatomical thickness, the extruded resolved CSF, the voxels, all with c3d8r): where
f1, f2, f3 are monotone, the observed order p solves

    (f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p)

and f_inf = f3 - (f2 - f3) h3^p / (h2^p - h3^p). Where the sequence is not
monotone, or p is outside 0.5-6, the limit is the finest run with the spread of
the two finest as its bracket. Every row is then given against that limit.

    uv run python benchmarks/convergence.py --table
"""

from __future__ import annotations

import math
from collections import defaultdict

METRICS = ("cmps95", "csdm15", "cmpsr95", "peak_mps95")
ORDER_RANGE = (0.5, 6.0)


def _order(h, f) -> float | None:
    """Observed order p of three monotone values at h1 > h2 > h3, or None."""
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if d1 == 0 or d2 == 0 or (d1 > 0) != (d2 > 0):
        return None
    ratio = d1 / d2

    def g(p):
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - ratio

    lo, hi = ORDER_RANGE
    if g(lo) * g(hi) > 0:
        return None
    for _ in range(100):  # bisection: g is monotone in p for h1 > h2 > h3
        mid = 0.5 * (lo + hi)
        if g(lo) * g(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def limit(h, f) -> dict:
    """The extrapolated limit of f(h) from its three finest points (module docstring)."""
    pts = sorted(zip(h, f, strict=True), reverse=True)[-3:]
    h3, f3 = [p[0] for p in pts], [p[1] for p in pts]
    if len(pts) == 3:
        p = _order(h3, f3)
        if p is not None:
            value = f3[2] - (f3[1] - f3[2]) * h3[2] ** p / (h3[1] ** p - h3[2] ** p)
            return {"limit": value, "order": p, "method": "richardson",
                    "bracket": abs(value - f3[2]), "from_mm": h3}  # fmt: skip
    if len(pts) >= 2:
        how = "finest of two (spread)"
        if len(pts) == 3:
            d1, d2 = f3[0] - f3[1], f3[1] - f3[2]
            monotone = d1 != 0 and d2 != 0 and (d1 > 0) == (d2 > 0)
            lo, hi = ORDER_RANGE
            how = f"finest (order outside {lo:g}-{hi:g})" if monotone else "finest (not monotone)"
        return {"limit": f3[-1], "order": None, "method": how,
                "bracket": abs(f3[-1] - f3[-2]), "from_mm": h3}  # fmt: skip
    return {"limit": f3[-1], "order": None, "method": "one resolution", "bracket": math.nan,
            "from_mm": h3}  # fmt: skip


#: The reference series in order of preference (c3d8r each): the CSF layer between faired
#: surfaces (exact on the torsion spheres, benchmarks/NOTES.md, "The faired layer"), the
#: layer extruded from the voxel faces at its anatomical thickness, the extruded rows as
#: cut, the voxels. The limits come from the first with three resolutions of every case,
#: else two (one reference for the whole table); a case it lacks takes the first series
#: that has two of its rows.
REFERENCES = (("resolved-anatomical-faired", "c3d8r"), ("resolved-anatomical", "c3d8r"),
              ("resolved", "c3d8r"), ("voxels", "c3d8r"))  # fmt: skip


def _reference(by: dict, cases: list) -> tuple[str, str] | None:
    """The first of :data:`REFERENCES` with three resolutions of every case, else two."""
    for need in (3, 2):
        for mesh, element in REFERENCES:
            if all(len(by.get((mesh, element, v, a), [])) >= need for v, a in cases):
                return mesh, element
    return None


def limits(rows: list[dict], reference: tuple[str, str] | None = None) -> dict:
    """(variant, axis, metric) -> limit dict, from the reference (mesh, element)'s rows."""
    by = defaultdict(list)
    for r in rows:
        by[(r["mesh"], r["element"], r["variant"], r["axis"])].append(r)
    cases = sorted({(r["variant"], r["axis"]) for r in rows})
    out = {}
    for variant, axis in cases:
        # one reference for every case where one series has them all, else case by case
        refs = [reference] if reference else [_reference(by, cases)] + list(REFERENCES)
        series = [by.get((*ref, variant, axis), []) for ref in refs if ref]
        runs = next((r for r in series if len(r) >= 2), None)
        if runs is None:
            continue
        mesh, element = runs[0]["mesh"], runs[0]["element"]
        for m in METRICS:
            lim = limit([r["resolution_mm"] for r in runs], [r[m] for r in runs])
            out[(variant, axis, m)] = {**lim, "mesh": mesh, "element": element}
    return out


def table(rows: list[dict], reference: tuple[str, str] | None = None) -> str:
    """Markdown: per (variant, axis), every row against the limit."""
    lim = limits(rows, reference)
    lines = []
    for variant, axis in sorted({(r["variant"], r["axis"]) for r in rows}):
        head = lim.get((variant, axis, "cmps95"))
        src = (
            (
                f"limit from {head['mesh']} {head['element']} at "
                f"{'/'.join(f'{h:g}' for h in head['from_mm'])} mm, {head['method']}"
                + (f", order {head['order']:.2f}" if head["order"] else "")
            )
            if head
            else "no limit"
        )
        lines += [f"\n**{variant} {axis}** ({src})\n",
                  "| mesh | element | mm | elements | CMPS95 (Δ limit) | CSDM15 (Δ) | "
                  "CMPSR95 (Δ) | peak MPS95 (Δ) | steps | solve s | CPU | beside |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in sorted((r for r in rows if (r["variant"], r["axis"]) == (variant, axis)),
                        key=lambda r: (r["mesh"], r["element"], -r["resolution_mm"])):  # fmt: skip
            cells = []
            for m in METRICS:
                L = lim.get((variant, axis, m))
                if L is None:
                    cells.append(f"{r[m]:.4g}")
                elif m == "csdm15":
                    cells.append(f"{r[m]:.3f} ({r[m] - L['limit']:+.3f})")
                else:
                    cells.append(f"{r[m]:.4g} ({100 * (r[m] / L['limit'] - 1):+.1f} %)")
            head = f"| {r['mesh']} | {r['element']} | {r['resolution_mm']:g} | {r['elements']} | "
            tail = f" | {r['steps']} | {r['solve_s']:.0f} | {r['cpu_model']} | {r['beside'][:40]} |"
            lines.append(head + " | ".join(cells) + tail)
        for m in METRICS:
            L = lim.get((variant, axis, m))
            if L:
                order = f"{L['order']:.2f}" if L["order"] else "–"
                lines.append(f"| limit | {m} | | | {L['limit']:.4g} ± {L['bracket']:.2g} "
                             f"| order {order} | {L['method']} | | | | | |")  # fmt: skip
    return "\n".join(lines)


#: The default-mesh rule (issue #17 §3): relative tolerance of CMPS95 and CMPSR95, absolute
#: of CSDM15 (peak MPS95 is not part of the rule).
TOLERANCE = {"cmps95": 0.05, "cmpsr95": 0.05, "csdm15": 0.03}
#: The built-in studies' default mesh (``[head]`` and ``[solver]`` defaults).
STUDY_DEFAULT = ("voxels", "c3d8r", 4.0)


def _deviation(r: dict, L: dict, m: str) -> tuple[float, float]:
    """(deviation, the limit's bracket) of row r's metric m, relative but CSDM15 absolute."""
    if m == "csdm15":
        return r[m] - L["limit"], L["bracket"]
    return r[m] / L["limit"] - 1.0, L["bracket"] / abs(L["limit"])


def mesh_choice(rows: list[dict], lim: dict) -> dict:
    """The cheapest mesh within the tolerances of the limit on every case, if any.

    A (mesh, element, resolution) qualifies when, on every case with a limit, each metric
    of :data:`TOLERANCE` is within it *with the limit's own bracket added* (|deviation| +
    bracket ≤ tolerance): the finest row of a case whose limit is only bracketed is not
    taken as converged. Cost is element-steps summed over the cases (machine-independent).
    Returns ``cheapest`` (or None); ``nearest``, the smallest worst |deviation| / tolerance
    (the bracket not counted: a wide bracket of the limit says how sure the limit is, not
    how far a mesh is from it); ``cheapest_<metric>``, the cheapest mesh that meets the
    rule for that metric alone (or None); and the study default's worst metric. Each is a
    dict with ``mesh``, ``element``, ``resolution_mm``, ``worst`` (metric, deviation,
    bracket) and ``element_steps``.
    """
    cases = sorted({(v, a) for (v, a, m) in lim})
    by = defaultdict(dict)
    for r in rows:
        by[(r["mesh"], r["element"], r["resolution_mm"])][(r["variant"], r["axis"])] = r
    scored = []
    for key, got in by.items():
        if any(c not in got for c in cases):
            continue
        # per metric: the worst case with the bracket (the rule) and without (the distance)
        strict = {m: (-math.inf, None) for m in TOLERANCE}
        plain = (-math.inf, None)
        for c in cases:
            for m, tol in TOLERANCE.items():
                dev, br = _deviation(got[c], lim[(*c, m)], m)
                w = {"variant": c[0], "axis": c[1], "metric": m, "deviation": dev, "bracket": br}
                if (abs(dev) + br) / tol > strict[m][0]:
                    strict[m] = ((abs(dev) + br) / tol, w)
                if abs(dev) / tol > plain[0]:
                    plain = (abs(dev) / tol, w)
        excess, worst = max(strict.values(), key=lambda x: x[0])
        cost = sum(got[c]["elements"] * got[c]["steps"] for c in cases)
        scored.append({"mesh": key[0], "element": key[1], "resolution_mm": key[2],
                       "worst": worst, "excess": excess, "element_steps": cost,
                       "distance": plain[0], "farthest": plain[1],
                       "by_metric": strict})  # fmt: skip

    def cheapest(ok):
        return min((x for x in scored if ok(x)), key=lambda x: x["element_steps"], default=None)

    nearest = min(scored, key=lambda x: x["distance"], default=None)
    default = [x for x in scored if (x["mesh"], x["element"], x["resolution_mm"]) == STUDY_DEFAULT]
    out = {"cheapest": cheapest(lambda x: x["excess"] <= 1.0),
           "nearest": nearest and {**nearest, "worst": nearest["farthest"]},
           "default": default[0] if default else None}  # fmt: skip
    for m in TOLERANCE:
        x = cheapest(lambda x, m=m: x["by_metric"][m][0] <= 1.0)
        out[f"cheapest_{m}"] = x and {**x, "worst": x["by_metric"][m][1]}
    return out


def _choice_toml(name: str, x: dict | None) -> list[str]:
    if x is None:
        return []
    w = x["worst"]
    return [f"[choice.{name}]",
            f'mesh = "{x["mesh"]}"\nelement = "{x["element"]}"\n'
            f"resolution_mm = {x['resolution_mm']:g}\nelement_steps = {x['element_steps']}\n"
            f'worst_variant = "{w["variant"]}"\nworst_axis = "{w["axis"]}"\n'
            f'worst_metric = "{w["metric"]}"\nworst_deviation = {w["deviation"]:.6g}\n'
            f"worst_bracket = {w['bracket']:.6g}\nworst_absolute = "
            f'{"true" if w["metric"] == "csdm15" else "false"}', ""]  # fmt: skip


def package_table(rows: list[dict], reference: tuple[str, str] | None = None) -> str:
    """``metrics/data/discretization.toml``: every row's deviation from the limit (TOML text).

    Relative deviations (fraction of the limit) for CMPS95, CMPSR95 and peak MPS95;
    absolute for CSDM15 (a volume fraction). ``bracket`` is the limit's own
    uncertainty in the same unit.

    Both mesh kinds discretise one continuum, a 3 mm CSF layer: the voxel CSF is
    one voxel across (thicker than 3 mm at 4 and 6 mm, one element through its
    thickness, brain nodes tied to the dura) and becomes the same layer only as the
    voxels shrink well below 3 mm, while the resolved layer has it at every
    resolution (the extruded rows a little thinner than 3 mm, 2.9/2.6/2.1 mm at
    6/4/3 mm; the anatomical rows at 3 mm with the same compliance, so the
    anatomical series is the reference where it has rows). So where a case's
    limit comes from a resolved CSF, every row is
    given against it: a voxel row's deviation is then its whole discretization
    error, the one-voxel layer's included. Where only the voxels have a limit, the
    resolved rows are left out: the voxel series' "limit" at 3 mm is the plateau of
    the one-voxel layer, not the model's converged answer, so it is not shown as a
    resolved run's error (such a run's report says its mesh was not measured).
    Other elements of the same mesh kind are kept (the element does not change the
    model's limit).
    """
    lim = limits(rows, reference)
    rows = [r for r in rows
            if (L := lim.get((r["variant"], r["axis"], "cmps95"))) is None
            or L["mesh"] == r["mesh"] or L["mesh"].startswith("resolved")]  # fmt: skip
    choice = mesh_choice(rows, lim)
    out = [
        "# Expected discretization error of the paper's metrics on the built-in head, per",
        "# (mesh, element, resolution, variant, axis): one 215 ms cycle, MMA mean peak",
        "# (coronal 15 rad/s, sagittal 36 rad/s), 15 ms half-sine, float32, wave-speed cap",
        "# 'auto'. Generated by `benchmarks/convergence.py --package` from",
        "# benchmarks/convergence/*.json; the method and the table: benchmarks/NOTES.md,",
        '# "Converged answers". deviation = value / limit - 1 (csdm15: value - limit).',
        "[meta]",
        'source = "benchmarks/NOTES.md, Converged answers (issue #17); '
        'benchmarks/convergence/*.json"',
        'head = "builtin"',
        "cycles = 1",
        "",
        "# The default-mesh rule (issue #17 §3): CMPS95 and CMPSR95 within "
        f"{100 * TOLERANCE['cmps95']:g} %, CSDM15",
        f"# within {TOLERANCE['csdm15']:g} of the limit on every case, the limit's bracket "
        "included; cheapest by element-steps.",
        "# nearest: the smallest worst |deviation| / tolerance (the bracket not counted);",
        "# cheapest_<metric>: the cheapest mesh within the rule for that metric alone.",
        "[choice]",
        f"tolerance_cmps95 = {TOLERANCE['cmps95']:g}\ntolerance_cmpsr95 = "
        f"{TOLERANCE['cmpsr95']:g}\ntolerance_csdm15 = {TOLERANCE['csdm15']:g}",
        f"found = {'true' if choice['cheapest'] else 'false'}",
        "",
        *_choice_toml("cheapest", choice["cheapest"]),
        *_choice_toml("nearest", choice["nearest"]),
        *_choice_toml("default", choice["default"]),
        *(
            line
            for m in TOLERANCE
            for line in _choice_toml(f"cheapest_{m}", choice[f"cheapest_{m}"])
        ),
    ]
    for r in sorted(rows, key=lambda r: (r["mesh"], r["element"], r["resolution_mm"],
                                         r["variant"], r["axis"])):  # fmt: skip
        for m in METRICS:
            L = lim.get((r["variant"], r["axis"], m))
            if L is None:
                continue
            absolute = m == "csdm15"
            dev = r[m] - L["limit"] if absolute else r[m] / L["limit"] - 1.0
            bracket = L["bracket"] if absolute else L["bracket"] / abs(L["limit"])
            order = "" if L["order"] is None else f"\norder = {L['order']:.4f}"
            out += [
                "[[row]]",
                f'mesh = "{r["mesh"]}"\nelement = "{r["element"]}"\n'
                f'resolution_mm = {r["resolution_mm"]:g}\nvariant = "{r["variant"]}"\n'
                f'axis = "{r["axis"]}"\nmetric = "{m}"\nvalue = {r[m]:.6g}\n'
                f"limit = {L['limit']:.6g}\ndeviation = {dev:.6g}\nbracket = {bracket:.6g}\n"
                f'absolute = {"true" if absolute else "false"}\nmethod = "{L["method"]}"\n'
                f'limit_from = "{L["mesh"]} {L["element"]} at '
                f'{"/".join(f"{h:g}" for h in L["from_mm"])} mm"{order}',
                "",
            ]
    return "\n".join(out)
