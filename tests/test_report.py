"""Figures and report.html from a synthetic results object (no solver needed)."""

import base64
import re

import numpy as np
import pytest

from headimpact.geometry import REGION_ID
from headimpact.report import make_figures, slice_image, write_report
from headimpact.study import RunRecord, StudyResults, load_config
from headimpact.study.finalise import CYCLE_COLUMNS


def _synthetic(tmp_path=None) -> StudyResults:
    config = load_config("tiny")
    config["loading"]["axes"] = ["coronal", "sagittal"]
    h = 2e-3
    g = (np.arange(8) - 3.5) * h
    centroids = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    r = np.linalg.norm(centroids, axis=1)
    region = np.where(r < 5e-3, REGION_ID["white_matter"], REGION_ID["grey_matter"])
    region[r > 7e-3] = REGION_ID["skull"]
    n = len(centroids)
    mesh = {
        "n_elements": n,
        "n_nodes": 9**3,
        "voxel_size_m": h,
        "centroids": centroids,
        "region": region.astype(np.int32),
        "volume": np.full(n, h**3),
    }
    res = StudyResults(config=config, mesh=mesh)
    rng = np.random.default_rng(0)
    for variant, growth in (("mullins", 0.1), ("he", 0.0)):
        for case in ("coronal", "sagittal"):
            run = RunRecord(variant, case, 2, status="complete", info={"dt_s": 4e-7, "steps": 10})
            base = 0.1 + 0.1 * rng.random(n)
            run.fields = {
                "cmps": np.stack([base, base * (1 + growth)]),
                "cmpsr": np.stack([base * 100, base * 110]),
                "damage": np.stack([np.ones(n), np.ones(n) * 0.9]),
            }
            t = np.linspace(0, 0.03, 61)
            run.history = {
                "time_s": t,
                "mps95": 0.2 * np.sin(np.pi * t / 0.015) ** 2,
                "mpsr95": 50 * np.ones_like(t),
                "kinetic_J": t * 0,
                "internal_J": t * 0 + 1e-3,
            }
            for c in (1, 2):
                row = {k: 0.0 for k in CYCLE_COLUMNS}
                cm = float(np.percentile(run.fields["cmps"][c - 1], 95))
                row.update(
                    variant=variant,
                    case=case,
                    cycle=c,
                    t_start_s=0.015 * (c - 1),
                    t_end_s=0.015 * c,
                    cmps95=cm,
                    csdm15=0.3 * c,
                    p_cmps95=0.1 * c,
                    p_csdm15=0.05 * c,
                    p_ubric=0.07,
                    p_atleast1_cmps95=0.1 * c,
                    p_atleast1_csdm15=0.05 * c,
                    peak_wy=36.0,
                )
                run.cycles.append(row)
                res.cycles.append(row)
            res.runs.append(run)
            res.strain_rate.append(
                {
                    "variant": variant,
                    "case": case,
                    "cmpsr95_first": 20.0,
                    "cmpsr95_last": 22.0,
                    "csrdm40_first": 0.1,
                    "csrdm40_last": 0.2,
                    "csrdm50_first": 0.0,
                    "csrdm50_last": 0.1,
                }
            )
            for reg in ("grey_matter", "white_matter"):
                res.regions.append(
                    {
                        "variant": variant,
                        "case": case,
                        "region": reg,
                        "cycle": 0,
                        "k": 0.5,
                        "k_se": 0.1,
                        "A": 1.0,
                        "b": 1.0,
                        "d": 0.0,
                        "fit_ok": True,
                    }
                )
        for pair in range(4):
            for c in (1, 2):
                res.gyral_sulcal.append(
                    {
                        "variant": variant,
                        "case": "mean",
                        "pair": pair,
                        "gyral_element": pair,
                        "sulcal_element": pair + 10,
                        "cycle": c,
                        "cmps_gyral": 0.1 + 0.01 * pair,
                        "cmps_sulcal": 0.12 + 0.01 * pair,
                        "ratio_gyral": 1.0,
                        "ratio_sulcal": 1.0,
                    }
                )
        res.gyral_sulcal_stats.append(
            {
                "variant": variant,
                "case": "mean",
                "quantity": "cmps",
                "cycle": 1,
                "n": 4,
                "mean_gyral": 0.1,
                "mean_sulcal": 0.12,
                "t": -3.0,
                "p": 0.04,
                "effect_size": -1.5,
            }
        )
    res.risk_curves = [
        {
            "name": "x",
            "predictor": "csdm15",
            "provisional": True,
            "formula": "weibull",
            "source": "s",
            "confidence": "provisional",
        }
    ]
    res.warnings = ["risk coefficients for CSDM15 are provisional"]
    res.provenance = {"version": "0", "device": "cpu", "wall_time_s": 1.0, "steps": 40}
    return res


def test_figures_and_report_from_synthetic_results(tmp_path):
    res = _synthetic()
    paths = make_figures(res, tmp_path / "figures")
    names = {p.name for p in paths}
    for required in (
        "mps95_histories.png",
        "cmps95_csdm15_vs_cycle.png",
        "risk_vs_cycle.png",
        "p_atleast1_vs_cycle.png",
        "cmps_maps_coronal.png",
        "cmps_maps_sagittal.png",
        "csdm_maps_sagittal.png",
        "regional_k.png",
        "gyral_sulcal.png",
        "strain_rate_table.png",
    ):
        assert required in names
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 2000
    report = write_report(res, tmp_path)
    text = report.read_text()
    assert "provisional" in text and "Warnings" in text
    images = re.findall(r"src='data:image/png;base64,([^']+)'", text)
    assert len(images) == len(paths)
    assert base64.b64decode(images[0])[:4] == b"\x89PNG"
    assert "src='http" not in text and "<script" not in text  # self-contained


def test_results_round_trip_on_disk(tmp_path):
    res = _synthetic()
    res.write(tmp_path)
    header = (tmp_path / "cycles.csv").read_text().splitlines()[0]
    assert header == ",".join(CYCLE_COLUMNS)
    back = StudyResults.load(tmp_path)
    assert back.cycles == res.cycles
    np.testing.assert_array_equal(
        back.run("mullins", "sagittal").fields["cmps"],
        res.run("mullins", "sagittal").fields["cmps"],
    )
    np.testing.assert_array_equal(back.mesh["centroids"], res.mesh["centroids"])
    assert make_figures(back, tmp_path / "figs2")


def test_incomplete_study_report_says_so(tmp_path):
    res = _synthetic()
    res.runs[0].status, res.runs[0].error = "partial", "InstabilityError: NaN at t = 1 ms"
    text = write_report(res, tmp_path).read_text()
    assert "incomplete" in text and "NaN at t = 1 ms" in text


@pytest.mark.parametrize("plane", ["sagittal", "coronal", "axial"])
def test_slice_image_orientation(plane):
    h = 1e-3
    g = (np.arange(5) - 2.0) * h
    c = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    # value = anterior (x) for sagittal/axial, superior (-z) for coronal
    values = -c[:, 2] if plane == "coronal" else c[:, 0]
    image, extent = slice_image(c, values, plane, 0.0, h)
    assert image.shape == (5, 5) and not np.isnan(image).any()
    if plane == "sagittal":  # anterior on the left
        assert image[2, 0] > image[2, -1]
    if plane == "axial":  # anterior up
        assert image[0, 2] > image[-1, 2]
    if plane == "coronal":  # superior up
        assert image[0, 2] > image[-1, 2]


def test_the_report_gives_the_cap_against_its_error_budget(tmp_path):
    """A capped run's report says what the cap changes and the mesh's own error beside it."""
    from headimpact.metrics import cap_budget

    res = _synthetic()
    res.provenance["wave_speed_cap_m_s"] = 325.17
    res.provenance["wave_speed_cap_budget"] = cap_budget(6.0).as_dict()
    text = write_report(res, tmp_path).read_text()
    assert "wave-speed cap" in text and "by the error budget: at 6 mm" in text
    res.provenance.pop("wave_speed_cap_budget")  # set in the study file: looked up
    text = write_report(res, tmp_path).read_text()
    assert "325.2 m/s, set in the study file" in text
