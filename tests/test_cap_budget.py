"""The wave-speed cap by its error budget (issue 18 §4): the shipped table, the rule, a study."""

import tomllib
from importlib import resources

import pytest

from headimpact.errors import ConfigError
from headimpact.metrics import cap_budget, discretization_table
from headimpact.study import load_config
from headimpact.study.plan import BY_BUDGET, cap_by_budget, plan_study


def _budget_rows():
    text = resources.files("headimpact.metrics").joinpath("data/wave_speed_cap_budget.toml")
    return tomllib.loads(text.read_text())["row"]


def test_every_budget_row_is_the_rule_applied_to_the_shipped_error_table():
    """distance is |deviation| of the same mesh and case in the discretization table (in
    percent for CMPS95 and CMPSR95), and ok says change <= distance / 3."""
    table = discretization_table()["row"]
    rows = _budget_rows()
    assert rows
    for r in rows:
        (t,) = [t for t in table if t["mesh"] == "voxels" and t["element"] == "c3d8r"
                and t["resolution_mm"] == r["resolution_mm"] and t["variant"] == r["variant"]
                and t["axis"] == r["axis"] and t["metric"] == r["metric"]]  # fmt: skip
        scale = 1.0 if r["metric"] == "csdm15" else 100.0
        assert r["distance"] == pytest.approx(abs(t["deviation"]) * scale, rel=1e-3)
        assert r["change"] == pytest.approx(max(r["change_per_cycle"]), rel=1e-9)
        assert r["ok"] == (r["change"] <= r["distance"] / 3)


def test_the_budget_gives_both_numbers_and_refuses_an_unmeasured_resolution():
    b = cap_budget(4.0)
    assert not b.applies and "not measured at 4 mm" in b.text
    measured = sorted({r["resolution_mm"] for r in _budget_rows()})
    for res in measured:
        b = cap_budget(res)
        for name in ("CMPS95", "CSDM15", "CMPSR95"):
            assert name in b.text
        assert "budget" in b.text
        for metric, (change, third) in b.worst.items():
            assert change >= 0 and third > 0
            # one case's own pair, the one with the least margin (not a max and a min mixed)
            mine = [r for r in _budget_rows() if r["resolution_mm"] == res
                    and r["metric"] == metric]  # fmt: skip
            assert (change, third) in [(r["change"], r["distance"] / 3) for r in mine]
            assert third - change == min(r["distance"] / 3 - r["change"] for r in mine)
        if b.applies:
            assert all(change <= third for change, third in b.worst.values())


def _solver(cap=BY_BUDGET, element="c3d8r"):
    return {"wave_speed_cap_m_s": cap, "element": element}


def _head(res, **kw):
    return {"source": "builtin", "resolution_mm": res, "csf_layer_rows": 0,
            "membrane_stiffness": "as-meshed", **kw}  # fmt: skip


def test_the_sentinel_resolves_to_the_budget_on_the_builtin_head_only():
    applying = [r for r in sorted({r["resolution_mm"] for r in _budget_rows()})
                if cap_budget(r).applies]  # fmt: skip
    for res in applying:
        cap, record = cap_by_budget(_solver(), _head(res))
        assert cap == -1.0 and record["applies"]
        for head, why in (
            (_head(res, source="segmentation"), "built-in head"),
            (_head(res, csf_layer_rows=4), "voxel CSF"),
            (_head(res, membrane_stiffness="thickness-consistent"), "as meshed"),
        ):
            cap, record = cap_by_budget(_solver(), head)
            assert cap == 0.0 and not record["applies"] and why in record["text"]
        cap, record = cap_by_budget(_solver(element="hex8-sri"), _head(res))
        assert cap == 0.0 and "c3d8r" in record["text"]
    cap, record = cap_by_budget(_solver(), _head(4.0))
    assert cap == 0.0 and "not measured" in record["text"]
    assert cap_by_budget(_solver(-1.0), _head(4.0)) == (-1.0, None)  # explicit: as given
    assert cap_by_budget(_solver(325.0), _head(4.0)) == (325.0, None)
    with pytest.raises(ConfigError, match="-2 \\(by the error budget\\)"):
        cap_by_budget(_solver(-0.5), _head(4.0))


def test_a_study_by_the_budget_records_it_and_runs_the_resolved_physics(tmp_path):
    """paper-single-axis caps by the budget; at 10 mm (not measured) it runs uncapped, its
    physics identical to an explicitly uncapped study's, and the provenance says why."""
    config = load_config("paper-single-axis")
    assert config["solver"]["wave_speed_cap_m_s"] == BY_BUDGET
    config["head"].update(resolution_mm=10.0, gyral_sulcal_pairs=5)
    config["variants"]["names"] = ["he"]
    plan = plan_study(config, tmp_path / "a", resume=False, threads="one core", device="cpu")
    assert plan.specs[0].solver.wave_speed_cap is None
    assert "not measured at 10 mm" in plan.provenance["wave_speed_cap_budget"]["text"]
    config["solver"]["wave_speed_cap_m_s"] = 0.0
    off = plan_study(config, tmp_path / "b", resume=False, threads="one core", device="cpu")
    assert plan.specs[0].identity["config"] == off.specs[0].identity["config"]
    assert "wave_speed_cap_budget" not in off.provenance
