"""The expected discretization error of a run's paper metrics (issue #17 §3)."""

from __future__ import annotations

import pytest

from headimpact.metrics import discretization_table, error_bars

LOADING = {"type": "single-axis", "pulse_ms": 15.0, "peak_rad_s": [15.0, 36.0, 19.8]}


def _cycles(**values):
    row = {"variant": "he", "case": "coronal", "cycle": 1, "cmps95": 0.2612, "csdm15": 0.355,
           "cmpsr95": 96.3, "mps95_peak": 0.1827}  # fmt: skip
    row.update(values)
    return [row, {**row, "cycle": 2}]


def _row(mesh, element, res, variant, axis, metric):
    (row,) = [r for r in discretization_table()["row"] if (r["mesh"], r["element"],
              r["resolution_mm"], r["variant"], r["axis"], r["metric"]) == (
              mesh, element, res, variant, axis, metric)]  # fmt: skip
    return row


def test_a_run_in_the_table_gets_its_deviation_and_source():
    out = error_bars(_cycles(), builtin=True, mesh="voxels", rows=0, element="c3d8r",
                     resolution_mm=6.0, loading=LOADING)  # fmt: skip
    entries = {e["metric"]: e for e in out["entries"]}
    assert set(entries) == {"cmps95", "csdm15", "cmpsr95", "mps95_peak"}  # cycle 1 only
    ref = _row("voxels", "c3d8r", 6.0, "he", "coronal", "cmps95")
    assert entries["cmps95"]["deviation"] == pytest.approx(ref["deviation"])
    # the limit is the resolved-CSF head's (all four cases have it at 6 and 4 mm, HE
    # coronal at 3 mm too): the voxel head, its brain tied to the dura through one CSF
    # voxel, reads far above it
    assert ref["limit_from"].startswith("resolved") and ref["deviation"] > 0.5
    # the hint is the reference layer, between faired surfaces (the table has it for HE
    # coronal at 6 mm)
    resolved = _row("resolved-anatomical-faired", "c3d8r", 6.0, "he", "coronal", "cmps95")
    assert entries["cmps95"]["resolved_deviation"] == pytest.approx(resolved["deviation"])
    # the resolved 6 mm head is far nearer the limit than the voxel head at the same
    # resolution
    assert abs(resolved["deviation"]) < ref["deviation"] / 2
    assert 'csf_layer_shape = "faired")' in entries["cmps95"]["text"]
    text = entries["cmps95"]["text"]
    assert text.startswith("CMPS95 0.2612: at 6 mm c3d8r (voxel CSF), ")
    assert f"{100 * ref['deviation']:+.1f} % ± {100 * ref['bracket']:.1f} %" in text
    assert "from the limit" in text and ref["limit_from"] in text
    csdm = _row("voxels", "c3d8r", 6.0, "he", "coronal", "csdm15")
    assert csdm["absolute"] and f"{csdm['deviation']:+.3f}" in entries["csdm15"]["text"]
    assert "built-in head" in out["statement"] and "Later cycles" in out["statement"]


@pytest.mark.parametrize(
    "change, words",
    [
        ({"resolution_mm": 5.0}, "at 5 mm c3d8r (voxel CSF) was not measured"),
        (
            {"element": "hex8-sri", "resolution_mm": 4.0},
            "at 4 mm hex8-sri (voxel CSF) was not measured",
        ),
        ({"loading": {**LOADING, "pulse_ms": 10.0}}, "the table was measured for single"),
        ({"builtin": False}, "measured on the built-in head, not this segmentation"),
        ({"mesh": "resolved", "rows": 7}, "CSF resolved in 7 rows"),
        # a 6 mm voxel row is in the table, but not with these meshes' changes
        ({"mesh": "voxels-smooth"}, "at 6 mm c3d8r (voxel CSF, smoothed interfaces)"),
        ({"mesh": "voxels-tc"}, "(voxel CSF, thickness-consistent membranes) was not"),
    ],
)
def test_a_run_outside_the_table_is_told_so(change, words):
    kw = dict(builtin=True, mesh="voxels", rows=0, element="c3d8r", resolution_mm=6.0,
              loading=LOADING)  # fmt: skip
    kw.update(change)
    out = error_bars(_cycles(), **kw)
    for e in out["entries"]:
        assert e["deviation"] is None and "outside the table" in e["text"] and words in e["text"]
    if not kw["builtin"]:
        assert "does not apply" in out["statement"]


def _synthetic_row(mesh, metric, dev, **kw):
    return {
        "mesh": mesh,
        "element": "c3d8r",
        "resolution_mm": 4.0,
        "variant": "he",
        "axis": "coronal",
        "metric": metric,
        "value": 0.0,
        "limit": 0.0,
        "deviation": dev,
        "bracket": 0.05,
        "absolute": metric == "csdm15",
        "method": "finest of two (spread)",
        "limit_from": "resolved c3d8r at 6/4 mm",
        **kw,
    }


def test_a_voxel_run_is_told_what_the_resolved_layer_gives_at_its_resolution(monkeypatch):
    """With the limit from the resolved CSF, a voxel row's deviation is mostly its one-voxel
    layer: the entry says what the resolved layer at the same resolution is off."""
    import headimpact.metrics._discretization as d

    rows = [_synthetic_row("voxels", "cmps95", 0.90), _synthetic_row("resolved", "cmps95", 0.0),
            _synthetic_row("voxels", "csdm15", 0.47)]  # fmt: skip
    monkeypatch.setattr(d, "discretization_table", lambda: {"meta": {"source": "s"}, "row": rows})
    kw = dict(builtin=True, element="c3d8r", resolution_mm=4.0, loading=LOADING)
    entries = {
        e["metric"]: e for e in error_bars(_cycles(), mesh="voxels", rows=0, **kw)["entries"]
    }
    assert entries["cmps95"]["deviation"] == 0.90 and entries["cmps95"]["resolved_deviation"] == 0.0
    assert entries["cmps95"]["text"].endswith(
        "; with the CSF resolved (csf_layer_rows = 4): +0.0 % ± 5.0 %"
    )
    assert entries["csdm15"]["resolved_deviation"] is None  # no resolved csdm15 row
    assert "CSF resolved" not in entries["csdm15"]["text"]
    # a resolved run gets its own row and no hint
    res = {e["metric"]: e for e in error_bars(_cycles(), mesh="resolved", rows=4, **kw)["entries"]}
    assert res["cmps95"]["deviation"] == 0.0 and res["cmps95"]["resolved_deviation"] is None
    assert "csf_layer_rows" not in res["cmps95"]["text"]


def test_a_voxel_run_is_shown_the_anatomical_layer_first_where_the_table_has_it(monkeypatch):
    """Both resolved layers measured: the hint names the anatomical one and its settings;
    the extruded one is the fallback only."""
    import headimpact.metrics._discretization as d

    rows = [_synthetic_row("voxels", "cmps95", 0.90),
            _synthetic_row("resolved", "cmps95", 0.10),
            _synthetic_row("resolved-anatomical", "cmps95", -0.01)]  # fmt: skip
    monkeypatch.setattr(d, "discretization_table", lambda: {"meta": {"source": "s"}, "row": rows})
    kw = dict(builtin=True, element="c3d8r", resolution_mm=4.0, loading=LOADING)
    bar = next(e for e in error_bars(_cycles(), mesh="voxels", rows=0, **kw)["entries"]
               if e["metric"] == "cmps95")  # fmt: skip
    assert bar["resolved_deviation"] == -0.01
    assert bar["text"].endswith(
        "; with the CSF resolved at its anatomical thickness (csf_layer_rows = 4, "
        'csf_layer_thickness = "anatomical"): -1.0 % ± 5.0 %'
    )
    # an anatomical run reads its own row
    own = next(e for e in error_bars(_cycles(), mesh="resolved-anatomical", rows=4, **kw)["entries"]
               if e["metric"] == "cmps95")  # fmt: skip
    assert own["deviation"] == -0.01 and own["resolved_deviation"] is None


def test_a_voxel_run_is_shown_the_faired_layer_first_where_the_table_has_it(monkeypatch):
    """The faired layer (the reference since 2026-12-25) before the offset anatomical one."""
    import headimpact.metrics._discretization as d

    rows = [_synthetic_row("voxels", "cmps95", 0.90),
            _synthetic_row("resolved-anatomical", "cmps95", 0.05),
            _synthetic_row("resolved-anatomical-faired", "cmps95", 0.02)]  # fmt: skip
    monkeypatch.setattr(d, "discretization_table", lambda: {"meta": {"source": "s"}, "row": rows})
    kw = dict(builtin=True, element="c3d8r", resolution_mm=4.0, loading=LOADING)
    bar = next(e for e in error_bars(_cycles(), mesh="voxels", rows=0, **kw)["entries"]
               if e["metric"] == "cmps95")  # fmt: skip
    assert bar["resolved_deviation"] == 0.02
    assert bar["text"].endswith(
        "; with the CSF resolved between faired surfaces (csf_layer_rows = 4, "
        'csf_layer_thickness = "anatomical", csf_layer_shape = "faired"): +2.0 % ± 5.0 %'
    )
    # a faired run reads its own row, named by its mesh
    own = next(e for e in error_bars(_cycles(), mesh="resolved-anatomical-faired", rows=4,
                                     **kw)["entries"] if e["metric"] == "cmps95")  # fmt: skip
    assert own["deviation"] == 0.02 and own["resolved_deviation"] is None
    assert "between faired surfaces" in own["text"]


def _choice(found: bool) -> dict:
    mesh = {"mesh": "resolved-anatomical", "element": "c3d8r", "resolution_mm": 6.0,
            "worst_variant": "he", "worst_axis": "coronal", "worst_metric": "cmpsr95",
            "worst_deviation": -0.084, "worst_bracket": 0.085, "worst_absolute": False}  # fmt: skip
    default = {**mesh, "mesh": "voxels", "resolution_mm": 4.0, "worst_deviation": 2.13,
               "element_steps": 4000}  # fmt: skip
    cmps = {"mesh": "resolved-anatomical-faired", "element": "c3d8r", "resolution_mm": 8.0,
            "worst_variant": "mullins", "worst_axis": "coronal", "worst_metric": "cmps95",
            "worst_deviation": 0.047, "worst_bracket": 0.003, "worst_absolute": False,
            "element_steps": 1000}  # fmt: skip
    out = {"tolerance_cmps95": 0.05, "tolerance_cmpsr95": 0.05, "tolerance_csdm15": 0.03,
           "found": found, "nearest": mesh, "default": default,
           "cheapest_cmps95": cmps}  # fmt: skip
    if found:
        out["cheapest"] = mesh
    return out


@pytest.mark.parametrize("found", [False, True])
def test_the_statement_says_which_mesh_is_within_the_rule_and_how_far_the_default_is(
    monkeypatch, found
):
    """Issue #17 §3: the report says the cheapest mesh within 5 % of the limit on all four
    cases, or that none is and which is nearest, and how far the studies' default is."""
    import headimpact.metrics._discretization as d

    table = {"meta": {"source": "s"}, "row": [_synthetic_row("voxels", "cmps95", 0.9)],
             "choice": _choice(found)}  # fmt: skip
    monkeypatch.setattr(d, "discretization_table", lambda: table)
    kw = dict(builtin=True, element="c3d8r", resolution_mm=4.0, loading=LOADING)
    text = error_bars(_cycles(), mesh="voxels", rows=0, **kw)["statement"]
    six = "6 mm c3d8r, CSF resolved in 4 rows, at its anatomical thickness (furthest"
    if found:
        assert "The cheapest measured mesh with CMPS95 and CMPSR95 within 5 %" in text
        assert f"is {six}" in text and "No measured mesh" not in text
    else:
        assert "No measured mesh has CMPS95 and CMPSR95 within 5 %, CSDM15 within 0.03" in text
        assert f"the nearest is {six}" in text
        assert "(furthest: CMPSR95 -8.4 % ± 8.5 %, he coronal)" in text
    assert ("The built-in studies' default mesh (4 mm c3d8r, voxel CSF) is furthest in "
            "CMPSR95 +213.0 % ± 8.5 %, he coronal.") in text  # fmt: skip
    if not found:  # one metric alone: the cheapest mesh within the rule for it, or none
        assert ("For one metric alone, the cheapest mesh within the rule is: CMPS95: 8 mm "
                "c3d8r, CSF resolved in 4 rows, at its anatomical thickness, between faired "
                "surfaces (furthest: CMPS95 +4.7 % ± 0.3 %, mullins coronal, 25 % of the "
                "default's element-steps); CSDM15: none; CMPSR95: none.") in text  # fmt: skip
    else:
        assert "For one metric alone" not in text
    # a table without the rule (older) says nothing of it
    del table["choice"]
    assert "measured mesh" not in error_bars(_cycles(), mesh="voxels", rows=0, **kw)["statement"]


def test_the_shipped_choice_is_the_rule_applied_to_the_shipped_rows():
    """[choice] (issue #17 §3) against the rows it was written from: a mesh is within the rule
    when every tolerance metric of every case has |deviation| + bracket <= tolerance; the
    cheapest such mesh (or none) and the default's furthest metric are what the table says."""
    from collections import defaultdict

    table = discretization_table()
    choice = table["choice"]
    tol = {m: choice[f"tolerance_{m}"] for m in ("cmps95", "cmpsr95", "csdm15")}
    by = defaultdict(dict)
    for r in table["row"]:
        if r["metric"] in tol:
            by[(r["mesh"], r["element"], r["resolution_mm"])][
                (r["variant"], r["axis"], r["metric"])
            ] = r
    cases = {(r["variant"], r["axis"]) for r in table["row"]}
    assert len(cases) == 4

    def one(r):
        return (abs(r["deviation"]) + r["bracket"]) / tol[r["metric"]]

    def excess(rows):
        return max(one(r) for r in rows.values())

    complete = {k: v for k, v in by.items() if len(v) == 4 * len(tol)}
    within = [k for k, v in complete.items() if excess(v) <= 1.0]
    assert choice["found"] == bool(within)
    # nearest: the smallest worst |deviation| / tolerance, the limit's bracket not counted
    nearest = min(complete, key=lambda k: max(abs(r["deviation"]) / tol[r["metric"]]
                                              for r in complete[k].values()))  # fmt: skip
    n = choice["nearest"]
    assert (n["mesh"], n["element"], n["resolution_mm"]) == nearest
    # the cheapest mesh within the rule for one metric alone (element-steps from the rows'
    # JSON files are not in the table: the candidates are compared by what the table keeps)
    for m in tol:
        ok = [k for k, v in complete.items()
              if max(one(r) for r in v.values() if r["metric"] == m) <= 1.0]  # fmt: skip
        x = choice.get(f"cheapest_{m}")
        if not ok:
            assert x is None, m
            continue
        assert x is not None and (x["mesh"], x["element"], x["resolution_mm"]) in ok, m
        assert x["worst_metric"] == m
        assert abs(x["worst_deviation"]) + x["worst_bracket"] <= tol[m] * (1 + 1e-9)
    d = choice["default"]
    rows = complete[(d["mesh"], d["element"], d["resolution_mm"])]
    worst = max(
        rows.values(), key=lambda r: (abs(r["deviation"]) + r["bracket"]) / tol[r["metric"]]
    )
    assert (d["worst_variant"], d["worst_axis"], d["worst_metric"]) == (
        worst["variant"], worst["axis"], worst["metric"])  # fmt: skip
    assert d["worst_deviation"] == pytest.approx(worst["deviation"], rel=1e-5)
