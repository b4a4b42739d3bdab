"""Thickness-consistent membranes: the sheet thickness, and E scaled to keep E·t of 1 mm."""

import json

import numpy as np
import pytest

from headimpact.errors import ConfigError, InputError
from headimpact.geometry import REGION_ID, paper_membrane_thickness, sheet_thickness, voxels_to_mesh


def _plate(thick: int, n: int = 10, h: float = 0.002):
    vol = np.full((n + 2, n + 2, thick + 2), REGION_ID["csf"], dtype=np.int32)
    vol[1:-1, 1:-1, 1:-1] = REGION_ID["falx"]
    return voxels_to_mesh(vol, np.diag([h, h, h, 1.0]))


@pytest.mark.parametrize("thick", [1, 2, 3])
def test_sheet_thickness_of_a_plate_is_2v_over_a(thick):
    """An n × n plate k voxels thick: V = n² k h³, A = 2 n² h² + 4 n k h² (edges count)."""
    n, h = 10, 0.002
    t = sheet_thickness(_plate(thick, n, h), "falx")
    expect = 2 * n * n * thick * h / (2 * n * n + 4 * n * thick)
    assert t == pytest.approx(expect, rel=1e-12)
    assert t == pytest.approx(thick * h, rel=0.45)  # a plate's thickness, edges aside


def test_sheet_thickness_refuses_a_mesh_without_the_region():
    with pytest.raises(InputError, match="no tentorium element"):
        sheet_thickness(_plate(1), "tentorium")


def test_paper_thickness_is_package_data_in_metres():
    t = paper_membrane_thickness()
    assert set(t) == {"falx", "tentorium", "dura"}
    assert all(0.5e-3 < v < 1.5e-3 for v in t.values())  # about one 1 mm voxel


def test_a_study_keeps_e_t_of_the_1mm_mesh(tmp_path):
    """At 10 mm the falx is ≈ 7 mm thick: its E (and the tentorium's and the dura's) falls by
    t(1 mm)/t(10 mm), the foramen's does not; the provenance records it."""
    from headimpact.study import load_config
    from headimpact.study.plan import plan_study

    config = load_config("paper-single-axis")
    config["head"].update(resolution_mm=10.0, gyral_sulcal_pairs=5)
    config["variants"]["names"] = ["he"]
    config["solver"]["wave_speed_cap_m_s"] = -1.0
    base = plan_study(config, tmp_path / "a", resume=False, threads="one core", device="cpu")
    config["head"]["membrane_stiffness"] = "thickness-consistent"
    plan = plan_study(config, tmp_path / "b", resume=False, threads="one core", device="cpu")
    record = plan.provenance["membranes"]
    before, after = base.variants["he"].materials, plan.variants["he"].materials
    for region in ("falx", "tentorium", "dura"):
        row = record[region]
        assert 3e-3 < row["thickness_m"] < 10e-3 and row["E_factor"] < 0.3
        assert row["E_factor"] == pytest.approx(row["paper_thickness_m"] / row["thickness_m"])
        assert after[region].E == pytest.approx(before[region].E * row["E_factor"], rel=1e-12)
        assert after[region].nu == before[region].nu
    assert after["foramen"] is before["foramen"]
    assert "membranes" not in base.provenance
    json.dumps(record)  # JSON-ready for summary.json

    from headimpact.materials import auto_wave_speed_cap

    # the unscaled foramen keeps the 'auto' cap (its speed, the fastest compressible one)
    assert auto_wave_speed_cap(after) == auto_wave_speed_cap(before)
    c = after["falx"].wave_speed() / before["falx"].wave_speed()
    assert c == pytest.approx(np.sqrt(record["falx"]["E_factor"]), rel=1e-9)


def test_the_phantom_has_no_membranes_to_scale():
    from headimpact.study import load_config
    from headimpact.study.plan import plan_study

    config = load_config("tiny")
    config["head"]["membrane_stiffness"] = "thickness-consistent"
    with pytest.raises(ConfigError, match="no falx or tentorium"):
        plan_study(config, "/tmp/never-written", resume=False, threads="one core", device="cpu")
