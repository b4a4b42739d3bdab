"""The tiny study computes what it computed before the study layer was redesigned.

``tests/data/tiny_regression.json`` holds every metric of ``summary.json`` and
``cycles.csv`` of the built-in ``tiny`` study, float32 and float64, written by
``python tests/tiny_regression.py`` at commit 548abe2 (before the plan → execute →
finalise redesign), re-written at adefdf8: the output record taken in the chunk's last
pass of the step loop moved the recorded kinetic energy (and, in float32, MPS95 and
MPSR95) by their last digit, and the Prony branches' dissipation written as one
contraction moved viscous_dissipated; every cycle metric and every other entry kept
its last digit. Re-written at 56ab879: the runs' hourglass ratios now divide by the
materials' stored + dissipated energy (nothing else moved). Re-written on 2026-12-24
(session 10) on an "AMD EPYC" with AVX-512: the phantom's stand-in gyral-sulcal pairs
now sort the sphere's tied radii stably (numpy's AVX-512 sort had ordered the ties
differently, so the pairs differed between CPUs); there the code of the reference
(faad904) and of this rewrite gave identical numbers to the last digit, and against the
old reference every other entry was within 1e-9 (float64) and 2.4e-3 (float32).
Re-written on 2026-12-25 (session 16, the same CPU): the bulk viscosity's length became
the element's current one (``_kernel.bulk_viscous_length``) and the step's growth bound the
element-by-element one. Against the previous reference the cycle metrics moved by at most
1.1e-7 (float64) and 1.6e-4 (float32), the bulk-viscous energy by up to 1.9 % (float32),
the steps not at all.
On the CPU that wrote it (model name and vector ISA, ``cpu_model``) the numbers must
agree to the last digit; another CPU contracts other multiply-adds (FMA), so there they
must agree to a relative 1e-9 (float64) or 3e-3 (float32; two cycles of ringing grow
the rounding: 2.4e-3 measured in an MPSR95 history between two EPYC generations), with
a threshold fraction (CSDM, CSRDM) allowed to move by one element.
"""

import json

from headimpact.cli import main
from tiny_regression import REFERENCE, cpu_model, differences, results_only, study_metrics

_REF = json.loads(REFERENCE.read_text())
#: relative tolerance on a CPU other than the reference's, per precision
_OTHER_CPU_RTOL = {"float32": 3e-3, "float64": 1e-9}


def _threshold_fraction(path: str) -> bool:
    return any(f in path for f in ("csdm", "csrdm"))


def assert_unchanged(out, precision: str) -> None:
    """Every metric of the study in ``out`` is the reference's (see the module docstring)."""
    have, want = study_metrics(out), results_only(_REF[precision])
    if cpu_model() == _REF["cpu"]:
        assert differences(have, want) == []
        return
    rtol = _OTHER_CPU_RTOL[precision]
    bad = differences(
        {k: v for k, v in have.items() if not _threshold_fraction(k)},
        {k: v for k, v in want.items() if not _threshold_fraction(k)},
        rtol,
    )
    assert bad == []
    # a threshold fraction may move by one element of the phantom's 280-element brain
    frac = differences(
        {k: v for k, v in have.items() if _threshold_fraction(k)},
        {k: v for k, v in want.items() if _threshold_fraction(k)},
        1.0 / 200,
    )
    assert frac == []


def test_tiny_study_metrics_are_unchanged_in_float32(tmp_path):
    out = tmp_path / "float32"
    assert main(["run", "tiny", "--out", str(out), "--precision", "float32", "--quiet"]) == 0
    assert_unchanged(out, "float32")


def test_tiny_study_metrics_are_unchanged_in_float64(tiny):
    assert_unchanged(tiny, "float64")  # the tiny study runs float64 (see its file)


def test_the_comparison_sees_a_last_digit_change():
    want = {"cycles[0].cmps95": 0.11230402722911816, "warnings[0]": "x"}
    have = {"cycles[0].cmps95": 0.11230402722911818, "warnings[0]": "x"}
    assert differences(have, want) == [
        "cycles[0].cmps95: 0.11230402722911818 != 0.11230402722911816"
    ]
    assert differences(have, want, 1e-12) == []
    assert differences({}, want) == ["cycles[0].cmps95: missing", "warnings[0]: missing"]
