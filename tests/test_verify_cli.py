"""``headimpact verify``: files, numbers, refusals; the FE-to-exact tolerance (slow)."""

import json

import numpy as np
import pytest

from headimpact.cli import main
from headimpact.materials import load_preset
from headimpact.verify import layer_from_material, shear_slab_exact, verify


def test_verify_shear_slab_writes_json_and_png(tmp_path, capsys, monkeypatch):
    import headimpact.geometry._writers as writers

    calls = []  # a revision that changes between calls: the run's start and the writing

    def revision():
        calls.append(1)
        return {"headimpact_version": "test", "git_revision": f"call {len(calls)}"}

    monkeypatch.setattr(writers, "_provenance", revision)
    out = tmp_path / "slab"
    args = ["verify", "shear-slab", "--resolution", "15", "--t-end", "8", "--sample", "2"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    record = json.loads((out / "shear_slab.json").read_text())
    assert (out / "shear_slab.png").stat().st_size > 10_000
    t = np.array(record["time_s"])
    fe, ex = np.array(record["mps95_fe"]), np.array(record["mps95_exact"])
    assert len(t) == len(fe) == len(ex) == 5 and np.allclose(np.diff(t), 0.002)
    p = record["parameters"]
    assert p["brain_half_thickness_m"] == 0.03 and p["csf_thickness_m"] == 0.006
    assert p["peak_velocity_m_s"] == 0.1 and p["pulse_s"] == 0.015
    # the exact curve is the exact solution at those times
    brain, csf = (layer_from_material(load_preset(n)) for n in ("brain-he", "csf"))
    ref = shear_slab_exact(0.008, brain=brain, csf=csf)
    np.testing.assert_allclose(ex, np.interp(t, ref.time, ref.mps95), rtol=1e-12)
    # FE: loading up from rest; a one-element CSF passes the load on before the shear
    # front of the exact solution reaches the brain (≈ 9 ms)
    assert fe[0] < 1e-9 and np.all(np.diff(fe) > 0) and fe[-1] > ex[-1]
    s = record["summary"]
    assert s["peak_mps95_fe"] == fe.max() and s["peak_mps95_exact"] == ex.max()
    rms = np.sqrt(np.mean((fe - ex) ** 2)) / ex.max()
    assert s["rms_difference_over_exact_peak"] == pytest.approx(rms, rel=1e-12)
    assert record["resolution_mm"] == 15 and record["elements"] == 29 * 8 * 3
    assert record["element"] == "c3d8r"
    assert record["dt_s"] > 0 and record["wall_time_s"] > 0 and record["headimpact_version"]
    # the revision is the one the run started from (run_fe records it before it steps),
    # not the one when the JSON was written
    assert len(calls) == 2 and record["git_revision"] == "call 1"
    assert "shear-slab at 15 mm" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["torsion-cube"], "shear-slab or torsion-sphere"),
        (["torsion-sphere", "--resolution", "14"], "resolution"),
        (["shear-slab", "--smooth"], "--smooth"),
        (["shear-slab", "--sample", "10"], "--sample"),
        (["shear-slab", "--element", "c3d8"], "hex8-sri"),
        (["shear-slab", "--csf-rows", "4", "--csf-layer", "radial"], "csf_layer"),
        (["torsion-sphere", "--csf-rows", "4", "--csf-layer", "radial"], "smooth=True"),
    ],
)
def test_verify_refuses_bad_input(tmp_path, capsys, args, message):
    assert main(["verify", *args, "--out", str(tmp_path), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "error" in err and message in err
    assert not list(tmp_path.iterdir())


def test_verify_hands_its_element_to_the_solver(tmp_path, monkeypatch):
    # the wiring only, caught where the solver is built (the elements themselves are
    # tested in test_solver*.py; an 8-point run here would cost a compile of its own)
    import headimpact.solver

    class Built(Exception):
        pass

    def solver(*args, **kwargs):
        raise Built(kwargs["element"])

    monkeypatch.setattr(headimpact.solver, "Solver", solver)
    args = ["verify", "shear-slab", "--resolution", "15", "--t-end", "2", "--sample", "2"]
    with pytest.raises(Built, match="^hex8-sri$"):
        main([*args, "--element", "hex8-sri", "--out", str(tmp_path / "sri"), "--quiet"])


def test_verify_refuses_an_unwritable_out(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    args = ["verify", "shear-slab", "--resolution", "10", "--t-end", "1", "--quiet"]
    assert main([*args, "--out", str(blocker / "sub")]) == 1
    assert "--out" in capsys.readouterr().err


@pytest.mark.slow
def test_slab_at_10mm_within_the_measured_tolerance():
    """Shear slab, 10 mm, 215 ms (benchmarks/NOTES.md, "Exact references for the transient
    response"): measured peak MPS95 0.666 × exact, RMS difference 22.6 % of the exact peak
    (8 and 6 mm: 0.63 / 22 %, 0.61 / 22 %): the bounds leave ≈ 6 and 7 points of margin."""
    _, _, c = verify("shear-slab", 0.01)
    s = c.summary
    assert abs(s["peak_ratio_fe_over_exact"] - 1) < 0.40
    assert s["rms_difference_over_exact_peak"] < 0.30


@pytest.mark.slow
def test_smoothing_lowers_the_sphere_error_at_10mm():
    """Torsion sphere, 10 mm, first 40 ms: smoothed interfaces cut the peak MPS95 error.

    Measured over 215 ms (benchmarks/NOTES.md): peak 6.95 × exact with voxels, 2.33 ×
    smoothed; over the first 40 ms 0.129 and 0.044 against the exact 0.020.
    """
    errors = {}
    for smooth in (False, True):
        _, _, c = verify("torsion-sphere", 0.01, 0.04, smooth=smooth)
        errors[smooth] = c.summary["peak_mps95_fe"] / c.summary["peak_mps95_exact"] - 1
    assert 0 < errors[True] < 0.5 * errors[False]
