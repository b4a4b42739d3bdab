"""The resolved CSF layer against the exact shear slab, and in a study (issue #17 §1)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from headimpact.errors import ParameterError
from headimpact.verify import make_body, run_fe, verify


@pytest.fixture(scope="module")
def slab4():
    """The slab with a 6 mm brain and its 6 mm CSF in 4 rows, float32, its first 10 ms."""
    body = make_body("shear-slab", 0.006, csf_rows=4)
    return body, run_fe(body, 0.010, sample_interval=0.001)


def test_resolved_layer_keeps_the_brain_at_rest_until_the_shear_front_arrives(slab4):
    """Slab, brain at 6 mm, first 5 ms (float32): the CSF shear wave (0.69 m/s) needs
    8.7 ms to cross its 6 mm, so the exact brain is at rest. One voxel of CSF passes
    the plates' motion on at once (measured MPS95 2.6e-4 at 5 ms, issue #17 §1); four
    rows keep it below 2e-5 (measured 1.0e-6; the issue's 8 rows: 3.6e-7)."""
    _, fe = slab4
    assert fe.time[5] == pytest.approx(0.005)
    assert 0 < fe.mps95[5] < 2e-5


def test_resolved_layer_is_capped_to_the_brains_step():
    """The rows are 1 mm thick, the brain 6 mm: the CSF's K is lowered to keep the step."""
    voxels = make_body("shear-slab", 0.006)
    rows = make_body("shear-slab", 0.006, csf_rows=6)
    brain, csf = rows.materials["white_matter"], rows.materials["csf"]
    np.testing.assert_allclose(csf.wave_speed(), brain.wave_speed() / 6, rtol=1e-9)
    assert csf.bulk_modulus > 100 * csf.shear_modulus  # still nearly incompressible
    assert csf.shear_modulus == voxels.materials["csf"].shear_modulus
    assert rows.parameters["csf_bulk_modulus_pa"] == csf.bulk_modulus


@pytest.mark.slow
def test_slab_with_a_resolved_csf_within_5_percent_at_a_6mm_brain():
    """215 ms, float32 (benchmarks/NOTES.md, "The CSF layer resolved"): 8 rows give peak
    MPS95 0.995 × exact and RMS 4.0 % of the peak (voxels: 0.61 × and 21.9 %)."""
    _, _, c = verify("shear-slab", 0.006, csf_rows=8)
    s = c.summary
    assert abs(s["peak_ratio_fe_over_exact"] - 1) < 0.05
    assert s["rms_difference_over_exact_peak"] < 0.05


def test_study_on_the_head_with_a_resolved_csf_layer(tmp_path):
    """A short cycle on the 10 mm built-in head, float32, with the CSF in 3 rows: the
    provenance says what the layer is and how the CSF was capped; the metrics are finite."""
    from headimpact.study import load_config, run_study

    config = load_config("paper-single-axis")
    config["head"].update(resolution_mm=10.0, gyral_sulcal_pairs=5, csf_layer_rows=3)
    config["variants"]["names"] = ["he"]
    config["loading"].update(axes=["coronal"], cycles=1, pulse_ms=2.0, rest_ms=1.0)
    for key in ("vtu", "figures"):
        config["output"][key] = False
    run_study(config, tmp_path / "study", progress=False)
    summary = json.loads((tmp_path / "study" / "summary.json").read_text())
    layer = summary["provenance"]["csf_layer"]
    assert layer["rows"] == 3 and layer["thickness_m"] == 0.003
    assert layer["anatomical"] is True  # the default csf_layer_thickness since 2026-12-24
    capped = layer["materials"]["he"]
    np.testing.assert_allclose(capped["wave_speed"], capped["reference_speed_m_s"] * 0.1, rtol=1e-6)
    assert capped["bulk_modulus"] < capped["original_bulk_modulus"]
    (run,) = summary["runs"]
    assert run["moduli"]["csf"]["bulk_modulus"] == pytest.approx(capped["bulk_modulus"])
    assert np.isfinite(summary["histories"][0]["mps95"]).all()
    # a 3 ms cycle at 10 mm is outside the discretization table, and the report says so
    bars = summary["discretization"]["entries"]
    assert len(bars) == 4 and all("outside the table" in b["text"] for b in bars)
    report = (tmp_path / "study" / "report.html").read_text()
    assert "Discretization error" in report and "outside the table" in report


def test_a_faired_layer_runs_on_the_head_at_its_own_step(tmp_path):
    """10 mm built-in head, 4 faired rows, HE coronal, 3 ms, float32: the study completes at
    its own stable step, with no refinement. The first faired layer (tops faired by the
    filter's whole normal move, membrane nodes faired too) diverged at 0.5 ms here, at its
    stable step: columns 0-2 t long. The provenance names the layer's shape."""
    from headimpact.study import load_config, run_study

    config = load_config("paper-single-axis")
    config["head"].update(resolution_mm=10.0, gyral_sulcal_pairs=5, csf_layer_rows=4,
                          csf_layer_shape="faired")  # fmt: skip
    config["variants"]["names"] = ["he"]
    config["loading"].update(axes=["coronal"], cycles=1, pulse_ms=2.0, rest_ms=1.0)
    for key in ("vtu", "figures", "report"):
        config["output"][key] = False
    run_study(config, tmp_path / "study", progress=False)
    summary = json.loads((tmp_path / "study" / "summary.json").read_text())
    assert summary["provenance"]["csf_layer"]["fair"] is True
    (run,) = summary["runs"]
    assert run["refine"] == 0
    assert np.isfinite(summary["histories"][0]["mps95"]).all()
    assert max(summary["histories"][0]["mps95"]) > 1e-4  # the pulse strained the brain


def test_a_thinned_layer_at_its_anatomical_thickness_is_the_full_layer(slab4):
    """Slab, brain at 6 mm, float32, 10 ms: the CSF extruded 3 mm thick with layer_scale 0.5
    (stiffness × 0.5, density × 2) is the 6 mm layer in one dimension — the same nodal masses
    and row stiffnesses — so the brain's MPS95 is the 6 mm layer's (measured within 0.02 % at
    10 ms). Unscaled, the 3 mm layer passes the plates' shear front on in half the time: its
    MPS95 at 10 ms was 14× the 6 mm layer's, so a scale the solver ignored fails here."""
    from dataclasses import replace

    from headimpact.geometry import REGION_ID, resolve_layer

    full, ref = slab4
    voxels = make_body("shear-slab", 0.006).mesh
    csf = voxels.region == REGION_ID["csf"]
    thin, rep, _ = resolve_layer(voxels, csf, 0.003, 4, outer=("skull",), anatomical=True)
    assert rep.mean_thickness_m == pytest.approx(0.003)
    np.testing.assert_allclose(thin.cell_data["layer_scale"], 1.0)  # nothing was shortened
    s = np.where(thin.region == REGION_ID["csf"], 0.5, 1.0)
    scaled = replace(thin, cell_data={**thin.cell_data, "layer_scale": s})
    same = run_fe(replace(full, mesh=scaled), 0.010, sample_interval=0.001)
    assert ref.mps95[-1] > 1e-4  # the front has reached the brain and strains it
    np.testing.assert_allclose(same.mps95, ref.mps95, rtol=2e-3, atol=1e-3 * ref.mps95.max())
    assert same.info["dt_s"] == pytest.approx(ref.info["dt_s"], rel=1e-2)  # measured 0.35 %


def test_the_radial_layer_is_the_exact_problems_shell():
    """Sphere, 10 mm voxels, 4 rows: every column runs along its radius from the brain to the
    skull's sphere r = b, so the rows turn rigidly in the exact twist. The extruded layer (as
    on the head) offsets the brain's facets instead: its skull lies 78.9–82.2 mm out."""
    from headimpact.geometry import REGION_ID, corner_quality, hex_volumes

    radial = make_body("torsion-sphere", 0.01, smooth=True, csf_rows=4, csf_layer="radial")
    extruded = make_body("torsion-sphere", 0.01, smooth=True, csf_rows=4)
    assert radial.parameters["csf_layer"] == "radial"
    assert extruded.parameters["csf_layer"] == "extruded"
    m = radial.mesh
    r_skull = np.linalg.norm(m.nodes[m.skull_nodes], axis=1)
    np.testing.assert_allclose(r_skull, 0.08, rtol=1e-12)
    e = extruded.mesh
    on_skull = np.zeros(e.n_nodes, bool)
    on_skull[e.elements[e.region == REGION_ID["csf"]].ravel()] = True
    r_ext_skull = np.linalg.norm(e.nodes[on_skull & e.skull_nodes], axis=1)
    assert r_ext_skull.max() - r_ext_skull.min() > 2e-3  # measured 3.3 mm
    csf = m.region == REGION_ID["csf"]
    x = m.nodes[m.elements[csf]]  # (e, 8, 3): corners k and k + 4 on one radius
    cross = np.cross(x[:, :4], x[:, 4:])
    assert np.abs(cross).max() < 1e-12 * 0.08**2
    shell = 4 / 3 * np.pi * (0.08**3 - 0.07**3)
    assert hex_volumes(m.nodes, m.elements[csf]).sum() == pytest.approx(shell, rel=0.02)
    assert corner_quality(m.nodes, m.elements).min() >= 0.2
    assert radial.materials["csf"].bulk_modulus == extruded.materials["csf"].bulk_modulus
    for kw in ({"smooth": False}, {"csf_anatomical": True}, {"csf_rows": 0}):
        args = {"smooth": True, "csf_rows": 4, "csf_layer": "radial", **kw}
        with pytest.raises(ParameterError, match="csf_layer"):
            make_body("torsion-sphere", 0.01, **args)
    with pytest.raises(ParameterError, match="csf_layer"):
        make_body("shear-slab", 0.006, csf_rows=4, csf_layer="radial")
    with pytest.raises(ParameterError, match="csf_layer"):
        make_body("torsion-sphere", 0.01, smooth=True, csf_rows=4, csf_layer="concentric")


def test_the_faired_layer_finds_the_shell_without_the_spheres_formula():
    """Smoothed sphere, 6 mm voxels, 8 rows: the head's faired layer (``resolve_layer(...,
    fair=True)``: the brain's surface faired, columns along its smoothed normals, tops faired
    along them) puts the skull within 0.5 mm of r = b (measured 79.96–80.37 mm), where the
    offsets of the faces' planes (the extruded layer) spread over 72.6–81.5 mm. Run, it reads
    0.982 × the exact peak, RMS 3.8 % (first 40 ms; benchmarks/NOTES.md)."""
    from headimpact.geometry import REGION_ID, corner_quality, hex_volumes

    faired = make_body("torsion-sphere", 0.006, smooth=True, csf_rows=8, csf_layer="faired")
    assert faired.parameters["csf_layer"] == "faired"
    m = faired.mesh
    csf = m.region == REGION_ID["csf"]
    top = np.zeros(m.n_nodes, bool)
    top[m.elements[csf].ravel()] = True
    r = np.linalg.norm(m.nodes[top & m.skull_nodes], axis=1)
    assert r.min() > 0.0795 and r.max() < 0.0805
    shell = 4 / 3 * np.pi * (0.08**3 - 0.07**3)
    assert hex_volumes(m.nodes, m.elements[csf]).sum() == pytest.approx(shell, rel=0.02)
    assert corner_quality(m.nodes, m.elements[m.region != REGION_ID["skull"]]).min() >= 0.2
    with pytest.raises(ParameterError, match="csf_layer"):
        make_body("shear-slab", 0.006, csf_rows=4, csf_layer="faired")
    with pytest.raises(ParameterError, match="csf_layer"):
        make_body("torsion-sphere", 0.006, csf_layer="faired")


def test_the_radial_layer_keeps_the_sphere_at_rest_until_the_shear_front_arrives():
    """Sphere, 10 mm voxels, 4 rows, float32, first 5 ms: the exact brain is at rest (the
    CSF's shear wave needs 14 ms to cross 10 mm). The extruded layer's gap varies by 3 mm, so
    the twist squeezes its CSF and strains the brain at once (MPS95 2.6e-3 at 5 ms, measured);
    on the radial layer it stays below 1.2e-3 (measured 7.0e-4; 2.4e-4 with every brain
    surface node on r = a, which the elements' quality floor does not allow)."""
    body = make_body("torsion-sphere", 0.01, smooth=True, csf_rows=4, csf_layer="radial")
    fe = run_fe(body, 0.005, sample_interval=0.005)
    assert fe.time[-1] == pytest.approx(0.005)
    assert 0 < fe.mps95[-1] < 1.2e-3
